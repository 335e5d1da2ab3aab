"""The detections for RViz: a visualization_msgs/MarkerArray with a box and a label per object.

Every array starts with a DELETEALL whose namespace is empty, which RViz takes as "clear
every namespace", then holds, for object i, a CUBE (namespace ``boxes``, id i) and a
TEXT_VIEW_FACING label (namespace ``labels``, id i). So each frame replaces the last one
whole: a frame with fewer objects leaves no box or label of the previous one on screen,
and nothing has to be remembered between frames.

Colours follow the label, not the object's place in the frame, so an object keeps its
colour while the order of the clusters changes, and from run to run; ``unknown`` is grey.
"""
from __future__ import annotations

import colorsys
import zlib
from collections.abc import Sequence

from pr2_perception.boxes import OrientedBox
from pr2_perception.classifier import UNKNOWN_LABEL
from pr2_perception.ros.detections import check_boxes, pose_msg
from pr2_perception_interfaces.msg import DetectedObjectArray
from visualization_msgs.msg import Marker, MarkerArray

BOX_NAMESPACE = "boxes"
LABEL_NAMESPACE = "labels"
BOX_ALPHA = 0.5        # see-through, so the object's points stay visible inside
LABEL_MARGIN = 0.04    # m between the box's top and the label's middle
TEXT_HEIGHT = 0.05     # m, the height of a capital letter
UNKNOWN_COLOUR = (0.6, 0.6, 0.6)


def label_colour(label: str) -> tuple[float, float, float]:
    """An RGB colour (0..1) of its own for each label, the same in every process.

    The hue comes from a CRC of the label (Python's own hash() differs between processes);
    similar labels such as ``soap`` and ``soap2`` get unrelated hues.
    """
    if not label or label == UNKNOWN_LABEL:
        return UNKNOWN_COLOUR
    hue = zlib.crc32(label.encode()) / 2**32
    return colorsys.hsv_to_rgb(hue, 0.8, 0.95)


def object_markers(array: DetectedObjectArray, boxes: Sequence[OrientedBox],
                   quaternions=None) -> MarkerArray:
    """DELETEALL, then a CUBE and a text label for each of ``array``'s objects (``boxes[i]``
    being object i's box, ``quaternions[i]`` its ``box_quaternion`` when the caller has them)."""
    quaternions = check_boxes(array, boxes, quaternions)
    clear = Marker(action=Marker.DELETEALL)
    clear.header = array.header
    markers = [clear]
    for index, (obj, box, quaternion) in enumerate(zip(array.objects, boxes, quaternions)):
        colour = label_colour(obj.label)
        cube = Marker(ns=BOX_NAMESPACE, id=index, type=Marker.CUBE, action=Marker.ADD,
                      pose=pose_msg(box.center, quaternion))
        cube.header = array.header
        cube.scale.x, cube.scale.y, cube.scale.z = (float(v) for v in box.size)
        cube.color.r, cube.color.g, cube.color.b = colour
        cube.color.a = BOX_ALPHA
        # Above the box along its own up axis (the surface normal), clear of the object.
        top = box.center + (box.size[2] / 2 + LABEL_MARGIN) * box.rotation[:, 2]
        text = Marker(ns=LABEL_NAMESPACE, id=index, type=Marker.TEXT_VIEW_FACING,
                      action=Marker.ADD, text=f"{obj.label} {obj.confidence:.2f}",
                      pose=pose_msg(top, (0.0, 0.0, 0.0, 1.0)))
        text.header = array.header
        text.scale.z = TEXT_HEIGHT
        text.color.r, text.color.g, text.color.b = colour
        text.color.a = 1.0
        markers += [cube, text]
    return MarkerArray(markers=markers)
