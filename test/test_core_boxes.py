"""Oriented boxes about the support surface's normal (pr2_perception.boxes), on synthetic
boxes with known pose and size: the box's surfaces on a 5 mm grid (the filter's voxel leaf)
with noise, and boxes as the camera sees them (only the faces turned to it)."""
import numpy as np
import pytest

from pr2_perception.boxes import oriented_box
from pr2_perception.synthetic import box_surface
from pr2_sim.analytic import Box, render

YAW_TOLERANCE = np.radians(5.0)
SIZE_TOLERANCE = 0.01  # m
NOISE = 0.0015  # m, Gaussian per coordinate: about a Kinect's depth noise at 1 m (the simulated
# camera's own points have none; its noise is the separate haze)


def yaw_error(found: float, true: float) -> float:
    """The angle between two yaws of a box, whose footprint looks the same every half turn."""
    return abs((found - true + np.pi / 2) % np.pi - np.pi / 2)


def rotation_about_z(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


CASES = [  # (yaw in degrees, size: long side, short side, height)
    (0.0, (0.19, 0.06, 0.15)),
    (17.0, (0.14, 0.065, 0.10)),
    (-33.0, (0.065, 0.04, 0.105)),
    (45.0, (0.13, 0.02, 0.206)),
    (60.0, (0.30, 0.12, 0.05)),
    (-80.0, (0.054, 0.032, 0.133)),
    (89.0, (0.165, 0.06, 0.235)),
    (123.0, (0.10, 0.07, 0.04)),
]


@pytest.mark.parametrize("yaw_degrees, size", CASES)
def test_yaw_and_size_of_noisy_box_surfaces(yaw_degrees, size):
    yaw = np.radians(yaw_degrees)
    centre = np.array([0.55, -0.1, 0.61 + size[2] / 2])
    points = box_surface(centre, size, spacing=0.005, yaw=yaw).xyz.astype(np.float64)
    rng = np.random.default_rng(int(yaw_degrees * 10) % 1000)
    points += rng.normal(0.0, NOISE, points.shape)

    box = oriented_box(points)

    assert yaw_error(box.yaw, yaw) < YAW_TOLERANCE, np.degrees(box.yaw)
    np.testing.assert_allclose(box.size, size, atol=SIZE_TOLERANCE)
    np.testing.assert_allclose(box.center, centre, atol=SIZE_TOLERANCE / 2)
    np.testing.assert_allclose(box.rotation[:, 2], (0.0, 0.0, 1.0))  # turned about z only


@pytest.mark.parametrize("yaw_degrees, size", CASES[::2])
def test_boxes_as_the_camera_sees_them(yaw_degrees, size):
    """Ray-cast from the PR2's head: the top and two or three sides, none of the back."""
    yaw = np.radians(yaw_degrees)
    centre = (0.6, 0.05, 0.61 + size[2] / 2)
    cloud, labels = render([Box(centre, size, rotation_about_z(yaw), label=0)], 512, 288,
                           floor=False, seed=1)
    points = cloud.xyz[labels == 0].astype(np.float64)
    assert len(points) > 100  # the box is in view

    box = oriented_box(points)

    assert yaw_error(box.yaw, yaw) < YAW_TOLERANCE, np.degrees(box.yaw)
    np.testing.assert_allclose(box.size, size, atol=SIZE_TOLERANCE)


def test_the_box_is_canonical_long_side_first_within_a_quarter_turn():
    rng = np.random.default_rng(3)
    for yaw in rng.uniform(-np.pi, np.pi, 20):
        points = box_surface((0.0, 0.0, 0.05), (0.08, 0.2, 0.1), spacing=0.01, yaw=yaw).xyz
        box = oriented_box(points)
        assert box.size[0] >= box.size[1]
        assert -np.pi / 2 < box.yaw <= np.pi / 2
        # The axes are right-handed: a rotation, not a reflection.
        np.testing.assert_allclose(box.rotation.T @ box.rotation, np.eye(3), atol=1e-12)
        assert np.linalg.det(box.rotation) == pytest.approx(1.0)
        # The long side was the box's y: a quarter turn from its yaw.
        assert yaw_error(box.yaw, yaw + np.pi / 2) < np.radians(1.0)


def test_quaternion_is_the_rotation_about_z():
    points = box_surface((0.5, 0.0, 0.7), (0.2, 0.1, 0.05), spacing=0.005, yaw=np.radians(30)).xyz
    box = oriented_box(points)
    half = box.yaw / 2
    np.testing.assert_allclose(box.quaternion, (0.0, 0.0, np.sin(half), np.cos(half)), atol=1e-9)
    assert box.yaw == pytest.approx(np.radians(30), abs=np.radians(0.5))


def test_box_about_a_tilted_axis():
    """A surface that is not level (a cloud in a frame that was never levelled): the box's
    third axis is the normal it was given, and its footprint is found in that surface."""
    yaw, size = np.radians(25.0), (0.18, 0.07, 0.12)
    points = box_surface((0.0, 0.0, size[2] / 2), size, spacing=0.005, yaw=yaw).xyz.astype(float)
    tilt = np.radians(20.0)  # about x
    c, s = np.cos(tilt), np.sin(tilt)
    to_tilted = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    offset = np.array([0.4, 0.2, 0.8])
    box = oriented_box(points @ to_tilted.T + offset, axis=to_tilted[:, 2] * 3.0)  # any length

    np.testing.assert_allclose(box.rotation[:, 2], to_tilted[:, 2], atol=1e-12)
    np.testing.assert_allclose(box.size, size, atol=1e-3)
    np.testing.assert_allclose(box.center, to_tilted @ (0.0, 0.0, size[2] / 2) + offset, atol=1e-3)
    long_side = to_tilted @ rotation_about_z(yaw)[:, 0]
    assert abs(box.rotation[:, 0] @ long_side) == pytest.approx(1.0, abs=1e-4)


def test_degenerate_clouds_give_degenerate_boxes():
    one = oriented_box([[0.5, 0.1, 0.7]])
    np.testing.assert_array_equal(one.size, 0.0)
    np.testing.assert_allclose(one.center, (0.5, 0.1, 0.7))
    assert one.yaw == 0.0  # no footprint to turn: the frame's own x
    line = oriented_box([[0.0, 0.0, 0.6], [0.3, 0.3, 0.6], [0.1, 0.1, 0.6]])
    np.testing.assert_allclose(line.size, (np.hypot(0.3, 0.3), 0.0, 0.0), atol=1e-12)
    assert line.yaw == pytest.approx(np.pi / 4)


@pytest.mark.parametrize("xyz, axis, message", [
    (np.zeros((0, 3)), (0, 0, 1), "N >= 1"),
    (np.zeros((5, 2)), (0, 0, 1), r"\(N, 3\)"),
    ([[0.0, np.nan, 0.0]], (0, 0, 1), "finite"),
    ([[0.0, 0.0, 0.0]], (0, 0, 0), "non-zero"),
    ([[0.0, 0.0, 0.0]], (0, 1), "non-zero"),
])
def test_bad_input_is_refused_with_the_reason(xyz, axis, message):
    with pytest.raises(ValueError, match=message):
        oriented_box(xyz, axis)


@pytest.mark.parametrize("trim", [-0.1, 0.5, float("nan")])
def test_a_trim_outside_0_to_one_half_is_refused(trim):
    with pytest.raises(ValueError, match="trim"):
        oriented_box([[0.0, 0.0, 0.0]], trim=trim)


def test_trim_leaves_stray_points_out_of_the_box():
    """A few haze points a centimetre off a face, as the filter leaves some: trimmed, the box
    keeps the object's size; untrimmed, it takes them in."""
    size = (0.14, 0.065, 0.10)
    points = box_surface((0.5, 0.0, 0.66), size, spacing=0.005).xyz.astype(np.float64)
    stray = np.array([[0.5, 0.0325 + 0.01, 0.66], [0.5 + 0.07 + 0.012, 0.01, 0.65]])
    points = np.concatenate([points, stray])
    np.testing.assert_allclose(oriented_box(points).size, size, atol=1e-3)
    np.testing.assert_allclose(oriented_box(points, trim=0.0).size, (0.152, 0.075, 0.10), atol=1e-3)
