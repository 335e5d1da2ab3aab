"""sensor_msgs/PointCloud2 <-> NumPy, vectorised with structured dtypes.

Reading builds one structured dtype from the message's fields (offsets,
types, point_step, byte order) and views ``msg.data`` through it without a
copy; writing fills one (N, 4) float32 block (x, y, z, packed colour) inside
the array.array the message keeps as its data, so nothing is copied after.

Colour conventions (PCL's): a field ``rgb`` is a float32 whose bits are the
uint32 ``0x00RRGGBB``; a field ``rgba`` is the uint32 ``0xAARRGGBB``
(declared UINT32 or FLOAT32). Separate ``r``, ``g``, ``b`` uint8 fields are
read too.
"""
from __future__ import annotations

import array
import sys

import numpy as np
from numba import njit

from pr2_perception.checks import check_weights
from pr2_perception.cloud import DEFAULT_GREY, Cloud

# PointField datatype constants (sensor_msgs/PointField).
INT8, UINT8, INT16, UINT16, INT32, UINT32, FLOAT32, FLOAT64 = range(1, 9)
_NUMPY_TYPES = {INT8: "i1", UINT8: "u1", INT16: "i2", UINT16: "u2",
                INT32: "i4", UINT32: "u4", FLOAT32: "f4", FLOAT64: "f8"}
COLOUR_FIELDS = ("rgb", "rgba")
# Optional per-point field: how many camera points a (downsampled) point stands for.
WEIGHT_FIELD = "weight"


SINGLE_VALUE_FIELDS = ("x", "y", "z", *COLOUR_FIELDS)
"""Fields read as one number per point: a count above 1 is a malformed message."""


def fields_dtype(fields, point_step: int, is_bigendian: bool) -> np.dtype:
    """The structured dtype of one point described by PointFields.

    Packed colour fields are typed ``u4`` whatever they are declared as, so
    their bits can be unpacked with integer shifts.
    """
    order = ">" if is_bigendian else "<"
    names, formats, offsets = [], [], []
    for f in fields:
        if not f.name:
            continue  # unnamed padding
        if f.datatype not in _NUMPY_TYPES:
            raise ValueError(f"PointField {f.name!r} has unknown datatype {f.datatype} (valid 1..8)")
        base = _NUMPY_TYPES[f.datatype]
        if f.name in COLOUR_FIELDS:
            if np.dtype(base).itemsize != 4:
                raise ValueError(f"colour field {f.name!r} must be 4 bytes wide, got type {base}")
            base = "u4"
        fmt = np.dtype(order + base)
        count = max(int(f.count), 1)
        if count > 1 and f.name in SINGLE_VALUE_FIELDS:
            raise ValueError(f"malformed PointCloud2: field {f.name!r} has count {count}; a "
                             "coordinate or colour field holds one value per point (count 1)")
        if count > 1:
            fmt = np.dtype((fmt, (count,)))
        if f.name in names:
            raise ValueError(f"PointField {f.name!r} appears twice")
        if f.offset + fmt.itemsize > point_step:
            raise ValueError(
                f"PointField {f.name!r} (offset {f.offset}, {fmt.itemsize} bytes) does not fit in "
                f"point_step {point_step}"
            )
        names.append(f.name)
        formats.append(fmt)
        offsets.append(int(f.offset))
    return np.dtype({"names": names, "formats": formats, "offsets": offsets,
                     "itemsize": int(point_step)})


