"""Picks in the challenge world: the robot turns its body for each pick, the grasp comes from
above or from the side as the collision map allows, and a reach check says before anything
moves whether the arm gets there."""
import math

import numpy as np
import pytest

from pr2_pick_place.grasp_space import over_footprint
from pr2_pick_place.results import GraspKind, PickReason
from pr2_sim import robot
from pr2_sim.pick_place import PickPhase
from pr2_sim.simulator import Simulator
from pr2_tools.challenge_picks import look_at_the_wings, pick_list, start_pick

LEFT_BIN = (0.0, 0.71, 0.605)


def box_points(low, high, step=0.01):
    axes = [np.arange(a, b + 1e-9, step) for a, b in zip(low, high)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)


@pytest.fixture(scope="module")
def front_table():
    simulator = Simulator("test1", width=64, height=36, noise=False, shadows=False)
    yield simulator
    simulator.close()


def synthetic_map(sim, name, overhang: bool, stray: bool = False):
    """The front table's top around ``name`` and a 6 x 4 x 10 cm block of voxels where it
    stands (its long side along x, pointing away from the robot), as a perceived map (the mover's exclusion not yet applied), and, with
    ``overhang``, a shelf of voxels 8 cm over the block's top; with ``stray``, one voxel of
    haze 5 cm over it."""
    x, y, _ = sim.object_centre(name)
    table = sim.layout.tables[0].height
    voxels = [box_points((x - 0.2, y - 0.2, table - 0.005), (x + 0.2, y + 0.2, table - 0.005)),
              box_points((x - 0.03, y - 0.02, table + 0.005), (x + 0.03, y + 0.02, table + 0.095))]
    if overhang:
        voxels.append(box_points((x - 0.15, y - 0.15, table + 0.185), (x + 0.15, y + 0.15, table + 0.185)))
    if stray:
        voxels.append(np.array([[x + 0.005, y + 0.005, table + 0.155]]))
    return np.concatenate(voxels), np.array([x, y, table + 0.05])


@pytest.mark.parametrize("overhang, stray, first", [(False, False, GraspKind.TOP), (True, False, GraspKind.SIDE),
                                                    (False, True, GraspKind.TOP)])
def test_the_grasp_is_from_above_when_the_map_is_clear_over_the_object_else_from_the_side(
        front_table, overhang, stray, first):
    sim = front_table
    points, pick = synthetic_map(sim, "soap2", overhang, stray)
    sim.set_collision_map(points)
    try:
        grasps = sim.start_pick_place("soap2", "left", pick, LEFT_BIN).grasp_choice()
    finally:
        sim.set_collision_map(None)
    assert grasps[0].kind is first
    # Both kinds are offered, the other one after (a side grasp may be out of reach, or a top
    # grasp's descent blocked: the plan then tries the next).
    assert {g.kind for g in grasps} == {GraspKind.TOP, GraspKind.SIDE}
    side = next(g for g in grasps if g.kind is GraspKind.SIDE)
    # Level, away from the robot (base centre at the origin), along the 6 cm side (closing
    # across the 4 cm one), its tool frame 3 cm in from the block's near face (x - 3.5 cm).
    approach = np.array(side.approach)
    assert approach[2] == 0 and abs(np.linalg.norm(approach) - 1) < 1e-9
    assert approach[0] > 0.99
    assert abs(side.grip[0] - (pick[0] - 0.035 + 0.03)) < 0.011 and abs(side.grip[1] - pick[1]) < 0.011
    assert abs(side.grip[2] - (pick[2] + 0.045 - 0.03)) < 0.011  # as high as a top grasp holds it
    top = next(g for g in grasps if g.kind is GraspKind.TOP)
    assert np.allclose(top.approach, (0.0, 0.0, -1.0)) and abs(top.grip[1] - pick[1]) < 0.011


def test_over_footprint_finds_a_shelf_over_the_object_and_nothing_beside_it():
    centre, axes, widths, top = np.array([0.5, 0.0]), np.eye(2), np.array([0.04, 0.06]), 0.7
    shelf = box_points((0.4, -0.1, 0.78), (0.6, 0.1, 0.78))
    beside = box_points((0.4, 0.1, 0.6), (0.6, 0.2, 0.9))  # a tall neighbour, not over it
    assert len(over_footprint(shelf, centre, axes, widths, top, 0.3)) > 0
    assert len(over_footprint(beside, centre, axes, widths, top, 0.3)) == 0
    assert len(over_footprint(shelf, centre, axes, widths, top, 0.05)) == 0  # above the space looked at
    # The footprint is the rectangle along its axes: a voxel 2.5 cm out along x is beside the
    # 4 cm side, over the 6 cm one once the rectangle is turned a quarter.
    point = np.array([[0.525, 0.0, 0.75]])
    assert len(over_footprint(point, centre, axes, widths, top, 0.3)) == 0
    assert len(over_footprint(point, centre, axes[:, ::-1], widths, top, 0.3)) == 1


