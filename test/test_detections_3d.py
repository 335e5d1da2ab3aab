"""Detections as standard messages: vision_msgs/Detection3DArray (pr2_perception.ros.detections)
and the box-and-label MarkerArray (pr2_perception.ros.markers).

What each field holds, exactly what RViz is sent frame after frame (checked against a model
of RViz's marker display, so a box of a vanished object staying on screen would show), and
both messages through a second process and back.
"""
import ast
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from scipy.spatial.transform import Rotation
from visualization_msgs.msg import Marker, MarkerArray

from pr2_perception.boxes import OrientedBox, oriented_box
from pr2_perception.ros.detections import box_quaternion, detections_3d
from pr2_perception.ros.markers import (BOX_NAMESPACE, LABEL_MARGIN, LABEL_NAMESPACE,
                                        UNKNOWN_COLOUR, label_colour, object_markers)
from pr2_perception.synthetic import box_surface
from pr2_perception_interfaces.msg import DetectedObject, DetectedObjectArray
from vision_msgs.msg import Detection3DArray

ECHO_PEER = Path(__file__).parent / "peers" / "echo_peer.py"
# (label, confidence, centre, size, yaw in degrees): what the scene holds.
OBJECTS = [("biscuits", 0.93, (0.55, -0.24, 0.685), (0.19, 0.06, 0.15), 80.0),
           ("soap", 0.71, (0.56, -0.02, 0.66), (0.14, 0.065, 0.10), 42.0),
           ("unknown", 0.0, (0.46, 0.22, 0.66), (0.065, 0.04, 0.105), -57.0)]


def frame(objects=OBJECTS, second=7):
    """A classifier output of `objects` (centroids as the cluster node computes them) and
    each object's box, as the classifier node fits them."""
    array = DetectedObjectArray()
    array.header.frame_id = "base_footprint"
    array.header.stamp.sec = second
    boxes = []
    rng = np.random.default_rng(second)
    for label, confidence, centre, size, yaw in objects:
        points = box_surface(centre, size, spacing=0.005, yaw=np.radians(yaw)).xyz.astype(float)
        points += rng.normal(0.0, 0.001, points.shape)
        obj = DetectedObject(label=label, confidence=confidence)
        obj.centroid.x, obj.centroid.y, obj.centroid.z = points.mean(axis=0)
        array.objects.append(obj)
        boxes.append(oriented_box(points))
    return array, boxes


def xyz(v):
    return np.array([v.x, v.y, v.z])


def xyzw(q):
    return np.array([q.x, q.y, q.z, q.w])


def yaw_of(q) -> float:
    return float(np.arctan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y**2 + q.z**2)))


# ---------------------------------------------------------------- Detection3DArray

def test_each_detection_carries_its_box_label_score_and_pick_point():
    array, boxes = frame()
    message = detections_3d(array, boxes)

    assert message.header == array.header
    assert len(message.detections) == len(OBJECTS)
    for detection, obj, box, (label, confidence, centre, size, yaw) in zip(
            message.detections, array.objects, boxes, OBJECTS):
        assert detection.header == array.header
        assert detection.id == ""  # no tracking across frames
        # The box: centred on the box, turned about the surface normal only.
        np.testing.assert_allclose(xyz(detection.bbox.center.position), box.center)
        np.testing.assert_allclose(xyzw(detection.bbox.center.orientation), box.quaternion)
        np.testing.assert_allclose(xyz(detection.bbox.size), box.size)
        np.testing.assert_allclose(xyz(detection.bbox.center.position), centre, atol=0.005)
        np.testing.assert_allclose(xyz(detection.bbox.size), size, atol=0.01)
        found = yaw_of(detection.bbox.center.orientation)
        assert abs((found - np.radians(yaw) + np.pi / 2) % np.pi - np.pi / 2) < np.radians(5)
        # One hypothesis: the label ("unknown" included) with its score, at the centroid.
        (result,) = detection.results
        assert (result.hypothesis.class_id, result.hypothesis.score) == (label, confidence)
        np.testing.assert_array_equal(xyz(result.pose.pose.position), xyz(obj.centroid))
        np.testing.assert_allclose(xyzw(result.pose.pose.orientation), box.quaternion)


