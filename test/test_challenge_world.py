"""The course's challenge world (reference/tabletop-facts.md, "The challenge scene"): the twin
table's surfaces, the objects' poses, the floor clutter, and objects resting where placed."""
import math

import numpy as np
import pytest

from pr2_sim import furniture
from pr2_sim.objects import load_catalogue
from pr2_sim.scenes import footprints_overlap, load_scene

# The facts' surfaces: (top z, world x range, world y range).
FACT_SURFACES = [
    (0.825, (0.60, 1.10), (-0.50, 0.50)),
    (0.556, (0.35, 0.85), (-0.50, 0.50)),
    (0.55, (-0.65, 0.35), (0.50, 1.00)),
    (0.825, (-0.65, 0.35), (0.75, 1.25)),
    (0.55, (-0.65, 0.35), (-1.00, -0.50)),
    (0.825, (-0.65, 0.35), (-1.25, -0.75)),
]
# The facts' objects: x, y, z, roll, pitch, yaw.
FACT_OBJECTS = {
    "biscuits": (-0.3545, 0.7790, 0.550, 0, 0, 0), "book": (-0.0317, 0.7093, 0.550, 0, 0, -0.0001),
    "eraser": (-0.2115, 0.5583, 0.555, 0, 0, 0), "glue": (-0.2863, 0.8758, 0.8245, 0, 0, 0),
    "snacks": (-0.0958, -0.6658, 0.5485, 0.0702, -0.1193, -0.0179),
    "soap": (0.1084, -0.9482, 0.825, 0, 0, 0), "soap2": (-0.2932, -0.6278, 0.5525, 0, 0, -0.0008),
    "sticky_notes": (-0.2216, -0.9734, 0.825, 0, 0, 0),
}
# The facts' solids: (shape, world x range, world y range, z range); a cylinder's ellipse is
# inscribed in its x and y ranges.
FACT_SOLIDS = [
    ("box", (-0.65, 0.35), (0.50, 1.00), (0.45, 0.55)), ("box", (-0.65, 0.35), (-1.00, -0.50), (0.45, 0.55)),
    ("box", (-0.65, 0.35), (0.75, 1.25), (0.775, 0.825)), ("box", (-0.65, 0.35), (-1.25, -0.75), (0.775, 0.825)),
    ("cylinder", (-0.65, 0.35), (0.90, 1.00), (0.50, 0.80)), ("cylinder", (-0.65, 0.35), (-1.00, -0.90), (0.50, 0.80)),
    ("box", (0.35, 0.85), (-0.50, 0.50), (0.456, 0.556)), ("box", (0.60, 1.10), (-0.50, 0.50), (0.775, 0.825)),
    ("cylinder", (0.75, 0.85), (-0.50, 0.50), (0.50, 0.80)),
    ("cylinder", (0.50, 0.70), (-0.10, 0.10), (0.0, 0.50)), ("cylinder", (-0.25, -0.05), (0.65, 0.85), (0.0, 0.50)),
    ("cylinder", (-0.25, -0.05), (-0.85, -0.65), (0.0, 0.50)),
]
WITHIN = 0.002  # the solids' tolerance against the facts


def world_rectangle(table, top):
    x0, x1, y0, y1 = top
    corners = np.array([[x0, y0], [x0, y1], [x1, y0], [x1, y1]])
    c, s = math.cos(table.yaw), math.sin(table.yaw)
    world = corners @ np.array([[c, s], [-s, c]]) + (table.x, table.y)
    return world.min(axis=0), world.max(axis=0)


def by_position(items):
    return sorted(items, key=lambda s: tuple(np.round(np.concatenate([np.ravel(v) for v in s[1:4]]), 2)))


def test_twin_table_has_the_six_surfaces_of_the_facts():
    table = furniture.TWIN_TABLE.table("twin_table")
    assert (table.x, table.y) == (0.6, 0.0) and table.yaw == pytest.approx(3.14, abs=0.002)
    found = by_position((h, *world_rectangle(table, top)) for top, h in zip(table.tops, table.heights))
    expected = by_position((h, np.array([x[0], y[0]]), np.array([x[1], y[1]])) for h, x, y in FACT_SURFACES)
    assert len(found) == 6
    for (h, low, high), (fh, flow, fhigh) in zip(found, expected):
        assert h == fh
        np.testing.assert_allclose(low, flow, atol=WITHIN)
        np.testing.assert_allclose(high, fhigh, atol=WITHIN)
    assert {round(h, 3) for h in table.heights} == {0.55, 0.556, 0.825}  # three heights


