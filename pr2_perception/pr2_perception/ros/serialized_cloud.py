"""A sensor_msgs/PointCloud2 read straight from its serialisation (CDR), the bytes a raw
subscription takes.

rclpy's ``deserialize_message`` copies a cloud's points into the message's array.array
before the decoder reads them: 5.7 ms for the simulator's 9.2 MB cloud on the 2-core AMD
EPYC machine, where one memcpy of it takes 1.9. The serialised bytes already hold the
points, row after row: :func:`read_cloud` reads the few fields around them and gives a
:class:`SerializedCloud` whose ``data`` is a view of the bytes, which ``msg_to_cloud``
decodes as it decodes a message.

The layout is plain CDR (XCDR1, what Fast DDS and Cyclone DDS send for ROS 2 messages): a
4-byte encapsulation header naming the byte order, then each field in the order of the
.msg file, every number aligned to its own size counted from the end of that header, a
string as its length (with the closing NUL) and its bytes, a sequence as its length and
its elements.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass

from builtin_interfaces.msg import Time
from sensor_msgs.msg import PointField
from std_msgs.msg import Header

# The encapsulation kinds of plain CDR: big- and little-endian.
_BYTE_ORDERS = {b"\x00\x00": ">", b"\x00\x01": "<"}


@dataclass(frozen=True)
class SerializedCloud:
    """A PointCloud2's fields, read from its serialisation; ``data`` views those bytes."""

    header: Header
    height: int
    width: int
    fields: list
    is_bigendian: bool
    point_step: int
    row_step: int
    data: memoryview
    is_dense: bool


class _Reader:
    def __init__(self, data):
        if len(data) < 4:
            raise ValueError(f"{len(data)} bytes, fewer than a CDR encapsulation header")
        kind = bytes(data[:2])
        if kind not in _BYTE_ORDERS:
            raise ValueError(f"encapsulation 0x{kind.hex()} is not plain CDR")
        self.order = _BYTE_ORDERS[kind]
        self.view = memoryview(data)[4:]
        self.at = 0

    def number(self, code: str) -> int:
        size = struct.calcsize(code)
        self.at += -self.at % size
        return struct.unpack_from(self.order + code, self.take(size))[0]

    def string(self) -> str:
        length = self.number("I")  # the closing NUL included
        return bytes(self.take(length)[:-1]).decode() if length else ""

    def take(self, size: int) -> memoryview:
        if self.at + size > len(self.view):
            raise ValueError(f"truncated: {size} bytes wanted at byte {self.at + 4} of {len(self.view) + 4}")
        part = self.view[self.at:self.at + size]
        self.at += size
        return part


def read_cloud(data) -> SerializedCloud:
    """The PointCloud2 serialised in ``data`` (bytes), its points not copied. ValueError when
    the bytes are not a plain-CDR PointCloud2 (rclpy's ``deserialize_message`` reads other
    encodings)."""
    reader = _Reader(data)
    try:
        sec, nanosec = reader.number("i"), reader.number("I")
        frame_id = reader.string()
        height, width = reader.number("I"), reader.number("I")
        fields = []
        for _ in range(reader.number("I")):
            name = reader.string()
            fields.append(PointField(name=name, offset=reader.number("I"), datatype=reader.number("B"),
                                     count=reader.number("I")))
        is_bigendian = bool(reader.number("B"))
        point_step, row_step = reader.number("I"), reader.number("I")
        points = reader.take(reader.number("I"))
        is_dense = bool(reader.number("B"))
    except (UnicodeDecodeError, struct.error) as error:
        raise ValueError(f"not a serialised PointCloud2: {error}") from None
    return SerializedCloud(Header(stamp=Time(sec=sec, nanosec=nanosec), frame_id=frame_id), height, width,
                           fields, is_bigendian, point_step, row_step, points, is_dense)