def test_the_published_orientation_is_the_boxes_quaternion():
    array, boxes = frame()
    # Turned about z through the whole circle (w = 0 at a half turn), and tilted ones.
    rotations = [box.rotation for box in boxes] + [Rotation.from_euler("z", yaw).as_matrix()
                                                   for yaw in np.linspace(-np.pi, np.pi, 73)]
    rotations += list(Rotation.random(50, random_state=3).as_matrix())
    rotations += [np.diag(d) for d in ([1.0, -1, -1], [-1.0, 1, -1], [-1.0, -1, 1], [1.0, 1, 1])]
    for rotation in rotations:
        box = OrientedBox(center=np.zeros(3), rotation=rotation, size=np.ones(3))
        np.testing.assert_allclose(box_quaternion(box), box.quaternion, rtol=0, atol=1e-15)
        assert box_quaternion(box)[3] >= 0
    with pytest.raises(ValueError, match="3 boxes but 2 quaternions"):
        detections_3d(array, boxes, [box_quaternion(box) for box in boxes[:2]])


def test_an_empty_frame_gives_an_empty_array_with_its_header():
    array, boxes = frame([])
    message = detections_3d(array, boxes)
    assert message.detections == [] and message.header == array.header


@pytest.mark.parametrize("convert", [detections_3d, object_markers])
def test_a_box_per_object_is_required(convert):
    array, boxes = frame()
    with pytest.raises(ValueError, match="3 objects but 2 boxes"):
        convert(array, boxes[:2])


# ---------------------------------------------------------------- MarkerArray

def test_n_objects_give_deleteall_then_n_cubes_and_n_texts():
    array, boxes = frame()
    markers = object_markers(array, boxes).markers

    assert markers[0].action == Marker.DELETEALL and markers[0].ns == ""  # every namespace
    assert len(markers) == 1 + 2 * len(OBJECTS)
    cubes = [m for m in markers if m.type == Marker.CUBE]
    texts = [m for m in markers if m.type == Marker.TEXT_VIEW_FACING]
    assert len(cubes) == len(texts) == len(OBJECTS)
    assert [(m.ns, m.id) for m in cubes] == [(BOX_NAMESPACE, i) for i in range(len(OBJECTS))]
    assert [(m.ns, m.id) for m in texts] == [(LABEL_NAMESPACE, i) for i in range(len(OBJECTS))]
    for cube, text, box, (label, confidence, *_) in zip(cubes, texts, boxes, OBJECTS):
        for marker in (cube, text):
            assert marker.action == Marker.ADD and marker.header == array.header
            assert marker.lifetime.sec == marker.lifetime.nanosec == 0  # until replaced
        np.testing.assert_allclose(xyz(cube.pose.position), box.center)
        np.testing.assert_allclose(xyzw(cube.pose.orientation), box.quaternion)
        np.testing.assert_allclose(xyz(cube.scale), box.size)
        assert text.text == f"{label} {confidence:.2f}"
        np.testing.assert_allclose(xyz(text.pose.position),
                                   box.center + (0, 0, box.size[2] / 2 + LABEL_MARGIN))
        assert text.scale.z > 0
        colour = label_colour(label)
        for marker in (cube, text):
            assert (marker.color.r, marker.color.g, marker.color.b) == pytest.approx(colour)
        assert 0 < cube.color.a < 1 and text.color.a == 1.0  # see-through box


class MarkerDisplay:
    """What RViz 2's MarkerArray display keeps on screen: markers by (namespace, id).
    DELETEALL clears every namespace when its own is empty and only its own otherwise;
    DELETE removes one marker; ADD adds or replaces one."""

    def __init__(self):
        self.shown = {}

    def receive(self, array: MarkerArray):
        for marker in array.markers:
            if marker.action == Marker.DELETEALL:
                self.shown = {} if not marker.ns else {
                    key: m for key, m in self.shown.items() if key[0] != marker.ns}
            elif marker.action == Marker.DELETE:
                self.shown.pop((marker.ns, marker.id), None)
            else:
                self.shown[(marker.ns, marker.id)] = marker


