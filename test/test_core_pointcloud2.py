"""PointCloud2 <-> NumPy conversion."""
import sys

import numpy as np
import pytest
from sensor_msgs.msg import PointCloud2, PointField

import reference

from pr2_perception.cloud import Cloud
from pr2_perception.ros.pointcloud2 import (_box_bounds, _crop_decode, _inside_box, arrays_to_msg,
                                        cloud_to_msg, has_colour, msg_to_arrays, msg_to_cloud)


def _cloud(n=500, seed=0):
    rng = np.random.default_rng(seed)
    return Cloud(rng.normal(size=(n, 3)), rng.integers(0, 256, (n, 3)))


@pytest.mark.parametrize("colour_field", ["rgb", "rgba"])
def test_round_trip(colour_field):
    cloud = _cloud()
    msg = cloud_to_msg(cloud, frame_id="world", colour_field=colour_field)
    assert (msg.height, msg.width, msg.point_step) == (1, len(cloud), 16)
    assert [f.name for f in msg.fields] == ["x", "y", "z", colour_field]
    assert len(msg.data) == len(cloud) * 16 and msg.is_dense
    back = msg_to_cloud(msg)
    assert np.array_equal(back.xyz, cloud.xyz) and np.array_equal(back.rgb, cloud.rgb)


def test_packed_colour_layout_is_pcls():
    cloud = Cloud(np.zeros((1, 3)), np.array([[0x12, 0x34, 0x56]]))
    packed = np.frombuffer(cloud_to_msg(cloud).data, np.uint32)[3]
    assert packed == 0x00123456
    packed = np.frombuffer(cloud_to_msg(cloud, colour_field="rgba", alpha=0x7F).data, np.uint32)[3]
    assert packed == 0x7F123456


def test_organised_cloud_with_nans_drops_the_invalid_points():
    rng = np.random.default_rng(1)
    xyz = rng.normal(size=(4, 6, 3)).astype(np.float32)
    rgb = rng.integers(0, 256, (4, 6, 3)).astype(np.uint8)
    xyz[0, 0] = np.nan
    xyz[2, 3, 1] = np.nan
    xyz[3, 5, 2] = np.inf
    msg = arrays_to_msg(xyz, rgb)
    assert (msg.height, msg.width, msg.row_step) == (4, 6, 6 * 16) and not msg.is_dense
    back = msg_to_cloud(msg)
    valid = np.isfinite(xyz).all(axis=2).ravel()
    assert len(back) == 21
    assert np.array_equal(back.xyz, xyz.reshape(-1, 3)[valid])
    assert np.array_equal(back.rgb, rgb.reshape(-1, 3)[valid])
    all_points, _ = msg_to_arrays(msg, drop_invalid=False)
    assert all_points.shape == (24, 3)


def test_cloud_without_colour_is_grey_and_flagged():
    xyz = np.arange(12, dtype=np.float32).reshape(4, 3)
    msg = arrays_to_msg(xyz, colour_field=None)
    assert msg.point_step == 12 and not has_colour(msg)
    points, colours = msg_to_arrays(msg)
    assert colours is None and np.array_equal(points, xyz)
    assert (msg_to_cloud(msg).rgb == 128).all()
    assert msg_to_cloud(msg, default_rgb=(1, 2, 3)).rgb.tolist() == [[1, 2, 3]] * 4


def _msg(fields, point_step, data, width, height=1, big=False, row_step=None):
    return PointCloud2(height=height, width=width, fields=fields, is_bigendian=big,
                       point_step=point_step, row_step=row_step or point_step * width,
                       data=data, is_dense=True)