def test_the_surface_under_a_point_is_the_highest_top_or_the_one_below_a_height():
    table = furniture.TWIN_TABLE.table("twin_table")
    points = np.array([[0.0, 0.6], [0.0, 0.9], [0.0, -0.6], [0.0, -1.1], [0.45, 0.0], [0.8, 0.0],
                       [0.0, 0.0], [0.0, 1.3], [2.0, 0.0]])
    np.testing.assert_allclose(table.height_at(points),
                               [0.55, 0.825, 0.55, 0.825, 0.556, 0.825, np.nan, np.nan, np.nan])
    # Under the overhang a point at the lower step's height is on the lower step.
    np.testing.assert_allclose(table.height_at(points, below=0.6),
                               [0.55, 0.55, 0.55, np.nan, 0.556, 0.556, np.nan, np.nan, np.nan])
    # The robot's base (0.66 m square at the origin) stands in the table's opening; facing a
    # wing it covers the same square.
    base = np.stack(np.meshgrid(np.linspace(-0.33, 0.33, 9), np.linspace(-0.33, 0.33, 9)), -1).reshape(-1, 2)
    assert not table.covers(base).any()


def built_solids(sim):
    """(shape, world x range, world y range, z range, geom id) of each solid the MuJoCo world
    built for the twin table, from the compiled geoms."""
    import mujoco

    solids = []
    for i in range(sim.model.ngeom):
        geom = sim.model.geom(i)
        if not geom.name.startswith("twin_table_"):
            continue
        centre, rotation = sim.data.geom_xpos[i], sim.data.geom_xmat[i].reshape(3, 3)
        if geom.type[0] == mujoco.mjtGeom.mjGEOM_MESH:  # its vertices, in the world
            start, count = sim.model.mesh_vertadr[geom.dataid[0]], sim.model.mesh_vertnum[geom.dataid[0]]
            vertices = sim.model.mesh_vert[start:start + count] @ rotation.T + centre
            low, high = vertices.min(axis=0), vertices.max(axis=0)
            shape = "cylinder"
        else:
            size = geom.size.copy()
            if geom.type[0] == mujoco.mjtGeom.mjGEOM_CYLINDER:
                size = np.array([size[0], size[0], size[1]])
            extent = np.abs(rotation) @ size
            low, high = centre - extent, centre + extent
            shape = "box" if geom.type[0] == mujoco.mjtGeom.mjGEOM_BOX else "cylinder"
        solids.append((shape, (low[0], high[0]), (low[1], high[1]), (low[2], high[2]), i))
    return solids


def test_twin_table_is_built_of_the_solids_of_the_facts():
    """Each slab, support and pedestal is its own geom within 2 mm of the facts; the elliptic
    supports (convex meshes) are within 2 mm of their ellipse all round."""
    pytest.importorskip("mujoco")
    import mujoco
    from pr2_sim.simulator import Simulator

    sim = Simulator("challenge", width=64, height=36, noise=False, shadows=False)
    try:
        found = by_position(built_solids(sim))
        expected = by_position(FACT_SOLIDS)
        assert len(found) == len(expected) == 12
        for (shape, *ranges, geom), (fact_shape, *fact_ranges) in zip(found, expected):
            assert shape == fact_shape, fact_ranges
            np.testing.assert_allclose(ranges, fact_ranges, atol=WITHIN, err_msg=str(fact_ranges))
            if shape != "cylinder":
                continue
            # Rays from outside at mid height, towards the axis: each hits the ellipse.
            (x0, x1), (y0, y1), (z0, z1) = fact_ranges
            centre, semi = np.array([(x0 + x1) / 2, (y0 + y1) / 2]), np.array([(x1 - x0) / 2, (y1 - y0) / 2])
            angles = np.linspace(0, 2 * np.pi, 73)[:-1]
            boundary = centre + semi * np.column_stack([np.cos(angles), np.sin(angles)])
            for target in boundary:
                direction = np.append(target - centre, 0.0)
                direction /= np.linalg.norm(direction)
                start = np.append(centre, (z0 + z1) / 2) + 2.0 * direction
                distance = mujoco.mj_rayMesh(sim.model, sim.data, geom, start, -direction) \
                    if sim.model.geom_type[geom] == mujoco.mjtGeom.mjGEOM_MESH else None
                if distance is None:
                    break  # a round pedestal: its radius is checked by its ranges
                hit = start[:2] - distance * direction[:2]
                assert np.linalg.norm(hit - target) < WITHIN, (fact_ranges, target, hit)
    finally:
        sim.close()