def msg_to_structured(msg) -> np.ndarray:
    """A (height, width) structured array viewing ``msg.data`` (no copy when rows are unpadded)."""
    height, width, point_step, row_step = int(msg.height), int(msg.width), int(msg.point_step), \
        int(msg.row_step)
    if point_step <= 0 and width * height > 0:
        raise ValueError(f"malformed PointCloud2: point_step must be > 0, got {point_step}")
    names = {f.name for f in msg.fields}
    missing = [axis for axis in "xyz" if axis not in names]
    if missing:
        raise ValueError(
            f"malformed PointCloud2: missing field(s) {missing}; it has {sorted(names)}"
        )
    dtype = fields_dtype(msg.fields, point_step, bool(msg.is_bigendian))
    data = msg.data
    buffer = np.frombuffer(data, np.uint8) if isinstance(data, (bytes, bytearray, memoryview,
                                                                array.array)) \
        else np.asarray(data, np.uint8)
    expected = width * height * point_step
    if row_step not in (0, width * point_step) and height > 0:
        # Rows padded beyond width * point_step: allowed by the message spec.
        if row_step < width * point_step:
            raise ValueError(
                f"malformed PointCloud2: row_step {row_step} < width * point_step "
                f"({width} * {point_step})"
            )
        if buffer.size != row_step * height:
            raise ValueError(
                f"malformed PointCloud2: data has {buffer.size} bytes, expected row_step * height "
                f"= {row_step} * {height} = {row_step * height}"
            )
        rows = buffer.reshape(height, row_step)[:, : width * point_step]
        return np.ascontiguousarray(rows).view(dtype).reshape(height, width)
    if buffer.size != expected:
        raise ValueError(
            f"malformed PointCloud2: data has {buffer.size} bytes, expected width * height * "
            f"point_step = {width} * {height} * {point_step} = {expected}"
        )
    return buffer.view(dtype).reshape(height, width)


def has_colour(msg) -> bool:
    names = {f.name for f in msg.fields}
    return bool(names & set(COLOUR_FIELDS)) or {"r", "g", "b"} <= names