def test_big_endian_float64_and_padding_are_read():
    dtype = np.dtype([("x", ">f8"), ("y", ">f8"), ("z", ">f8"), ("pad", "V4"), ("rgba", ">u4")])
    points = np.zeros(3, dtype)
    points["x"], points["y"], points["z"] = [1, 2, 3], [4, 5, 6], [7, 8, 9]
    points["rgba"] = [0xFF010203, 0xFF0A0B0C, 0x00FFFEFD]
    fields = [PointField(name=a, offset=8 * i, datatype=PointField.FLOAT64, count=1)
              for i, a in enumerate("xyz")]
    fields.append(PointField(name="rgba", offset=28, datatype=PointField.UINT32, count=1))
    msg = _msg(fields, 32, points.tobytes(), 3, big=True)
    cloud = msg_to_cloud(msg)
    assert cloud.xyz.tolist() == [[1, 4, 7], [2, 5, 8], [3, 6, 9]]
    assert cloud.rgb.tolist() == [[1, 2, 3], [10, 11, 12], [255, 254, 253]]


def test_padded_rows_are_read():
    cloud = _cloud(6)
    msg = arrays_to_msg(cloud.xyz.reshape(2, 3, 3), cloud.rgb.reshape(2, 3, 3))
    rows = np.frombuffer(msg.data, np.uint8).reshape(2, 48)
    padded = np.concatenate([rows, np.zeros((2, 8), np.uint8)], axis=1)
    msg2 = _msg(msg.fields, 16, padded.tobytes(), 3, height=2, row_step=56)
    back = msg_to_cloud(msg2)
    assert np.array_equal(back.xyz, cloud.xyz) and np.array_equal(back.rgb, cloud.rgb)


def test_malformed_clouds_raise_clear_errors():
    msg = cloud_to_msg(_cloud(10))
    short = _msg(msg.fields, 16, bytes(msg.data)[:-1], 10)
    with pytest.raises(ValueError, match=r"data has 159 bytes, expected .*160"):
        msg_to_cloud(short)
    no_z = _msg(msg.fields[:2] + msg.fields[3:], 16, bytes(msg.data), 10)
    with pytest.raises(ValueError, match=r"missing field\(s\) \['z'\]"):
        msg_to_cloud(no_z)
    outside = [PointField(name="x", offset=0, datatype=7, count=1),
               PointField(name="y", offset=4, datatype=7, count=1),
               PointField(name="z", offset=14, datatype=7, count=1)]
    with pytest.raises(ValueError, match="does not fit in point_step"):
        msg_to_cloud(_msg(outside, 16, bytes(msg.data), 10))
    bad_type = [PointField(name=a, offset=4 * i, datatype=42, count=1) for i, a in enumerate("xyz")]
    with pytest.raises(ValueError, match="unknown datatype 42"):
        msg_to_cloud(_msg(bad_type, 16, bytes(msg.data), 10))


def test_empty_cloud_round_trips():
    msg = cloud_to_msg(Cloud.empty())
    assert msg.width == 0 and len(msg_to_cloud(msg)) == 0


@pytest.mark.parametrize("box", [{"x": (0.0, 1.0)}, {"x": (0.0, 1.0), "z": (0.5, 1.0)}])
def test_an_empty_cloud_cropped_while_decoding_is_an_empty_cloud(box):
    """The filter crops while decoding when a workspace hint is set: an empty camera frame
    must come out as an empty scene, not a malformed message."""
    for msg in (cloud_to_msg(Cloud.empty()), cloud_to_msg(Cloud.empty(), colour_field=None)):
        cloud = msg_to_cloud(msg, box=box)
        assert cloud.xyz.shape == (0, 3) and cloud.rgb.shape == (0, 3)


@pytest.mark.parametrize("name", ["x", "z", "rgb"])
def test_a_coordinate_or_colour_field_with_a_count_above_one_is_named(name):
    msg = cloud_to_msg(_cloud(10))
    fields = [PointField(name=f.name, offset=f.offset, datatype=f.datatype,
                         count=3 if f.name == name else 1) for f in msg.fields]
    with pytest.raises(ValueError, match=f"field '{name}' has count 3; a coordinate or colour "
                                         r"field holds one value per point \(count 1\)"):
        msg_to_cloud(_msg(fields, 16, bytes(msg.data), 10))


def test_native_byte_order_flag():
    assert cloud_to_msg(_cloud(2)).is_bigendian == (sys.byteorder == "big")


