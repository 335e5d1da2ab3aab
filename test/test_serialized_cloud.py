"""A PointCloud2 read from its serialisation (pr2_perception/ros/serialized_cloud.py): the same
fields and points as rclpy's deserialisation gives, the points not copied, and a clear
ValueError for bytes that are not one."""
import numpy as np
import pytest
from builtin_interfaces.msg import Time
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import PointCloud2

from pr2_perception.cloud import Cloud
from pr2_perception.ros.pointcloud2 import arrays_to_msg, cloud_to_msg, msg_to_cloud
from pr2_perception.ros.serialized_cloud import read_cloud

FIELDS = ("height", "width", "is_bigendian", "point_step", "row_step", "is_dense", "header", "fields")


def clouds():
    """Clouds whose serialisations differ in every way the reader has to follow: frame ids
    of every length modulo 4 (the fields after them align differently), colour as rgb, rgba
    or none, a weight field, an organised cloud with NaN points and padded rows, a negative
    stamp, no points."""
    rng = np.random.default_rng(3)
    xyz = rng.normal(size=(40, 3)).astype(np.float32)
    rgb = rng.integers(0, 256, (40, 3), dtype=np.uint8)
    for frame_id in ("", "a", "ab", "abc", "world"):
        yield arrays_to_msg(xyz, rgb, frame_id=frame_id, stamp=Time(sec=1_700_000_000, nanosec=999_999_999))
    yield arrays_to_msg(xyz, rgb, colour_field="rgba", alpha=7, stamp=Time(sec=-3, nanosec=5))
    yield arrays_to_msg(xyz, colour_field=None)
    yield cloud_to_msg(Cloud(xyz, rgb, rng.uniform(1, 3, 40).astype(np.float32)))
    organised = xyz.reshape(5, 8, 3).copy()
    organised[1, 2] = np.nan
    padded = arrays_to_msg(organised, rgb.reshape(5, 8, 3), frame_id="camera")
    rows = np.frombuffer(padded.data, np.uint8).reshape(5, -1)
    padded.row_step += 8
    padded.data = np.concatenate([rows, np.full((5, 8), 0xAB, np.uint8)], axis=1).tobytes()
    yield padded
    yield arrays_to_msg(np.zeros((0, 3), np.float32), frame_id="empty")


@pytest.mark.parametrize("index", range(len(list(clouds()))))
def test_the_fields_and_points_are_what_rclpy_deserialises(index):
    msg = list(clouds())[index]
    data = serialize_message(msg)
    read, reference = read_cloud(data), deserialize_message(data, PointCloud2)
    for field in FIELDS:
        assert getattr(read, field) == getattr(reference, field), field
    assert bytes(read.data) == bytes(reference.data)
    ours, theirs = msg_to_cloud(read), msg_to_cloud(reference)
    assert np.array_equal(ours.xyz, theirs.xyz) and np.array_equal(ours.rgb, theirs.rgb)
    assert (ours.weight is None) == (theirs.weight is None)
    if ours.weight is not None:
        assert np.array_equal(ours.weight, theirs.weight)
    box = {"x": (-0.5, 1.0), "z": (-2.0, 0.5)}  # the crop while decoding reads the view too
    cropped, reference_cropped = msg_to_cloud(read, box=box), msg_to_cloud(reference, box=box)
    assert (len(cropped) > 0) == (len(ours) > 0) and np.array_equal(cropped.xyz, reference_cropped.xyz)


def test_the_points_are_a_view_of_the_serialised_bytes_not_a_copy():
    data = serialize_message(cloud_to_msg(Cloud(np.ones((1000, 3), np.float32), np.zeros((1000, 3), np.uint8))))
    points = read_cloud(data).data
    assert points.obj is data and len(points) == 16_000


def test_bytes_that_are_not_a_plain_cdr_cloud_are_refused_with_what_is_wrong():
    data = serialize_message(cloud_to_msg(Cloud(np.ones((10, 3), np.float32), np.zeros((10, 3), np.uint8))))
    with pytest.raises(ValueError, match="truncated: 160 bytes wanted"):
        read_cloud(data[:-20])
    with pytest.raises(ValueError, match="encapsulation 0x0007 is not plain CDR"):
        read_cloud(b"\x00\x07" + data[2:])  # XCDR2, which rclpy's deserialisation reads
    with pytest.raises(ValueError, match="fewer than a CDR encapsulation header"):
        read_cloud(b"\x00")
