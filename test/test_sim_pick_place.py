"""Pick-place: each arm drops into its own bin; bad requests are answered, not raised."""
import threading
import time

import numpy as np
import pytest

from pr2_pick_place.results import PickReason
from pr2_sim.pick_place import PickPhase
from pr2_sim.simulator import Simulator

LEFT_BIN, RIGHT_BIN = (0.0, 0.71, 0.605), (0.0, -0.71, 0.605)


@pytest.fixture
def sim():
    simulator = Simulator("test1", width=128, height=72, noise=False)
    yield simulator
    simulator.close()


def test_each_arm_drops_into_its_own_bin(sim):
    right_box, left_box = (next(b for b in sim.layout.dropboxes if b.arm == arm) for arm in ("right", "left"))
    result = sim.pick_place("biscuits", "right", sim.object_centre("biscuits"), RIGHT_BIN)
    assert result.success and result.reason is PickReason.PLACED, result
    assert result.message == "biscuits placed in the right (green) dropbox by the right arm"
    assert right_box.contains(sim.object_centre("biscuits"))
    result = sim.pick_place("soap2", "left", sim.object_centre("soap2"), LEFT_BIN)
    assert result.success, result
    assert left_box.contains(sim.object_centre("soap2"))
    assert sim.object_centre("soap2")[1] > 0 > sim.object_centre("biscuits")[1]
    assert [g.name for g in sim.ground_truth()] == ["soap"]
    frame = sim.capture()
    ids = frame.object_ids[:frame.n_camera_points]
    table_points = frame.cloud.xyz[:frame.n_camera_points][(ids >= 0)]
    # Whatever is still seen of the picked objects is in the bins, not on the front table.
    picked = np.isin(ids[ids >= 0], [sim.object_names.index("biscuits"), sim.object_names.index("soap2")])
    assert (np.abs(table_points[picked, 1]) > 0.5).all()


@pytest.mark.parametrize("name, arm, pick, place, reason, message", [
    ("soap", "middle", None, LEFT_BIN, PickReason.UNKNOWN_ARM, "unknown arm"),
    ("cake", "left", (0.5, 0.0, 0.7), LEFT_BIN, PickReason.UNKNOWN_OBJECT, "unknown object"),
    ("soap", "left", (0.5, 0.35, 0.7), LEFT_BIN, PickReason.POSE_TOO_FAR, "from soap"),
    ("soap", "left", "nowhere", LEFT_BIN, PickReason.BAD_REQUEST, "must be"),
    ("soap", "left", (0.5, float("nan"), 0.7), LEFT_BIN, PickReason.BAD_REQUEST, "must be finite"),
    ("soap", "left", None, RIGHT_BIN, PickReason.UNREACHABLE, "the place position is unreachable"),
])
def test_bad_requests_are_refused_with_a_reason(sim, name, arm, pick, place, reason, message):
    pick = sim.object_centre("soap") if pick is None else pick
    result = sim.pick_place(name, arm, pick, place)
    assert not result.success and result.reason is reason and message in result.message, result
    # Refused before the arm moved: nothing touched, and no contact count in the line.
    assert result.touched == () and str(result) == result.message
    assert sim.is_on_table("soap")


def test_an_object_already_in_a_bin_cannot_be_picked_again(sim):
    assert sim.pick_place("soap", "right", sim.object_centre("soap"), RIGHT_BIN).success
    result = sim.pick_place("soap", "right", sim.object_centre("soap"), RIGHT_BIN)
    assert result.reason is PickReason.NOT_ON_TABLE and "not on a table" in result.message


def scene_pose_error(sim, name):
    """(metres, radians) between where ``name`` is and its scene pose."""
    from scipy.spatial.transform import Rotation

    placed = sim.scene.object(name)
    position, rotation = sim.object_pose(name)
    w, x, y, z = placed.quaternion
    turn = Rotation.from_matrix(rotation) * Rotation.from_quat([x, y, z, w]).inv()
    return float(np.linalg.norm(position - placed.position)), float(turn.magnitude())