def test_a_frame_with_fewer_objects_leaves_no_stale_marker():
    display = MarkerDisplay()
    display.receive(object_markers(*frame()))
    assert len(display.shown) == 2 * len(OBJECTS)

    later = [("soap", 0.88, (0.40, 0.10, 0.66), (0.14, 0.065, 0.10), 10.0)]
    array, boxes = frame(later, second=8)
    display.receive(object_markers(array, boxes))
    assert sorted(display.shown) == [(BOX_NAMESPACE, 0), (LABEL_NAMESPACE, 0)]
    cube, text = display.shown[(BOX_NAMESPACE, 0)], display.shown[(LABEL_NAMESPACE, 0)]
    assert cube.header.stamp.sec == text.header.stamp.sec == 8
    np.testing.assert_allclose(xyz(cube.pose.position), boxes[0].center)
    assert text.text == "soap 0.88"

    display.receive(object_markers(*frame([], second=9)))
    assert display.shown == {}


def test_colours_follow_the_label_in_every_process():
    assert label_colour("soap") == label_colour("soap")
    assert len({label_colour(name) for name in ("biscuits", "soap", "soap2", "book", "glue")}) == 5
    assert label_colour("unknown") == label_colour("") == UNKNOWN_COLOUR
    # An object keeps its colour when its place in the frame changes.
    array, boxes = frame(OBJECTS[::-1])
    cubes = [m for m in object_markers(array, boxes).markers if m.type == Marker.CUBE]
    assert (cubes[-1].color.r, cubes[-1].color.g, cubes[-1].color.b) == pytest.approx(
        label_colour("biscuits"))
    # Another interpreter, with another string-hash seed, picks the same colour.
    other = subprocess.run(
        [sys.executable, "-c", "from pr2_perception.ros.markers import label_colour; "
                               "print(repr(label_colour('biscuits')))"],
        capture_output=True, text=True, timeout=60, env=dict(os.environ, PYTHONHASHSEED="12345"))
    assert other.returncode == 0, other.stderr
    assert ast.literal_eval(other.stdout.strip()) == pytest.approx(label_colour("biscuits"))


# ---------------------------------------------------------------- through a second process

@pytest.mark.dds
def test_detections_and_markers_round_trip_through_a_second_process(ros):
    peer = subprocess.Popen([sys.executable, str(ECHO_PEER),
                             "vision_msgs/msg/Detection3DArray", "/test/detections_3d",
                             "/test/detections_3d/echo",
                             "visualization_msgs/msg/MarkerArray", "/test/object_markers",
                             "/test/object_markers/echo"])
    try:
        node = ros.add(Node("round_trip_test", context=ros.context))
        profile = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        back = {"detections": [], "markers": []}
        node.create_subscription(Detection3DArray, "/test/detections_3d/echo",
                                 back["detections"].append, profile)
        node.create_subscription(MarkerArray, "/test/object_markers/echo",
                                 back["markers"].append, profile)
        detections_pub = node.create_publisher(Detection3DArray, "/test/detections_3d", profile)
        markers_pub = node.create_publisher(MarkerArray, "/test/object_markers", profile)
        array, boxes = frame()
        sent_detections, sent_markers = detections_3d(array, boxes), object_markers(array, boxes)

        def echoed():
            # Until the peer is up and matched, a message can go before it listens: resend.
            if not back["detections"]:
                detections_pub.publish(sent_detections)
            if not back["markers"]:
                markers_pub.publish(sent_markers)
            ros.spin_for(0.2)
            return back["detections"] and back["markers"]

        assert ros.spin_until(echoed, timeout_s=30.0), "nothing came back from the peer"
        assert back["detections"][0] == sent_detections
        # Colours are float32 on the wire: compare with what serialisation makes of them.
        assert back["markers"][0] == deserialize_message(serialize_message(sent_markers), MarkerArray)
        assert back["detections"][0].detections[2].results[0].hypothesis.class_id == "unknown"
        types = dict(node.get_topic_names_and_types())
        assert types["/test/detections_3d"] == ["vision_msgs/msg/Detection3DArray"]
        assert types["/test/object_markers"] == ["visualization_msgs/msg/MarkerArray"]
    finally:
        peer.terminate()
        try:
            peer.wait(timeout=10)
        except subprocess.TimeoutExpired:  # never leave a peer behind on this test's domain
            peer.kill()
            peer.wait()
