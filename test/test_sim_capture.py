"""Training captures: one object at a seeded random orientation on the stand."""
import numpy as np
import pytest

from pr2_sim.capture import CaptureStation
from pr2_sim.scenes import Scene, PlacedObject
from pr2_sim.simulator import Simulator

from catalogue_fixtures import make_mesh_catalogue


@pytest.fixture(scope="module")
def station():
    s = CaptureStation(width=256, height=144)
    yield s
    s.close()


def test_capture_is_reproducible_and_only_the_object(station):
    a, b = station.capture("soap", rng=5), station.capture("soap", rng=5)
    c = station.capture("soap", rng=6)
    assert len(a.cloud) > 50
    assert np.array_equal(a.cloud.xyz, b.cloud.xyz)
    assert not np.array_equal(a.quaternion, c.quaternion)
    # All points are on the object above the stand (the stand top is at 0.6 m).
    assert a.cloud.xyz[:, 2].min() > 0.6 - 1e-3
    assert np.linalg.norm(a.cloud.xyz[:, :2].mean(axis=0) - [0.6, 0.0]) < 0.12


def test_every_catalogue_object_can_be_captured_with_noise(station):
    for index, name in enumerate(station.names):
        capture = station.capture(name, rng=index, noise=True)
        assert len(capture.cloud) > 20, name


def test_unknown_object_is_rejected(station):
    with pytest.raises(ValueError, match="unknown object"):
        station.capture("cake")


def test_mesh_object_renders_in_a_scene(tmp_path):
    catalogue = make_mesh_catalogue(tmp_path)
    scene = Scene("dice", "tabletop", (PlacedObject("dice", 0.55, 0.0, 0.61),))
    sim = Simulator(scene, catalogue=catalogue, width=256, height=144, noise=False)
    truth = sim.ground_truth()
    assert truth[0].name == "dice" and truth[0].n_points > 20
    assert truth[0].centroid[2] == pytest.approx(0.65, abs=0.03)
    sim.step(0.5)  # the convex mesh rests on the table
    assert sim.object_position("dice")[2] == pytest.approx(0.61, abs=0.005)
    sim.close()