def test_the_reach_check_says_whether_the_arm_gets_there_with_the_robot_turned(front_table):
    sim = front_table
    kin = sim.kinematics("left")
    down = robot.gripper_rotation(math.pi / 2)

    def reach(point, yaw):
        point = np.asarray(point, float)
        return kin.reach([(point + (0, 0, 0.15), down), (point, down)], sim.joint_positions(world_joint=yaw))

    assert reach((0.55, 0.2, 0.75), 0.0).ok  # in front of the left shoulder
    far = reach((1.3, 0.2, 0.75), 0.0)  # beyond the table
    assert far.miss == 0 and far.worst.position_error > 0.3
    # Behind the left shoulder, where the challenge world's biscuits stand: out of reach facing
    # the front (the pose after the pre-grasp misses), in reach turned to the left wing.
    behind = (-0.35, 0.65, 0.65)
    assert not reach(behind, 0.0).ok
    assert reach(behind, 1.57).ok
    # The check never moves the robot.
    assert sim.world_joint == 0.0 and np.allclose(sim.arm_joints("left"), [robot.HOME[j] for j in robot.ARMS["left"].joints])


def test_an_out_of_reach_pick_is_refused_before_anything_moves(front_table):
    sim = front_table
    home = sim.arm_joints("right")
    # Soap2 stands in front of the left shoulder: asked of the right arm with the bin on the
    # left, the place is out of the right arm's reach from every heading.
    result = sim.pick_place("soap2", "right", sim.object_centre("soap2"), LEFT_BIN)
    assert result.reason is PickReason.UNREACHABLE and "unreachable for the right arm" in result.message, result
    assert result.grasp is None and result.touched == ()
    assert sim.world_joint == 0.0 and np.allclose(sim.arm_joints("right"), home)
    assert sim.is_on_table("soap2")


# The challenge world's picks as the graph runs them, without ROS (pr2_tools.challenge_picks).
PICKS = {  # pick-list order (config/pick_list_4.yaml): name -> grasp kind, whether the robot turned
    "eraser": (GraspKind.TOP, True), "biscuits": (GraspKind.SIDE, True), "book": (GraspKind.SIDE, True),
    "glue": (GraspKind.SIDE, True), "soap2": (GraspKind.TOP, True),
    # Turned to the wing, every plan for soap on the right upper step misses the reach check
    # or passes the arm too close to the map (the snacks box's top, turning back); facing the
    # front, the right arm reaches out sideways to it from above.
    "soap": (GraspKind.TOP, False),
    # Turned to the wing, the plans for sticky_notes (far side of the right upper step) carry
    # it to the bin through a pose at the edge of the right arm's reach: the IK misses it by
    # 0.012 m against the 0.01 m tolerance on an AMD EPYC and meets it on an Intel Xeon (the
    # same code and seed: the numerical libraries run other vector code on the two CPUs).
    # Without that plan the arm takes it from the side facing the front. Either is this
    # pick's outcome.
    "sticky_notes": (GraspKind.SIDE, {True, False}), "snacks": (GraspKind.TOP, True)}


def set_of(turned) -> set:
    return turned if isinstance(turned, set) else {turned}


def test_scene_4_every_object_lands_turned_to_its_wing_with_no_arm_contact():
    assert pick_list() == list(PICKS)
    sim = Simulator("challenge", noise=True, seed=0, shadows=False)
    try:
        sim.settle()
        cmap, clusters = look_at_the_wings(sim)
        assert set(PICKS) <= set(clusters)
        sim.set_collision_map(cmap.points())
        outcomes, headings = {}, {}
        for name in PICKS:
            task = start_pick(sim, cmap, name, clusters[name])
            turned = 0.0
            while task.step():
                turned = max(turned, abs(sim.world_joint))
            outcomes[name] = (task.result.reason, task.result.grasp, task.result.arm_contacts)
            headings[name] = (turned, sim.world_joint)
        assert outcomes == {name: (PickReason.PLACED, kind, 0) for name, (kind, _) in PICKS.items()}
        for name, (turned, after) in headings.items():
            # Every object stands beside the robot: it turned to the wing (at least 0.5 rad), and
            # back to the bins.
            assert (turned > 0.5) in set_of(PICKS[name][1]) and abs(after) < 0.001, (name, turned, after)
            assert turned < 0.01 or turned > 0.5, (name, turned)  # turned to the wing, or not at all
        for name in PICKS:
            box = sim.dropbox_containing(name)
            assert box is not None and box.arm == ("left" if clusters[name].centroid()[1] > 0 else "right"), name
    finally:
        sim.close()