def test_weights_travel_in_a_weight_field():
    cloud = _cloud()
    weighted = Cloud(cloud.xyz, cloud.rgb, np.arange(1, len(cloud) + 1, dtype=np.float32))  # weights are > 0
    msg = cloud_to_msg(weighted)
    assert [f.name for f in msg.fields] == ["x", "y", "z", "rgb", "weight"] and msg.point_step == 20
    back = msg_to_cloud(msg)
    assert np.array_equal(back.weight, weighted.weight) and np.array_equal(back.rgb, cloud.rgb)
    np.testing.assert_allclose(back.centroid(), weighted.centroid())
    assert msg_to_cloud(cloud_to_msg(cloud)).weight is None


@pytest.mark.parametrize("bad", [0.0, -1.0, np.nan, np.inf])
def test_a_weight_that_is_not_positive_and_finite_is_refused_clearly(bad):
    weight = np.ones(20, np.float32)
    weight[7] = bad
    msg = arrays_to_msg(np.zeros((20, 3)), weight=weight)
    with pytest.raises(ValueError, match=r"'weight' field must be a finite number > 0 for every "
                                         r"point; 1 of 20 are not"):
        msg_to_cloud(msg)
    # The weight of a point dropped for its NaN coordinates does not matter.
    xyz = np.zeros((20, 3))
    xyz[7] = np.nan
    assert len(msg_to_cloud(arrays_to_msg(xyz, weight=weight))) == 19


def test_a_repeated_head_is_encoded_once_and_every_message_equals_cloud_to_msg():
    from pr2_perception.ros.pointcloud2 import RepeatedHeadEncoder

    rng = np.random.default_rng(3)

    def cloud(n, nan=False):
        xyz = rng.normal(size=(n, 3)).astype(np.float32)
        if nan:
            xyz[1] = np.nan
        return Cloud(xyz, rng.integers(0, 256, (n, 3), dtype=np.uint8))

    encoder = RepeatedHeadEncoder()
    head, other_head = cloud(500), cloud(300, nan=True)
    # Same head and tail length (the buffer reused), a shorter tail, another head, no tail.
    for current, tail in [(head, cloud(40)), (head, cloud(40)), (head, cloud(35)),
                          (other_head, cloud(20)), (other_head, Cloud.empty()), (head, cloud(1))]:
        msg = encoder.encode(current, tail, frame_id="world")
        expected = cloud_to_msg(Cloud.concatenate([current, tail]), frame_id="world")
        assert bytes(msg.data) == bytes(expected.data)
        assert (msg.width, msg.height, msg.row_step, msg.point_step, msg.is_dense, msg.fields) == (
            expected.width, expected.height, expected.row_step, expected.point_step,
            expected.is_dense, expected.fields)


def _box_test_cloud(seed=7):
    """An organised cloud with NaN and infinite points and points exactly on the bounds."""
    rng = np.random.default_rng(seed)
    xyz = rng.uniform(-1.0, 1.0, (40, 50, 3)).astype(np.float32)
    rgb = rng.integers(0, 256, (40, 50, 3)).astype(np.uint8)
    xyz[0, :10] = np.nan
    xyz[1, :10, 1] = np.nan  # x and z finite, inside an x-only box
    xyz[2, :5, 2] = np.inf
    xyz[3, :20, 0] = np.float32(-0.25)  # on the low x bound
    xyz[4, :20, 2] = np.float32(0.5)  # on the high z bound
    return xyz, rgb


BOXES = [{"x": (-0.25, 0.6), "y": (-0.3, 0.8), "z": (-0.9, 0.5)}, {"x": (-0.25, 0.6)},
         {"z": (-0.9, 0.5), "x": (-0.25, 0.6)}]


def _inside(xyz, box):
    keep = np.isfinite(xyz).all(axis=1)
    for axis, (low, high) in box.items():
        values = xyz[:, "xyz".index(axis)]
        keep &= (values >= np.float32(low)) & (values <= np.float32(high))
    return keep