def test_challenge_objects_stand_at_the_course_poses():
    scene = load_scene("challenge")
    assert scene.layout == "twin_table" and sorted(scene.object_names) == sorted(FACT_OBJECTS)
    for placed in scene.objects:
        x, y, z, roll, pitch, yaw = FACT_OBJECTS[placed.name]
        assert (placed.x, placed.y, placed.z) == (x, y, z), placed.name
        assert (placed.roll, placed.pitch, placed.yaw) == (roll, pitch, yaw), placed.name


def test_challenge_objects_stand_on_the_surface_below_them_and_apart():
    """Each object's footprint is on one surface (the lower step reaching under an overhang
    counts as the step), its bottom at that surface's height; biscuits and book stand partly
    under the overhang, snacks reaches up past the gap under it."""
    scene = load_scene("challenge")
    table = scene.furniture.table("twin_table")
    catalogue = load_catalogue()
    footprints = {}
    for placed in scene.objects:
        model = catalogue[placed.name]
        footprint = model.footprint(placed.x, placed.y, placed.yaw)
        heights = table.height_at(footprint, below=placed.z + 0.01)
        assert np.ptp(heights) == 0, placed.name  # not across a riser
        # On the surface it stands on (the tilted snacks box within its tilt).
        assert placed.z + model.bottom_z == pytest.approx(heights[0], abs=0.003), placed.name
        footprints[placed.name] = footprint
    for name in ("biscuits", "book"):  # partly under the left upper slab (y from 0.75)
        assert footprints[name][:, 1].min() < 0.75 < footprints[name][:, 1].max(), name
    assert catalogue["snacks"].size[2] > 0.775 - 0.55  # taller than the gap under the slab
    names = list(footprints)
    for i, first in enumerate(names):
        for second in names[i + 1:]:
            assert not footprints_overlap(footprints[first], footprints[second]), (first, second)


def test_three_robot_bases_stand_on_the_floor_far_away():
    clutter = furniture.TWIN_TABLE.clutter
    np.testing.assert_allclose([(c.x, c.y) for c in clutter], [(1.52, 3.26), (-1.42, 2.22), (3.03, -3.44)])
    assert all(c.height < 0.1 and c.radius == pytest.approx(0.165) for c in clutter)
    assert furniture.TABLETOP.clutter == ()


def test_challenge_objects_rest_where_they_are_placed():
    """Placed at the course's poses, nothing stands in a solid, and after physics settles
    every object is where it was placed: all but snacks within 0.5 mm and 2 mrad. Snacks,
    placed tilted with its top at the upper slab's front face, stands on one edge of its
    base with its centre of mass over the raised side, away from the slab: no resting pose,
    it rocks back onto its base (its origin moves under 3 mm) and ends upright."""
    pytest.importorskip("mujoco")
    import mujoco
    from pr2_sim.simulator import Simulator

    sim = Simulator("challenge", width=64, height=36, noise=False, shadows=False)
    try:
        assert {"create_0", "create_1", "create_2"} <= {sim.model.geom(i).name for i in range(sim.model.ngeom)}
        mujoco.mj_forward(sim.model, sim.data)
        depths = [-sim.data.contact[i].dist for i in range(sim.data.ncon)]
        assert max(depths, default=0.0) < 0.001  # no object placed inside a solid or another object
        start = {name: sim.object_pose(name) for name in sim.object_names}
        position, rotation = start["snacks"]
        model = sim.catalogue["snacks"]
        corners = model.box_corners() @ rotation.T + position
        low = corners[np.argsort(corners[:, 2])]
        assert low[1, 2] - low[0, 2] < 1e-4 < 0.005 < low[2, 2] - low[0, 2]  # on an edge: two corners down
        edge, com = low[1, :2] - low[0, :2], (position + rotation @ model.box_centre)[:2] - low[0, :2]

        def side(xy):  # signed distance from the edge's line, m
            return float(edge[0] * xy[1] - edge[1] * xy[0]) / float(np.linalg.norm(edge))

        # the raised corners, and the top corner at the right upper slab (the lowest y)
        raised, slab = side(low[2, :2] - low[0, :2]), side(corners[np.argmin(corners[:, 1]), :2] - low[0, :2])
        assert side(com) * raised > 0 and abs(side(com)) > 0.01 and slab * raised < 0
        sim.step(2.0)
        for name in sim.object_names:
            (position, rotation), (position0, rotation0) = sim.object_pose(name), start[name]
            turn = np.arccos(np.clip((np.trace(rotation0.T @ rotation) - 1) / 2, -1, 1))
            if name == "snacks":
                assert np.linalg.norm(position - position0) < 0.003
                assert rotation[2, 2] > math.cos(0.01)  # upright
            else:
                assert np.linalg.norm(position - position0) < 0.0005, name
                assert turn < 0.002, name
            assert sim.is_on_table(name), name
    finally:
        sim.close()


