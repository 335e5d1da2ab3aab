"""Pick-place: each arm drops into its own bin; bad requests are answered, not raised."""
import threading

import numpy as np
import pytest

from pr2_sim.simulator import Simulator

LEFT_BIN, RIGHT_BIN = (0.0, 0.71, 0.605), (0.0, -0.71, 0.605)


@pytest.fixture
def sim():
    simulator = Simulator("test1", width=128, height=72, noise=False)
    yield simulator
    simulator.close()


def test_each_arm_drops_into_its_own_bin(sim):
    right_box, left_box = (next(b for b in sim.layout.dropboxes if b.arm == arm) for arm in ("right", "left"))
    ok, reason = sim.pick_place("biscuits", "right", sim.object_centre("biscuits"), RIGHT_BIN)
    assert ok, reason
    assert right_box.contains(sim.object_centre("biscuits"))
    ok, reason = sim.pick_place("soap2", "left", sim.object_centre("soap2"), LEFT_BIN)
    assert ok, reason
    assert left_box.contains(sim.object_centre("soap2"))
    assert sim.object_centre("soap2")[1] > 0 > sim.object_centre("biscuits")[1]
    assert [g.name for g in sim.ground_truth()] == ["soap"]
    frame = sim.capture()
    ids = frame.object_ids[:frame.n_camera_points]
    table_points = frame.cloud.xyz[:frame.n_camera_points][(ids >= 0)]
    # Whatever is still seen of the picked objects is in the bins, not on the front table.
    picked = np.isin(ids[ids >= 0], [sim.object_names.index("biscuits"), sim.object_names.index("soap2")])
    assert (np.abs(table_points[picked, 1]) > 0.5).all()


@pytest.mark.parametrize("name, arm, pick, place, message", [
    ("soap", "middle", None, LEFT_BIN, "unknown arm"),
    ("cake", "left", (0.5, 0.0, 0.7), LEFT_BIN, "unknown object"),
    ("soap", "left", (0.5, 0.35, 0.7), LEFT_BIN, "from soap"),
    ("soap", "left", "nowhere", LEFT_BIN, "must be"),
    ("soap", "left", None, RIGHT_BIN, "unreachable"),
])
def test_bad_requests_return_false_with_a_reason(sim, name, arm, pick, place, message):
    pick = sim.object_centre("soap") if pick is None else pick
    ok, reason = sim.pick_place(name, arm, pick, place)
    assert not ok and message in reason
    assert sim.is_on_table("soap")


def test_an_object_already_in_a_bin_cannot_be_picked_again(sim):
    assert sim.pick_place("soap", "right", sim.object_centre("soap"), RIGHT_BIN)[0]
    ok, reason = sim.pick_place("soap", "right", sim.object_centre("soap"), RIGHT_BIN)
    assert not ok and "not on a table" in reason


def test_camera_keeps_rendering_during_a_pick(sim):
    task = sim.start_pick_place("soap", "left", sim.object_centre("soap"), LEFT_BIN)
    lifted = None
    while task.step():
        if task.phase == "carry" and lifted is None and sim.object_centre("soap")[2] > 0.8:
            frame = sim.capture()
            ids = frame.object_ids[:frame.n_camera_points]
            lifted = frame.cloud.xyz[:frame.n_camera_points][ids == sim.object_names.index("soap")]
    assert task.result[0], task.result[1]
    assert lifted is not None and (len(lifted) == 0 or lifted[:, 2].mean() > 0.75)


def test_pick_in_a_thread_while_capturing(sim):
    result = {}
    worker = threading.Thread(target=lambda: result.update(
        r=sim.pick_place("biscuits", "right", sim.object_centre("biscuits"), RIGHT_BIN)))
    worker.start()
    frames = 0
    while worker.is_alive():
        sim.capture()
        frames += 1
    worker.join()
    assert result["r"][0], result["r"][1]
    assert frames >= 1