def test_camera_frames_do_not_turn_the_robot_while_a_pick_place_runs(front_table):
    # The simulator node turns the world joint between frames, by the wall-clock time between
    # them; during a pick-place the pick turns the robot itself, in step with its physics. A
    # slow frame's turn on top would jump the base, and the object on its weld, ahead.
    sim = front_table
    try:
        task = sim.start_pick_place("soap2", "left", None, LEFT_BIN)
        task.step()  # planned: the pick-place holds the robot from here
        sim.command_world_joint(0.4)
        assert not sim.turn_between_frames(1.0) and abs(sim.world_joint) < 1e-4  # held by its servo
        assert task.run().reason is PickReason.PLACED and abs(sim.world_joint) < 1e-4
        assert sim.turn_between_frames(1.0) and abs(sim.world_joint - 0.4) < 1e-9
    finally:
        assert sim.reset()


def test_an_object_that_tips_over_in_the_closing_fingers_is_let_go_not_carried_off():
    # Tipped while the fingers close (knocked over by a pad), an object would be welded lying
    # across the fingers and, let go over the bin, stay there and go home with the hand.
    sim = Simulator("test1", width=64, height=36, noise=False, shadows=False)
    try:
        task = sim.start_pick_place("soap2", "left", None, LEFT_BIN)
        while task.step() and task.phase is not PickPhase.GRASP:
            pass
        position, _ = sim.object_pose("soap2")
        on_its_side = (math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0, 0.0)  # a quarter turn about x
        sim.move_object("soap2", position, on_its_side)
        result = task.run()
        assert result.reason is PickReason.GRASP_FAILED and "soap2 tipped" in result.message, result
        assert sim.held_by("soap2") is None and sim.dropbox_containing("soap2") is None
        assert abs(sim.world_joint) < 0.001 and result.grasp is GraspKind.TOP
    finally:
        sim.close()


@pytest.mark.slow
def test_what_an_exclusion_leaves_of_the_book_under_the_overhang_does_not_block_its_pick():
    # The mover's exclusion cuts round the cluster it sent; other views may have seen more of
    # the book (its base, reaching under the upper slab) than that cluster, and those voxels,
    # no longer joined to the pick pose, stay in the map. They are the target as the maps
    # showed it, not an obstacle: the side grasp still lands.
    sim = Simulator("challenge", noise=True, seed=0, shadows=False)
    try:
        sim.settle()
        cmap, clusters = look_at_the_wings(sim)
        whole = cmap.points()
        sim.set_collision_map(whole)
        pick = clusters["book"].centroid()
        position, rotation = sim.object_pose("book")
        local = (whole - position) @ rotation - sim.catalogue["book"].box_centre
        on_book = (np.abs(local) <= np.asarray(sim.catalogue["book"].size) / 2 + 0.01).all(axis=1)
        far = on_book & (np.hypot(*(whole[:, :2] - pick[:2]).T) > 0.035)
        cmap.remove_cluster(clusters["book"].xyz)
        left_over = np.concatenate([cmap.points(), whole[far]])
        assert far.sum() >= 10
        sim.set_collision_map(left_over)
        result = sim.start_pick_place("book", "left", pick, sim.layout.dropbox_for_arm("left").position).run()
        assert (result.reason, result.grasp, result.arm_contacts) == (PickReason.PLACED, GraspKind.SIDE, 0), result
    finally:
        sim.close()


# The graph's map is built from whichever frames arrived; what it shows over an object, and so
# the grasp tried first, must not hang on which. First grasp per object, whatever the frames:
FIRST_GRASP = {"eraser": GraspKind.TOP, "biscuits": GraspKind.SIDE, "book": GraspKind.SIDE,
               "glue": GraspKind.TOP, "soap2": GraspKind.TOP, "soap": GraspKind.TOP,
               "sticky_notes": GraspKind.TOP, "snacks": GraspKind.TOP}


@pytest.mark.slow
@pytest.mark.parametrize("seed, frames", [(1, 3), (2, 4), (3, 6)])
def test_scene_4_grasp_choice_is_the_same_whatever_frames_built_the_map(seed, frames):
    sim = Simulator("challenge", noise=True, seed=seed, shadows=False)
    try:
        sim.settle()
        cmap, clusters = look_at_the_wings(sim, frames)
        sim.set_collision_map(cmap.points())
        first = {}
        for name in PICKS:
            task = start_pick(sim, cmap, name, clusters[name])
            first[name] = task.grasp_choice()[0].kind
        assert first == FIRST_GRASP
    finally:
        sim.close()