def box_index(points: np.ndarray, box) -> np.ndarray:
    """Indices of the structured ``points`` inside ``box`` ``{axis: (min, max)}`` (bounds
    included). NaN coordinates compare false, so invalid points are never inside.

    Native float32 coordinates at 4-byte offsets (every cloud this package and the usual
    drivers publish) are tested in one compiled pass over the points, in half the time of
    comparing whole columns (577k points). Other layouts compare column by
    column: the first axis on every point, each later one only on the points still inside.
    Either way a bound is compared at the coordinates' own precision, as NumPy compares a
    float32 array with a Python float."""
    if not box:
        return np.arange(len(points))
    fields = points.dtype.fields
    words = [fields[axis][1] // 4 for axis in box]
    if (len(points) and points.dtype.itemsize % 4 == 0 and points.flags.c_contiguous
            and all(fields[axis][0] == np.dtype("=f4") and fields[axis][1] % 4 == 0
                    for axis in box)):
        coordinates = points.view(np.float32).reshape(len(points), -1)
        bounds = np.array([bound for bound in box.values()], np.float32).reshape(-1, 2)
        return _inside_box(coordinates, np.array(words, np.int64), bounds[:, 0].copy(),
                           bounds[:, 1].copy())
    index = None
    for axis, (low, high) in box.items():
        values = points[axis] if index is None else points[axis][index]
        inside = values >= low
        inside &= values <= high
        index = np.flatnonzero(inside) if index is None else index[inside]
    return index


@njit(cache=True, nogil=True)
def _inside_box(coordinates, words, low, high):
    kept = np.empty(coordinates.shape[0], np.int64)
    m = 0
    for i in range(coordinates.shape[0]):
        inside = True
        for a in range(words.shape[0]):
            value = coordinates[i, words[a]]
            if not (value >= low[a] and value <= high[a]):
                inside = False
                break
        if inside:
            kept[m] = i
            m += 1
    return kept[:m].copy()


def _native_f4_word(dtype: np.dtype, name: str) -> int | None:
    """The 4-byte word of ``dtype``'s field ``name`` when it is a native float32 at a 4-byte
    offset, else None."""
    fmt, offset = dtype.fields[name][:2]
    return offset // 4 if fmt == np.dtype("=f4") and offset % 4 == 0 else None


def _crop_words(dtype: np.dtype, box):
    """``(x, y, z words, box axes' words, colour word or -1)`` of a point layout the compiled
    crop-and-decode reads (native float32 coordinates and a native packed colour, all at
    4-byte offsets, whole 4-byte words per point), else None."""
    if dtype.itemsize % 4:
        return None
    xyz = [_native_f4_word(dtype, axis) for axis in "xyz"]
    axes = [_native_f4_word(dtype, axis) if axis in dtype.names else None for axis in box]
    if None in xyz or None in axes:
        return None
    colour = next((f for f in COLOUR_FIELDS if f in dtype.names), None)
    word = -1
    if colour is not None:
        fmt, offset = dtype.fields[colour][:2]
        if fmt != np.dtype("=u4") or offset % 4:
            return None
        word = offset // 4
    elif {"r", "g", "b"} <= set(dtype.names):
        return None
    return np.array(xyz, np.int64), np.array(axes, np.int64), word


def _box_bounds(box) -> tuple[np.ndarray, np.ndarray]:
    bounds = np.array([bound for bound in box.values()], np.float32).reshape(-1, 2)
    return bounds[:, 0].copy(), bounds[:, 1].copy()


@njit(cache=True, nogil=True)
def _crop_decode(words, xyz_words, box_words, low, high, colour_word, drop_invalid):
    """x, y, z (float32) and r, g, b (from the packed 0x..RRGGBB word) of the points of
    ``words`` ((N, point_step / 4) float32) inside the box (and with finite x, y, z when
    ``drop_invalid``), in point order: the crop and the decoding in one pass, without the
    structured copy of the kept points."""
    n = words.shape[0]
    xyz = np.empty((n, 3), np.float32)
    rgb = np.empty((n, 3), np.uint8)
    packed = words.view(np.uint32)
    m = 0
    for i in range(n):
        inside = True
        for a in range(box_words.shape[0]):
            value = words[i, box_words[a]]
            if not (value >= low[a] and value <= high[a]):
                inside = False
                break
        if not inside:
            continue
        for c in range(3):
            xyz[m, c] = words[i, xyz_words[c]]
        if drop_invalid and not (np.isfinite(xyz[m, 0]) and np.isfinite(xyz[m, 1])
                                 and np.isfinite(xyz[m, 2])):
            continue
        if colour_word >= 0:
            colour = packed[i, colour_word]
            rgb[m, 0] = (colour >> 16) & 255
            rgb[m, 1] = (colour >> 8) & 255
            rgb[m, 2] = colour & 255
        m += 1
    return xyz[:m].copy(), rgb[:m].copy()


def compile_decoder() -> None:
    """Compile (or load from Numba's on-disk cache) the decoder's kernels, the box test and
    the crop-and-decode of clouds with and without colour, so a node's first cloud does
    not wait for them."""
    msg = arrays_to_msg(np.zeros((1, 3), np.float32), np.zeros((1, 3), np.uint8))
    for layout in (msg, arrays_to_msg(np.zeros((1, 3), np.float32), colour_field=None)):
        msg_to_arrays(layout, box={"x": (0.0, 1.0)})
    box_index(msg_to_structured(msg).reshape(-1), {"x": (0.0, 1.0)})


def msg_to_arrays(msg, *, drop_invalid: bool = True, box=None, with_weight: bool = False):
    """``(xyz (N, 3) float32, rgb (N, 3) uint8 or None)``; ``rgb`` is None without colour fields.

    Points with a non-finite coordinate are dropped (``drop_invalid``), so
    an organised cloud comes back unorganised; with ``drop_invalid=False``
    the arrays keep all height * width points in row-major order.

    ``box`` (``{axis: (min, max)}``, e.g. the filter's crop) keeps only the
    points inside it, and does so before anything is unpacked: on a
    576k-point camera cloud cropped to the table (~150k) it is about twice as
    fast as decoding everything and cropping the Cloud afterwards.

    ``with_weight`` appends a third value: the ``weight`` field (see Cloud),
    or None when the cloud has none.
    """
    points = np.ascontiguousarray(msg_to_structured(msg).reshape(-1))
    if box and len(points) and (not with_weight or WEIGHT_FIELD not in points.dtype.names):
        words = _crop_words(points.dtype, box)
        if words is not None:
            xyz, rgb = _crop_decode(points.view(np.float32).reshape(len(points), -1),
                                    *words[:2], *_box_bounds(box), words[2], drop_invalid)
            rgb = rgb if words[2] >= 0 else None
            return (xyz, rgb, None) if with_weight else (xyz, rgb)
    if box and len(points):
        points = points.take(box_index(points, box))
    n = len(points)
    dtype = points.dtype
    xyz = np.empty((n, 3), np.float32)
    offsets = [dtype.fields[axis][1] for axis in "xyz"]
    native_f4 = all(dtype.fields[a][0] == np.dtype("=f4") for a in "xyz")
    if n and native_f4 and offsets == [offsets[0], offsets[0] + 4, offsets[0] + 8]:
        # The common layout: x, y, z side by side, copied as one 12-byte item per point.
        xyz.view("V12").reshape(n)[:] = byte_column(points, offsets[0], 12)
    else:
        for column, axis in enumerate("xyz"):
            xyz[:, column] = points[axis]
    rgb = _colours(points)
    weight = points[WEIGHT_FIELD].astype(np.float32) if WEIGHT_FIELD in dtype.names else None
    if drop_invalid and not np.isfinite(xyz.reshape(-1)).all():
        # Row-wise `all(axis=1)` on (N, 3) is ~10x slower than combining columns.
        finite = np.isfinite(xyz)
        valid = finite[:, 0] & finite[:, 1] & finite[:, 2]
        if not valid.all():
            index = np.flatnonzero(valid)
            xyz = xyz.take(index, axis=0)
            rgb = None if rgb is None else rgb.take(index, axis=0)
            weight = None if weight is None else weight.take(index)
    return (xyz, rgb, weight) if with_weight else (xyz, rgb)


def msg_to_cloud(msg, *, default_rgb=DEFAULT_GREY, box=None) -> Cloud:
    """The message's valid points (inside ``box``, see :func:`msg_to_arrays`) as a Cloud;
    colourless clouds get ``default_rgb`` (check :func:`has_colour` to tell them apart).
    ValueError for a malformed message, or a ``weight`` field that is not > 0 and finite for
    every kept point."""
    xyz, rgb, weight = msg_to_arrays(msg, box=box, with_weight=True)
    check_weights(weight, f"the {WEIGHT_FIELD!r} field")
    if rgb is None:
        rgb = np.empty(xyz.shape, np.uint8)
        rgb[:] = np.asarray(default_rgb, np.uint8)
    return Cloud(xyz, rgb, weight)


def byte_column(points: np.ndarray, offset: int, size: int) -> np.ndarray:
    """The bytes ``offset .. offset + size`` of every point (row) of a C-contiguous array,
    viewed (not copied) as one ``V<size>`` item per point.

    Copying such items moves each point's bytes as one block: 0.65 ms for x, y, z of 576k
    points, where the same copy as a (N, 12) uint8 slice takes 3.4 ms (numpy then loops
    over every byte)."""
    if not points.flags.c_contiguous:
        raise ValueError("byte_column needs a C-contiguous array")
    if len(points) == 0:
        return np.empty(0, np.dtype(f"V{size}"))
    return np.ndarray((len(points),), np.dtype(f"V{size}"), buffer=points.data, offset=offset,
                      strides=(points.strides[0],))


def _colours(points: np.ndarray):
    names = points.dtype.names
    field = next((f for f in COLOUR_FIELDS if f in names), None)
    if field is not None:
        fmt, offset = points.dtype.fields[field][:2]
        n = len(points)
        rgb = np.empty((n, 3), np.uint8)
        if n == 0:
            return rgb
        # Each point's 4 colour bytes in one contiguous block, then the three wanted ones:
        # 0x..RRGGBB is B, G, R, (A) in little-endian memory.
        packed = np.empty((n, 4), np.uint8)
        packed.view("V4").reshape(n)[:] = byte_column(points, offset, 4)
        for channel, index in enumerate((1, 2, 3) if fmt.byteorder == ">" else (2, 1, 0)):
            rgb[:, channel] = packed[:, index]
        return rgb
    if {"r", "g", "b"} <= set(names):
        return np.stack([points[c].astype(np.uint8) for c in "rgb"], axis=1)
    return None


def pack_rgb(rgb: np.ndarray, alpha: int | None = None) -> np.ndarray:
    """(N, 3) uint8 to uint32 ``0xAARRGGBB`` (alpha 0 when None, i.e. PCL's ``rgb`` float bits)."""
    rgb = np.asarray(rgb, np.uint32)
    packed = (rgb[..., 0] << 16) | (rgb[..., 1] << 8) | rgb[..., 2]
    if alpha is not None:
        packed |= np.uint32(int(alpha) & 0xFF) << 24
    return packed


def _point_fields(colour_field):
    from sensor_msgs.msg import PointField

    fields = [PointField(name=axis, offset=4 * i, datatype=FLOAT32, count=1)
              for i, axis in enumerate("xyz")]
    if colour_field == "rgb":
        fields.append(PointField(name="rgb", offset=12, datatype=FLOAT32, count=1))
    elif colour_field == "rgba":
        fields.append(PointField(name="rgba", offset=12, datatype=UINT32, count=1))
    elif colour_field is not None:
        raise ValueError(f"colour_field must be 'rgb', 'rgba' or None, got {colour_field!r}")
    return fields


def arrays_to_msg(xyz, rgb=None, *, frame_id: str = "world", stamp=None,
                  colour_field: str | None = "rgb", alpha: int = 255, weight=None):
    """A PointCloud2 from (N, 3) points (unorganised) or (H, W, 3) points (organised).

    Layout: x, y, z float32 then the packed colour at offset 12, point_step
    16 (12 without colour), native byte order. ``weight`` (see Cloud) adds a
    float32 field ``weight`` after them. NaN points of an organised
    cloud are kept (``is_dense`` is then False). ``alpha`` is used by
    ``colour_field='rgba'``.
    """
    from sensor_msgs.msg import PointCloud2

    xyz = np.asarray(xyz, np.float32)
    if xyz.ndim == 2 and xyz.shape[1] == 3:
        height, width = 1, xyz.shape[0]
    elif xyz.ndim == 3 and xyz.shape[2] == 3:
        height, width = xyz.shape[:2]
    else:
        raise ValueError(f"xyz must have shape (N, 3) or (H, W, 3), got {xyz.shape}")
    fields = _point_fields(colour_field)
    with_colour = colour_field is not None
    n = height * width
    columns = 3 + with_colour + (weight is not None)
    # The block is built inside the buffer the message will own, so the cloud is written
    # once and never copied on its way to the message. Repeating a one-byte array is a
    # memset (0.5 ms for 9 MB).
    data = array.array("B", [0]) * (n * columns * 4)
    block = np.frombuffer(data, np.float32).reshape(n, columns) if n else \
        np.empty((0, columns), np.float32)
    if weight is not None:
        from sensor_msgs.msg import PointField

        weight = np.asarray(weight, np.float32).reshape(-1)
        if weight.shape != (n,):
            raise ValueError(f"weight must have one value per point ({n},), got {weight.shape}")
        block[:, -1] = weight
        fields.append(PointField(name=WEIGHT_FIELD, offset=4 * (columns - 1), datatype=FLOAT32, count=1))
    if with_colour and rgb is None:
        rgb = np.broadcast_to(np.asarray(DEFAULT_GREY, np.uint8), (n, 3))
    _write_points(block, xyz.reshape(n, 3), rgb if with_colour else None,
                  alpha if colour_field == "rgba" else 0)
    # With its field checks on, the message's data setter keeps an array.array('B') as it
    # is; with them off (the default) it copies it, which takes 1.3 ms for 9 MB (577k
    # points).
    msg = PointCloud2(check_fields=True)
    msg.header.frame_id = frame_id
    if stamp is not None:
        msg.header.stamp = stamp
    msg.height, msg.width = int(height), int(width)
    msg.fields = fields
    msg.is_bigendian = sys.byteorder == "big"
    msg.point_step = block.shape[1] * 4
    msg.row_step = msg.point_step * int(width)
    msg.is_dense = bool(np.isfinite(xyz.reshape(-1)).all())
    msg.data = data
    return msg


def _write_points(block: np.ndarray, xyz: np.ndarray, rgb, alpha: int) -> None:
    """x, y, z into the first three float32 columns of the (N, columns) ``block`` and, when
    ``rgb`` is given, the packed colour (``alpha`` in its top byte) into the fourth."""
    n = len(block)
    byte_column(block, 0, 12)[:] = np.ascontiguousarray(xyz).view("V12").reshape(n)
    if rgb is None:
        return
    rgb = np.asarray(rgb)
    if rgb.reshape(-1, 3).shape != (n, 3):
        raise ValueError(f"rgb must match xyz's points ({n}, 3), got {rgb.shape}")
    # The packed colour's bytes (B, G, R, A in little-endian memory) put together in a
    # contiguous (N, 4) block, then copied in as one 4-byte item per point: 1.1 ms for
    # 576k points, against 3.4 ms writing the bytes into the message one column apiece.
    rgb = rgb.reshape(n, 3)
    a = np.uint8(alpha & 0xFF)
    packed = np.empty((n, 4), np.uint8)
    if sys.byteorder == "little":
        packed[:, 0], packed[:, 1], packed[:, 2], packed[:, 3] = rgb[:, 2], rgb[:, 1], rgb[:, 0], a
    else:
        packed[:, 0], packed[:, 1], packed[:, 2], packed[:, 3] = a, rgb[:, 0], rgb[:, 1], rgb[:, 2]
    byte_column(block, 12, 4)[:] = packed.view("V4").reshape(n)


def cloud_to_msg(cloud: Cloud, *, frame_id: str = "world", stamp=None,
                 colour_field: str = "rgb", alpha: int = 255):
    """An unorganised PointCloud2 (height 1) of ``cloud``."""
    return arrays_to_msg(cloud.xyz, cloud.rgb, frame_id=frame_id, stamp=stamp,
                         colour_field=colour_field, alpha=alpha, weight=cloud.weight)


class RepeatedHeadEncoder:
    """PointCloud2 messages of clouds made of a head that repeats from one message to the
    next and a fresh tail: the simulator's camera points, unchanged while nothing moves,
    and each frame's new haze. Every message is byte for byte ``cloud_to_msg`` of head +
    tail. The head is encoded once into a buffer that the following messages reuse while
    the head and the tail's length stay the same, so a frame only writes its tail (41k haze
    points) instead of filling and copying 9 MB: rclpy copies a message's data when it
    publishes, so **a message is valid until the next** ``encode``: publish it first.
    """

    def __init__(self):
        self._head: Cloud | None = None  # identity: the caller's head object, kept alive here
        self._data: array.array | None = None  # head rows, then the last tail's
        self._head_dense = True

    def encode(self, head: Cloud, tail: Cloud, *, frame_id: str = "world", stamp=None):
        if head.weight is not None or tail.weight is not None:  # not the camera's layout
            return cloud_to_msg(Cloud.concatenate([head, tail]), frame_id=frame_id, stamp=stamp)
        msg = cloud_to_msg(tail, frame_id=frame_id, stamp=stamp)
        n, total = len(head), len(head) + len(tail)
        if head is not self._head or len(self._data) != total * msg.point_step:
            # The head written straight into the new buffer (a moving scene: every frame).
            self._data = array.array("B", [0]) * (total * msg.point_step)
            if n:
                _write_points(np.frombuffer(self._data, np.float32, count=4 * n).reshape(n, 4),
                              head.xyz, head.rgb, 0)
            self._head, self._head_dense = head, bool(np.isfinite(head.xyz.reshape(-1)).all())
        if len(tail):
            rows = np.frombuffer(self._data, np.float32).reshape(total, 4)
            rows[n:] = np.frombuffer(msg.data, np.float32).reshape(len(tail), 4)
        msg.width, msg.row_step = total, total * msg.point_step
        msg.is_dense = self._head_dense and msg.is_dense
        msg.data = self._data  # the message keeps the array.array as it is (see arrays_to_msg)
        return msg
