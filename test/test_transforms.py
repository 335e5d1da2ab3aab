"""The transform buffer (our tf2 BufferCore): chains, static vs dynamic, interpolation, refusals."""
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pr2_perception.frames import transform_points
from pr2_perception.transforms import (ExtrapolationError, NotConnectedError, TransformBuffer,
                                       UnknownFrameError, invert, matrix_from_quaternion, pose_matrix,
                                       quaternion_from_matrix, slerp)


def quat(axis, degrees):
    return Rotation.from_rotvec(np.radians(degrees) * np.asarray(axis, float)).as_quat()


def expected(translation, axis, degrees):
    matrix = np.eye(4)
    matrix[:3, :3] = Rotation.from_rotvec(np.radians(degrees) * np.asarray(axis, float)).as_matrix()
    matrix[:3, 3] = translation
    return matrix


def test_quaternion_matrix_round_trip_and_inverse():
    q = quat([1, 2, 3] / np.linalg.norm([1, 2, 3]), 73.0)
    m = matrix_from_quaternion([0.1, -0.2, 0.3], q)
    np.testing.assert_allclose(m[:3, :3], Rotation.from_quat(q).as_matrix(), atol=1e-12)
    t, q_back = quaternion_from_matrix(m)
    np.testing.assert_allclose(t, [0.1, -0.2, 0.3])
    np.testing.assert_allclose(q_back, q if q[3] >= 0 else -q, atol=1e-12)
    np.testing.assert_allclose(invert(m) @ m, np.eye(4), atol=1e-12)
    # An unnormalised quaternion is normalised; a zero one is refused.
    np.testing.assert_allclose(matrix_from_quaternion([0.1, -0.2, 0.3], 3 * q), m, atol=1e-12)
    with pytest.raises(ValueError, match="not all zero"):
        matrix_from_quaternion([0, 0, 0], [0, 0, 0, 0])
    with pytest.raises(ValueError, match="7 numbers"):
        pose_matrix([0, 0, 1])
    np.testing.assert_allclose(pose_matrix([1, 2, 3, 0, 0, 0, 1]), expected([1, 2, 3], [0, 0, 1], 0))


def test_slerp_halfway_and_short_arc():
    a, b = quat([0, 0, 1], 0), quat([0, 0, 1], 90)
    np.testing.assert_allclose(slerp(a, b, 0.5), quat([0, 0, 1], 45), atol=1e-12)
    np.testing.assert_allclose(slerp(a, -b, 0.5), quat([0, 0, 1], 45), atol=1e-12)  # -b is b


def test_a_chain_through_the_common_ancestor():
    tf = TransformBuffer()
    tf.set_transform("world", "base", 0.0, [1, 0, 0], quat([0, 0, 1], 90), static=True)
    tf.set_transform("base", "head", 0.0, [0, 0, 1], quat([0, 0, 1], 0), static=True)
    tf.set_transform("head", "camera", 0.0, [0.1, 0, 0], quat([0, 1, 0], 30), static=True)
    tf.set_transform("world", "table", 0.0, [2, 0, 0.6], quat([0, 0, 1], 0), static=True)
    world_from_camera = (expected([1, 0, 0], [0, 0, 1], 90) @ expected([0, 0, 1], [0, 0, 1], 0)
                         @ expected([0.1, 0, 0], [0, 1, 0], 30))
    np.testing.assert_allclose(tf.lookup("world", "camera"), world_from_camera, atol=1e-12)
    # Across branches: camera into table goes up to world and down again.
    table_from_camera = invert(expected([2, 0, 0.6], [0, 0, 1], 0)) @ world_from_camera
    np.testing.assert_allclose(tf.lookup("table", "camera", at=123.0), table_from_camera, atol=1e-12)
    np.testing.assert_allclose(tf.lookup("camera", "table") @ table_from_camera, np.eye(4), atol=1e-12)
    np.testing.assert_allclose(tf.lookup("head", "head"), np.eye(4))
    # The camera origin sits 10 cm along the head's x, rotated with the base: world (1, 0.1, 1).
    np.testing.assert_allclose(transform_points(np.zeros((1, 3)), tf.lookup("world", "camera")), [[1, 0.1, 1]],
                               atol=1e-12)