def test_the_camera_sees_under_the_overhang():
    """Turned to a wing, the camera sees the lower step's top under the upper slab and the
    support set back under it, not a riser at the slab's edge."""
    pytest.importorskip("mujoco")
    from pr2_sim.camera import NOT_AN_OBJECT
    from pr2_sim.simulator import Simulator

    sim = Simulator("challenge", width=512, height=288, noise=False, shadows=False)
    try:
        for yaw, side in ((1.57, 1.0), (-1.57, -1.0)):
            sim.command_world_joint(yaw)
            while not sim.advance_world_joint(1.0):
                pass
            frame = sim.capture()
            table = frame.cloud.xyz[frame.object_ids == NOT_AN_OBJECT]
            x, y, z = table[:, 0], side * table[:, 1], table[:, 2]
            wing = (x > -0.6) & (x < 0.3)
            shelf = wing & (y > 0.77) & (y < 0.88) & (np.abs(z - 0.55) < 0.005)  # step under the slab
            riser = wing & (y > 0.7) & (y < 0.88) & (z > 0.57) & (z < 0.76)  # nothing stands there
            support = wing & (np.abs(y - 0.90) < 0.01) & (z > 0.56) & (z < 0.76)  # its face
            assert shelf.sum() > 500 and support.sum() > 200, (shelf.sum(), support.sum())
            assert riser.sum() == 0, np.percentile(table[riser], [0, 50, 100], axis=0)
    finally:
        sim.close()


def test_perception_finds_all_eight_objects_turned_to_each_wing():
    """Both wings, both heights, nothing from the floor: the robot turned to +-1.57, one noisy
    full-resolution frame each, the runtime path with config/perception_challenge.yaml."""
    pytest.importorskip("mujoco")
    from pr2_perception.classifier import load_model
    from pr2_perception.frames import IDENTITY
    from pr2_perception.pipeline import cluster_objects, filter_scene, load_params, recognise
    from pr2_perception.paths import resolve_data_path
    from pr2_sim.simulator import Simulator
    from pr2_tools import defaults
    from pr2_tools.scene_check import cluster_truth

    params = load_params(resolve_data_path("config/perception_challenge.yaml"))
    model = load_model(defaults.model_path(params), params.classifier.feature_config)
    sim = Simulator("challenge", noise=True, seed=0)
    try:
        for yaw, wing in ((1.57, {"biscuits", "book", "eraser", "glue"}),
                          (-1.57, {"snacks", "soap", "soap2", "sticky_notes"})):
            sim.command_world_joint(yaw)
            while not sim.advance_world_joint(1.0):
                pass
            frame = sim.capture()
            objects, _, _ = filter_scene(frame.cloud, params, to_working=IDENTITY)
            clusters, _ = cluster_objects(objects, params)
            labels, _, _ = recognise(clusters, model, params)
            truths = cluster_truth(clusters, frame)
            assert sorted(truths) == sorted(wing)  # one cluster per object, none of the floor
            assert list(labels) == truths
            centroids = {g.name: g.centroid for g in sim.ground_truth(frame)}
            for truth, cluster in zip(truths, clusters):
                assert np.linalg.norm(cluster.xyz.mean(axis=0) - centroids[truth]) < 0.02, truth
    finally:
        sim.close()


