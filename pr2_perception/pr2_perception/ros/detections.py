"""Our detections as vision_msgs/Detection3DArray, the standard message for 3-D object
detections: tools that know vision_msgs (RViz's vision_msgs display, a grasp planner)
read it without pr2_perception_interfaces.

One Detection3D per DetectedObject, in the same order and under the array's header (the
frame and stamp of the cloud the objects were found in):

- ``bbox``: the object's oriented box (:func:`pr2_perception.boxes.oriented_box`): its
  centre, turned about the support surface's normal, and its size;
- ``results``: one hypothesis, the label as ``class_id`` (``unknown`` where recognition
  could not tell) with its confidence as ``score``. Its pose is the object's centroid, the
  point the mover picks at, with the box's orientation. The centroid is the mean of the
  points the camera saw, so it lies towards the camera and the object's top, a few
  centimetres from the box's centre; a consumer that picks like the mover reads it there.
- ``id`` stays empty: objects are not tracked from frame to frame.
"""
from __future__ import annotations

import math
from collections.abc import Sequence

from geometry_msgs.msg import Pose
from pr2_perception.boxes import OrientedBox
from pr2_perception_interfaces.msg import DetectedObject, DetectedObjectArray
from vision_msgs.msg import (BoundingBox3D, Detection3D, Detection3DArray, ObjectHypothesis,
                             ObjectHypothesisWithPose)


def pose_msg(position, quaternion) -> Pose:
    """A geometry_msgs/Pose of a position (x, y, z) and a quaternion (x, y, z, w)."""
    pose = Pose()
    pose.position.x, pose.position.y, pose.position.z = (float(v) for v in position)
    (pose.orientation.x, pose.orientation.y, pose.orientation.z,
     pose.orientation.w) = (float(v) for v in quaternion)
    return pose


def box_quaternion(box: OrientedBox) -> tuple[float, float, float, float]:
    """The box's rotation as ``(x, y, z, w)``, w >= 0: ``box.quaternion``, computed here on
    Python floats.

    ``OrientedBox.quaternion`` goes through SciPy's Rotation, ~0.1 ms a call for its
    argument checks, and every published box needs one, in two messages. The method is the
    same as SciPy's (the largest of the diagonal and the trace decides which component
    is computed first, so nothing is divided by a small number), so the results agree to
    rounding.
    """
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = box.rotation.tolist()
    m = ((m00, m01, m02), (m10, m11, m12), (m20, m21, m22))
    trace = m00 + m11 + m22
    decision = (m00, m11, m22, trace)
    choice = decision.index(max(decision))
    if choice == 3:
        q = [m21 - m12, m02 - m20, m10 - m01, 1.0 + trace]
    else:
        i = choice
        j, k = (i + 1) % 3, (i + 2) % 3
        q = [0.0, 0.0, 0.0, 0.0]
        q[i] = 1.0 - trace + 2.0 * m[i][i]
        q[j] = m[j][i] + m[i][j]
        q[k] = m[k][i] + m[i][k]
        q[3] = m[k][j] - m[j][k]
    norm = math.sqrt(sum(v * v for v in q))
    if q[3] < 0.0:
        norm = -norm
    return (q[0] / norm, q[1] / norm, q[2] / norm, q[3] / norm)


def box_msg(box: OrientedBox, quaternion) -> BoundingBox3D:
    """The box as a BoundingBox3D, turned by ``quaternion`` (the box's, computed once by
    the caller for both of a detection's poses)."""
    bbox = BoundingBox3D(center=pose_msg(box.center, quaternion))
    bbox.size.x, bbox.size.y, bbox.size.z = (float(v) for v in box.size)
    return bbox


def detection_msg(obj: DetectedObject, box: OrientedBox, header, quaternion=None) -> Detection3D:
    """``quaternion``: the box's (:func:`box_quaternion`), when the caller has it already."""
    centroid = (obj.centroid.x, obj.centroid.y, obj.centroid.z)
    result = ObjectHypothesisWithPose(
        hypothesis=ObjectHypothesis(class_id=obj.label, score=float(obj.confidence)))
    if quaternion is None:
        quaternion = box_quaternion(box)
    result.pose.pose = pose_msg(centroid, quaternion)
    return Detection3D(header=header, results=[result], bbox=box_msg(box, quaternion))


def check_boxes(array: DetectedObjectArray, boxes: Sequence[OrientedBox], quaternions=None) -> list:
    """``quaternions`` (the boxes' :func:`box_quaternion`, computed when None); a ValueError
    unless there is exactly one box, and one quaternion, per object."""
    if len(boxes) != len(array.objects):
        raise ValueError(f"{len(array.objects)} objects but {len(boxes)} boxes: each object needs "
                         f"its own box")
    if quaternions is None:
        return [box_quaternion(box) for box in boxes]
    if len(quaternions) != len(boxes):
        raise ValueError(f"{len(boxes)} boxes but {len(quaternions)} quaternions: give one per box")
    return list(quaternions)


def detections_3d(array: DetectedObjectArray, boxes: Sequence[OrientedBox],
                  quaternions=None) -> Detection3DArray:
    """The Detection3DArray of ``array``'s objects, ``boxes[i]`` being object i's box
    (``quaternions[i]`` its :func:`box_quaternion`, when the caller has them)."""
    quaternions = check_boxes(array, boxes, quaternions)
    return Detection3DArray(header=array.header, detections=[
        detection_msg(obj, box, array.header, quaternion)
        for obj, box, quaternion in zip(array.objects, boxes, quaternions)])