def test_dynamic_transforms_interpolate_between_the_nearest_stamps():
    tf = TransformBuffer(tolerance_s=0.0)
    tf.set_transform("world", "head", 10.0, [0, 0, 1], quat([0, 0, 1], 0))
    tf.set_transform("world", "head", 12.0, [0, 2, 1], quat([0, 0, 1], 90))
    tf.set_transform("world", "head", 11.0, [0, 1, 1], quat([0, 0, 1], 40))  # out of order is fine
    np.testing.assert_allclose(tf.lookup("world", "head", 11.5), expected([0, 1.5, 1], [0, 0, 1], 65),
                               atol=1e-12)
    np.testing.assert_allclose(tf.lookup("world", "head", 10.25), expected([0, 0.25, 1], [0, 0, 1], 10),
                               atol=1e-12)
    np.testing.assert_allclose(tf.lookup("world", "head", 12.0), expected([0, 2, 1], [0, 0, 1], 90),
                               atol=1e-12)
    # at=None: the latest time the path has data for.
    np.testing.assert_allclose(tf.lookup("head", "world"), invert(expected([0, 2, 1], [0, 0, 1], 90)),
                               atol=1e-12)


def test_extrapolation_is_refused_beyond_the_tolerance_with_the_reason():
    tf = TransformBuffer(tolerance_s=0.05)
    tf.set_transform("world", "head", 10.0, [0, 0, 1], quat([0, 0, 1], 0))
    tf.set_transform("world", "head", 11.0, [0, 1, 1], quat([0, 0, 1], 0))
    # Within the tolerance the nearest sample holds.
    np.testing.assert_allclose(tf.lookup("world", "head", 11.04)[:3, 3], [0, 1, 1])
    np.testing.assert_allclose(tf.lookup("world", "head", 9.96)[:3, 3], [0, 0, 1])
    with pytest.raises(ExtrapolationError, match=r"world <- head at 11\.200 s .*future.*10\.000 to 11\.000"):
        tf.lookup("world", "head", 11.2)
    with pytest.raises(ExtrapolationError, match="into the past"):
        tf.lookup("head", "world", 9.0)
    assert not tf.can_transform("world", "head", 12.0) and tf.can_transform("world", "head", 10.5)


def test_static_transforms_hold_forever_and_dynamic_history_is_bounded():
    tf = TransformBuffer(cache_s=2.0, tolerance_s=0.0)
    tf.set_transform("world", "base", 0.0, [1, 0, 0], quat([0, 0, 1], 0), static=True)
    for second in range(0, 11):
        tf.set_transform("base", "head", float(second), [0, 0, second], quat([0, 0, 1], 0))
    # The static edge answers at any time, so the path base <- head decides alone.
    np.testing.assert_allclose(tf.lookup("world", "head", 9.5)[:3, 3], [1, 0, 9.5])
    np.testing.assert_allclose(tf.lookup("world", "base", -1e6)[:3, 3], [1, 0, 0])
    # Only the last 2 s of the dynamic edge are kept.
    with pytest.raises(ExtrapolationError, match="past.*8.000 to 10.000"):
        tf.lookup("world", "head", 7.5)
    # A static transform given again replaces the old value.
    tf.set_transform("world", "base", 5.0, [2, 0, 0], quat([0, 0, 1], 0), static=True)
    np.testing.assert_allclose(tf.lookup("world", "base", 0.0)[:3, 3], [2, 0, 0])


def test_unknown_and_unconnected_frames_are_named():
    tf = TransformBuffer()
    tf.set_transform("world", "camera", 0.0, [0, 0, 1], quat([0, 0, 1], 0), static=True)
    tf.set_transform("odom", "base_link", 0.0, [0, 0, 0], quat([0, 0, 1], 0), static=True)
    with pytest.raises(UnknownFrameError, match=r"frame 'kinect' is not in the transform tree "
                                                r"\(known frames: base_link, camera, odom, world\)"):
        tf.lookup("world", "kinect")
    with pytest.raises(UnknownFrameError, match="known frames: none yet"):
        TransformBuffer().lookup("world", "camera")
    with pytest.raises(NotConnectedError, match="'base_link' and 'camera'.*roots 'odom' and 'world'"):
        tf.lookup("camera", "base_link")


def test_malformed_transforms_are_refused():
    tf = TransformBuffer()
    tf.set_transform("a", "b", 0.0, [0, 0, 0], [0, 0, 0, 1])
    with pytest.raises(ValueError, match="close a loop"):
        tf.set_transform("b", "a", 0.0, [0, 0, 0], [0, 0, 0, 1])
    with pytest.raises(ValueError, match="to itself"):
        tf.set_transform("a", "a", 0.0, [0, 0, 0], [0, 0, 0, 1])
    with pytest.raises(ValueError, match="finite"):
        tf.set_transform("a", "c", 0.0, [np.nan, 0, 0], [0, 0, 0, 1])
    assert tf.frames() == {"a", "b"}