def test_scene_check_looks_at_each_wing_of_the_challenge():
    """scene_check takes the challenge's views from its pick list's turns (without the turn
    back) and checks it with its own perception file; a test scene straight ahead."""
    from pr2_perception.paths import config_dir
    from pr2_tools.scene_check import params_groups, scene_turns, scene_views

    assert scene_turns("challenge") == [1.57, -1.57] and scene_turns("test1") == []
    views = scene_views(["test1", "challenge"])
    assert views == [("test1", None), ("challenge", 1.57), ("challenge", -1.57)]
    assert scene_views(["test1"], [0.5]) == [("test1", 0.5)]
    groups = params_groups(views, None)
    assert groups[config_dir() / "perception_challenge.yaml"] == views[1:]
    assert list(params_groups(views, "mine.yaml")) == ["mine.yaml"]


def test_scene_check_counts_the_objects_in_view():
    """Straight ahead a scene's objects are all of them; turned, those the camera sees. (No
    model: every cluster is unknown, the clusters' true objects are what is checked.)"""
    pytest.importorskip("mujoco")
    from pr2_perception.paths import config_dir
    from pr2_perception.pipeline import load_params
    from pr2_tools.scene_check import check_scene

    ahead = check_scene("test1", None, load_params(config_dir() / "perception.yaml"))
    assert ahead.scene == "test1" and sorted(ahead.objects) == ["biscuits", "soap", "soap2"]
    assert sorted(t for t, _, _, _ in ahead.detections) == sorted(ahead.objects)
    left = check_scene("challenge", None, load_params(config_dir() / "perception_challenge.yaml"),
                       turn=1.57)
    assert left.scene == "challenge (yaw 1.57)"
    assert sorted(left.objects) == ["biscuits", "book", "eraser", "glue"]
    assert sorted(t for t, _, _, _ in left.detections) == sorted(left.objects)
    assert left.recognised == []  # no model, no labels


def entries_names(entries):
    return [entry["object_name"] for entry in entries]


@pytest.mark.dds
@pytest.mark.slow
def test_scene_4_end_to_end(tmp_path):
    """`demo --scenes 4`: the robot turns to each wing and back, recognises all eight objects,
    writes output_4.yaml in the course's format, and all eight land in the right bin."""
    import subprocess
    import sys

    import yaml

    demo = subprocess.run(
        # 600 s: on the slower machine kind the picks' planning shares two cores with the
        # graph, and the scene has taken from 1 to over 5 minutes.
        [sys.executable, "-m", "pr2_tools.demo", "--scenes", "4", "--output-dir", str(tmp_path),
         "--timeout", "600"],
        capture_output=True, text=True, timeout=750,
    )
    assert demo.returncode == 0, demo.stdout[-3000:] + demo.stderr[-3000:]
    entries = yaml.safe_load((tmp_path / "output_4.yaml").read_text())["object_list"]
    assert [e["object_name"] for e in entries] == [
        "eraser", "biscuits", "book", "glue", "soap2", "soap", "sticky_notes", "snacks"]  # pick-list order
    for entry in entries:
        assert list(entry) == ["test_scene_num", "arm_name", "object_name", "pick_pose", "place_pose"]
        assert entry["test_scene_num"] == 4
        left = entry["pick_pose"]["position"]["y"] > 0
        assert entry["arm_name"] == ("left" if left else "right")
        assert entry["place_pose"]["position"] == {"x": 0.475, "y": 0.25 if left else -0.25, "z": 0.556}
    card = (tmp_path / "scorecard.md").read_text()
    row = next(line for line in card.splitlines() if line.startswith("| 4 |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[1] == "8/8" and cells[2].startswith("PASS"), card
    mean_error, max_error = (float(v) for v in cells[3].split("/"))
    assert max_error < 2.0, card
    numbers = yaml.safe_load((tmp_path / "scorecard_4.yaml").read_text())
    assert (numbers["recognised"], numbers["passed"]) == (8, True), numbers
    # The pick routine turns the robot to each object's wing and grasps it from the side where
    # the upper slab or a neighbour is over it: all eight land, and no arm touches anything.
    log = (tmp_path / "logs" / "scene_4.log").read_text()
    landed = {name for name in entries_names(entries) if f"pick-place of {name}: success" in log}
    assert landed == set(entries_names(entries)), log[-3000:]
    assert (cells[4], cells[5]) == ("8/8", "0"), card  # in the right bin, arm contacts
    turns = [line.split("looked at yaw ")[1].split(":")[0] for line in log.splitlines() if "looked at yaw" in line]
    assert turns == ["1.57", "-1.57", "0"]
