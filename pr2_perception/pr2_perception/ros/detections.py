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


def box_msg(box: OrientedBox, quaternion) -> BoundingBox3D:
    """The box as a BoundingBox3D, turned by ``quaternion`` (the box's, which OrientedBox
    computes from its matrix on every access: the caller takes it once)."""
    bbox = BoundingBox3D(center=pose_msg(box.center, quaternion))
    bbox.size.x, bbox.size.y, bbox.size.z = (float(v) for v in box.size)
    return bbox


def detection_msg(obj: DetectedObject, box: OrientedBox, header) -> Detection3D:
    centroid = (obj.centroid.x, obj.centroid.y, obj.centroid.z)
    result = ObjectHypothesisWithPose(
        hypothesis=ObjectHypothesis(class_id=obj.label, score=float(obj.confidence)))
    quaternion = box.quaternion  # once for both poses
    result.pose.pose = pose_msg(centroid, quaternion)
    return Detection3D(header=header, results=[result], bbox=box_msg(box, quaternion))


def check_boxes(array: DetectedObjectArray, boxes: Sequence[OrientedBox]) -> None:
    """A ValueError unless there is exactly one box per object."""
    if len(boxes) != len(array.objects):
        raise ValueError(f"{len(array.objects)} objects but {len(boxes)} boxes: each object needs "
                         f"its own box")


def detections_3d(array: DetectedObjectArray, boxes: Sequence[OrientedBox]) -> Detection3DArray:
    """The Detection3DArray of ``array``'s objects, ``boxes[i]`` being object i's box."""
    check_boxes(array, boxes)
    return Detection3DArray(header=array.header, detections=[
        detection_msg(obj, box, array.header) for obj, box in zip(array.objects, boxes)])