def test_reset_puts_the_scene_back_and_is_refused_during_a_pick(sim):
    home = {arm: sim.arm_joints(arm) for arm in ("left", "right")}
    assert sim.pick_place("soap", "right", sim.object_centre("soap"), RIGHT_BIN).success
    assert sim.dropbox_containing("soap") is not None

    # A pick under way (it holds the pick lock from its first step): reset changes nothing.
    task = sim.start_pick_place("biscuits", "left", sim.object_centre("biscuits"), LEFT_BIN)
    while task.phase is not PickPhase.CARRY:
        assert task.step(), task.result
    carried = sim.object_position("biscuits")
    assert sim.reset() is False
    assert sim.held_by("biscuits") == "left"
    assert np.array_equal(sim.object_position("biscuits"), carried)
    assert sim.dropbox_containing("soap") is not None
    while task.step():
        pass

    assert sim.reset() is True
    for name in sim.object_names:
        distance, angle = scene_pose_error(sim, name)
        assert distance < 0.001 and angle < 0.01, (name, distance, angle)
        assert sim.is_on_table(name) and sim.held_by(name) is None
    for arm, joints in home.items():
        assert np.allclose(sim.arm_joints(arm), joints), arm
    assert [g.name for g in sim.ground_truth()] == sim.object_names
    # The scene is pickable again, as at the start.
    assert sim.pick_place("soap", "right", sim.object_centre("soap"), RIGHT_BIN).success


def test_camera_keeps_rendering_during_a_pick(sim):
    task = sim.start_pick_place("soap", "left", sim.object_centre("soap"), LEFT_BIN)
    lifted = None
    while task.step():
        if task.phase is PickPhase.CARRY and lifted is None and sim.object_centre("soap")[2] > 0.8:
            frame = sim.capture()
            ids = frame.object_ids[:frame.n_camera_points]
            lifted = frame.cloud.xyz[:frame.n_camera_points][ids == sim.object_names.index("soap")]
    assert task.result.success, task.result
    # The frame taken mid-carry shows the soap, and shows it up in the air (the table top
    # is at 0.61 m), where the physics had carried it.
    assert lifted is not None and len(lifted) > 0
    assert lifted[:, 2].mean() > 0.75


RATE = 15.0  # Hz: the sim node's default camera rate


@pytest.fixture
def unshadowed_sim():
    # The shadow pass costs about 0.2 s a frame on a software renderer whatever the
    # resolution; without it a 128 x 72 frame takes about 10 ms, well inside RATE.
    simulator = Simulator("test1", width=128, height=72, noise=False, shadows=False)
    yield simulator
    simulator.close()


def test_pick_in_a_thread_while_capturing(unshadowed_sim):
    # The pick runs in a thread at 4x real time (about 3 s of wall clock for its ~12 s of
    # simulated time); this thread is the camera loop, paced at RATE as the sim node paces it.
    sim = unshadowed_sim
    result = {}
    worker = threading.Thread(target=lambda: result.update(
        r=sim.pick_place("biscuits", "right", sim.object_centre("biscuits"), RIGHT_BIN,
                         real_time_factor=4.0)))
    soap = sim.object_names.index("soap")
    times, soap_points = [], []
    start = time.monotonic()
    worker.start()
    while worker.is_alive():
        started = time.monotonic()
        frame = sim.capture()
        times.append(frame.time)
        soap_points.append(int(np.count_nonzero(frame.object_ids[:frame.n_camera_points] == soap)))
        time.sleep(max(0.0, 1.0 / RATE - (time.monotonic() - started)))
    elapsed = time.monotonic() - start
    worker.join()
    assert result["r"].success, result["r"]
    # The camera went on all through the pick: a frame renders in milliseconds against the
    # pick's seconds, so many frames of many moments (none waited for the pick to end; two
    # may show the same moment, before its physics starts); how many depends on the
    # machine's load, so the count asked for is a small one.
    assert elapsed > 1.0
    assert len(set(times)) >= 5
    # The frames interleave with the pick's physics: their times run from its start to its
    # end instead of all waiting for it, and every one shows the soap on the table.
    assert times == sorted(times)
    assert times[0] < 1.0 and times[-1] > sim.time - 1.0
    assert min(soap_points) > 0


def test_a_release_moves_off_an_object_sticking_out_of_the_bin():
    # Scene 2's left-bin sequence: the book lands standing on end, higher than the rim,
    # so soap2 and then glue are let go over the bin's clear end, not on top of the book
    # (where the fingers touched soap2 when glue was let go over it).
    sim = Simulator("test2", width=128, height=72, noise=False)
    try:
        left_bin = next(box for box in sim.layout.dropboxes if box.arm == "left")
        for name in ("book", "soap2", "glue"):
            result = sim.pick_place(name, "left", sim.object_centre(name), LEFT_BIN)
            assert result.success and result.arm_contacts == 0, result
            assert str(result).endswith("arm contacts: 0")
            assert sim.dropbox_containing(name) is left_bin
        assert sim.pile_top(left_bin, LEFT_BIN, 0.05) > left_bin.rim_height  # the book stands
        assert abs(sim.object_centre("soap2")[0] - LEFT_BIN[0]) > 0.1  # let go at an end
    finally:
        sim.close()