@pytest.mark.parametrize("box", BOXES)
@pytest.mark.parametrize("colour_field", ["rgb", "rgba", None])
def test_cropping_while_decoding_keeps_what_a_crop_after_decoding_keeps(box, colour_field):
    xyz, rgb = _box_test_cloud()
    msg = arrays_to_msg(xyz, rgb, colour_field=colour_field)
    flat_xyz, flat_rgb = xyz.reshape(-1, 3), rgb.reshape(-1, 3)
    keep = _inside(flat_xyz, box)
    assert 100 < keep.sum() < len(keep) - 100
    got_xyz, got_rgb = msg_to_arrays(msg, box=box)
    assert np.array_equal(got_xyz, flat_xyz[keep])
    if colour_field is None:
        assert got_rgb is None
    else:
        assert np.array_equal(got_rgb, flat_rgb[keep])
    # Without dropping invalid points, a NaN y passes an x-only box (as without the crop).
    kept_all, _ = msg_to_arrays(msg, box=box, drop_invalid=False)
    assert len(kept_all) >= keep.sum()
    assert (len(kept_all) > keep.sum()) == ("y" not in box)


@pytest.mark.parametrize("box", BOXES)
def test_the_compiled_box_test_and_crop_decode_are_numpys(box):
    xyz, rgb = _box_test_cloud()
    words = np.frombuffer(arrays_to_msg(xyz, rgb).data, np.float32).reshape(-1, 4)
    box_words = np.array(["xyz".index(axis) for axis in box], np.int64)
    low, high = _box_bounds(box)
    inside = _inside_box(words, box_words, low, high)
    assert np.array_equal(inside, reference.inside_box(words, box_words, low, high))
    assert 100 < len(inside) < len(words) - 100
    xyz_words = np.arange(3, dtype=np.int64)
    for colour_word in (3, -1):
        for drop_invalid in (True, False):
            args = words, xyz_words, box_words, low, high, colour_word, drop_invalid
            (got_xyz, got_rgb), (want_xyz, want_rgb) = _crop_decode(*args), reference.crop_decode(*args)
            assert np.array_equal(got_xyz, want_xyz, equal_nan=True)
            assert want_rgb is None or np.array_equal(got_rgb, want_rgb)


def test_cropping_while_decoding_other_layouts_matches_too():
    # Big-endian float64 coordinates and a weight field take the general path: same points.
    xyz, rgb = _box_test_cloud()
    flat_xyz, flat_rgb = xyz.reshape(-1, 3), rgb.reshape(-1, 3)
    dtype = np.dtype([("x", ">f8"), ("y", ">f8"), ("z", ">f8"), ("rgb", ">u4")])
    points = np.zeros(len(flat_xyz), dtype)
    for column, axis in enumerate("xyz"):
        points[axis] = flat_xyz[:, column]
    points["rgb"] = (flat_rgb[:, 0].astype(np.uint32) << 16) | (flat_rgb[:, 1].astype(np.uint32) << 8) \
        | flat_rgb[:, 2]
    fields = [PointField(name=a, offset=8 * i, datatype=PointField.FLOAT64, count=1)
              for i, a in enumerate("xyz")]
    fields.append(PointField(name="rgb", offset=24, datatype=PointField.FLOAT32, count=1))
    big = _msg(fields, 28, points.tobytes(), len(points), big=True)
    box = BOXES[0]
    keep = np.isfinite(flat_xyz).all(axis=1)
    for axis, (low, high) in box.items():  # float64 coordinates compare at float64
        values = flat_xyz[:, "xyz".index(axis)].astype(np.float64)
        keep &= (values >= low) & (values <= high)
    got_xyz, got_rgb = msg_to_arrays(big, box=box)
    assert np.array_equal(got_xyz, flat_xyz[keep]) and np.array_equal(got_rgb, flat_rgb[keep])
    weighted = arrays_to_msg(xyz, rgb, weight=np.full(xyz.shape[:2], 2.0, np.float32))
    cloud = msg_to_cloud(weighted, box=box)
    keep = _inside(flat_xyz, box)
    assert np.array_equal(cloud.xyz, flat_xyz[keep]) and (cloud.weight == 2.0).all()
