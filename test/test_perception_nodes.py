"""filter_node -> cluster_node -> classifier_node in an executor and in perception_container.

The input is the synthetic reference scene 1 at half the camera's resolution
(167k points; seeded, so every run sees the same cloud, and the core's own
result on it is the exact expectation). Frames are told apart by their
header stamp (1, 2, 3, ... s), not by the clock. Warnings are read from
/rosout, where a user would see them (rqt_console, `ros2 topic echo`).
"""
import os
import signal
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
from rcl_interfaces.msg import Log, Parameter as ParameterMsg, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.node import Node
from rclpy.parameter import Parameter
from visualization_msgs.msg import Marker, MarkerArray

from pr2_perception.cloud import Cloud
from pr2_perception.nodes.classifier_node import ClassifierNode
from pr2_perception.nodes.cluster_node import ClusterNode
from pr2_perception.nodes.filter_node import FilterNode
from pr2_perception.pipeline import (FilterParams, PerceptionParams, cluster_objects, filter_scene,
                                     recognise)
from pr2_perception.ros import qos
from pr2_perception.ros.pointcloud2 import arrays_to_msg, cloud_to_msg
from pr2_perception.synthetic import plane_grid
from pr2_sim.analytic import tabletop_scene
from pr2_perception_interfaces.msg import DetectedObject, DetectedObjectArray, StageTimes
from perception_fixtures import HEIGHT, WIDTH, Probe, pipeline, result
from rosutil import overrides

pytestmark = pytest.mark.dds
CONTAINER = Path(sys.executable).parent / "perception_container"


# ---------------------------------------------------------------- fixtures and helpers

@pytest.fixture(scope="module")
def scene():
    return tabletop_scene(1, width=WIDTH, height=HEIGHT, seed=0)


@pytest.fixture(scope="module")
def expected(scene, model_path):
    """The core's result on the scene: (label, centroid) per cluster, largest first."""
    from pr2_perception.classifier import load_model

    params = PerceptionParams()
    # The scene is in the working frame ("world"): the node applies no transform, nor auto-levels.
    objects, _, _ = filter_scene(scene.cloud, params, to_working=np.eye(4))
    clusters, _ = cluster_objects(objects, params)
    labels, _, _ = recognise(clusters, load_model(model_path), params)
    return [(label, c.centroid()) for label, c in zip(labels, clusters)]


def truth_centroids(scene):
    """Mean position of each object's visible surface points (above the table top)."""
    xyz, index = scene.cloud.xyz, scene.object_index
    return {name: xyz[(index == i) & (xyz[:, 2] > 0.615)].mean(axis=0)
            for i, name in enumerate(scene.names)}


def assert_same(found, expected):
    assert [label for label, _ in found] == [label for label, _ in expected]
    for (_, a), (_, b) in zip(found, expected):
        np.testing.assert_allclose(a, b, atol=1e-5)


# ---------------------------------------------------------------- the pipeline works

def test_nodes_find_and_label_the_scene_objects(ros, scene, model_path, expected):
    probe, _ = pipeline(ros, model_path=str(model_path))
    scene_msg = cloud_to_msg(scene.cloud)
    assert probe.send(probe.cloud_pub, scene_msg, 1,
                      lambda: probe.frames("/pr2/detected_objects", 1)
                      and probe.frames("/pr2/classifier/timing", 1))

    clusters = probe.frames("/pr2/clusters", 1)[0]
    assert len(clusters.objects) == 3 and all(not o.label for o in clusters.objects)
    found = result(probe.frames("/pr2/detected_objects", 1)[0])
    assert_same(found, expected)
    truth = truth_centroids(scene)
    for label, centroid in found:
        assert np.abs(centroid[:2] - truth[label][:2]).max() < 0.02, label
        assert abs(centroid[2] - truth[label][2]) < 0.03, label
    detections = probe.frames("/pr2/detected_objects", 1)[0]
    assert all(0 < obj.confidence <= 1 and obj.cloud.width > 30 for obj in detections.objects)

    markers = probe.frames("/pr2/object_markers", 1)[0].markers
    assert markers[0].action == Marker.DELETEALL
    texts = [m for m in markers if m.type == Marker.TEXT_VIEW_FACING]
    cubes = [m for m in markers if m.type == Marker.CUBE]
    assert sorted(m.text.split()[0] for m in texts) == ["biscuits", "soap", "soap2"]
    assert len(cubes) == 3 and len(markers) == 7

    # The same objects as vision_msgs detections: label, score, the centroid the mover
    # picks at, and a box of the object's size turned as the object stands.
    assert probe.ros.spin_until(lambda: probe.frames("/pr2/detections_3d", 1), 5)
    boxes = probe.frames("/pr2/detections_3d", 1)[0]
    assert boxes.header == detections.header
    assert len(boxes.detections) == len(detections.objects)
    truth = {scene.names[box.label]: box for box in scene.boxes if box.label >= 0}
    for detection, obj, cube in zip(boxes.detections, detections.objects, cubes):
        (hypothesis,) = detection.results
        assert hypothesis.hypothesis.class_id == obj.label
        # DetectedObject's confidence is a float32 on the wire, the score a float64.
        assert hypothesis.hypothesis.score == pytest.approx(obj.confidence, rel=1e-6)
        assert hypothesis.pose.pose.position == obj.centroid
        assert (cube.pose, cube.scale.x, cube.scale.y, cube.scale.z) == (
            detection.bbox.center, detection.bbox.size.x, detection.bbox.size.y, detection.bbox.size.z)
        true_box = truth[obj.label]
        footprint = sorted(true_box.size[:2], reverse=True)
        assert abs(detection.bbox.size.x - footprint[0]) < 0.01, obj.label
        assert abs(detection.bbox.size.y - footprint[1]) < 0.01, obj.label
        # The filter keeps object points from 1 cm above the table: the box starts there.
        assert -0.02 < detection.bbox.size.z - true_box.size[2] < 0.005, obj.label
        q = detection.bbox.center.orientation
        yaw = np.arctan2(2 * q.w * q.z, 1 - 2 * q.z**2)
        long_side = true_box.rotation[:, int(np.argmax(true_box.size[:2]))]
        true_yaw = np.arctan2(long_side[1], long_side[0])
        assert abs((yaw - true_yaw + np.pi / 2) % np.pi - np.pi / 2) < np.radians(5), obj.label
    for topic, stage in [("/pr2/filter/timing", "outliers"), ("/pr2/cluster/timing", "cluster"),
                         ("/pr2/classifier/timing", "features")]:
        timing = probe.frames(topic, 1)[0]
        assert stage in timing.stages and timing.total_milliseconds >= sum(timing.milliseconds) * 0.99
    assert probe.frames("/pr2/filter/timing", 1)[0].input_points == len(scene.cloud)
    # In one process the nodes hand their outputs over decoded (ros/intra_process.py): only
    # the filter, whose input came through DDS, decodes a cloud.
    assert "decode" in probe.frames("/pr2/filter/timing", 1)[0].stages
    assert "decode" not in probe.frames("/pr2/cluster/timing", 1)[0].stages
    assert "decode" not in probe.frames("/pr2/classifier/timing", 1)[0].stages


def test_without_a_model_every_object_is_unknown_with_one_warning(ros, scene, tmp_path):
    classifier = ros.add(ClassifierNode(context=ros.context, parameter_overrides=overrides(
        model_path=str(tmp_path / "absent.skops"))))
    probe = Probe(ros)
    probe.wait_for_subscribers(probe.clusters_pub, classifier.objects_pub, classifier.detections_pub)
    objects, _, _ = filter_scene(scene.cloud)
    clusters, _ = cluster_objects(objects)
    array = DetectedObjectArray(objects=[DetectedObject(cloud=cloud_to_msg(c)) for c in clusters])
    for second in (1, 2, 3):
        assert probe.send(probe.clusters_pub, array, second,
                          lambda: probe.frames("/pr2/detected_objects", second))
        out = probe.frames("/pr2/detected_objects", second)[0]
        assert [(o.label, o.confidence) for o in out.objects] == [("unknown", 0.0)] * 3
        assert probe.ros.spin_until(lambda: probe.frames("/pr2/detections_3d", second), 5)
        boxes = probe.frames("/pr2/detections_3d", second)[0]
        assert [(d.results[0].hypothesis.class_id, d.results[0].hypothesis.score)
                for d in boxes.detections] == [("unknown", 0.0)] * 3
    probe.ros.spin_until(lambda: probe.warnings("classifier_node", "absent.skops"), 5)
    warned = probe.warnings("classifier_node", "absent.skops")
    assert len(warned) == 1 and "train_svm" in warned[0]  # rate-limited: 3 frames, one warning


def test_the_boxes_are_fitted_only_while_someone_listens_to_the_viewers_topics(ros, scene, model_path):
    classifier = ros.add(ClassifierNode(context=ros.context, parameter_overrides=overrides(
        model_path=str(model_path))))
    node = ros.add(Node("mover_like", context=ros.context))
    clusters_pub = node.create_publisher(DetectedObjectArray, "/pr2/clusters", qos.CLOUD)
    got = defaultdict(list)
    for topic, kind in [("/pr2/detected_objects", DetectedObjectArray),
                        ("/pr2/classifier/timing", StageTimes)]:
        node.create_subscription(kind, topic, lambda m, t=topic: got[t].append(m), qos.DETECTIONS)
    assert ros.spin_until(lambda: clusters_pub.get_subscription_count() > 0
                          and classifier.timing_pub.get_subscription_count() > 0, 15)
    objects, _, _ = filter_scene(scene.cloud)
    clusters, _ = cluster_objects(objects)
    array = DetectedObjectArray(objects=[DetectedObject(cloud=cloud_to_msg(c)) for c in clusters])

    def send(second):
        array.header.stamp.sec = second
        clusters_pub.publish(array)
        assert ros.spin_until(lambda: [m for m in got["/pr2/classifier/timing"]
                                       if m.header.stamp.sec == second], 10)
        return [m for m in got["/pr2/classifier/timing"] if m.header.stamp.sec == second][0]

    # Only the detections are listened to: no box is fitted, no viewer message sent.
    assert "boxes" not in send(1).stages
    assert len(got["/pr2/detected_objects"][-1].objects) == 3
    markers = []
    node.create_subscription(MarkerArray, "/pr2/object_markers", markers.append, qos.DETECTIONS)
    assert ros.spin_until(lambda: classifier.markers_pub.get_subscription_count() > 0, 15)
    assert "boxes" in send(2).stages
    assert ros.spin_until(lambda: markers, 5)
    assert len(markers[0].markers) == 1 + 2 * 3


@pytest.mark.parametrize("intra_process", ["on", "off"])
def test_perception_container_gives_the_same_result(ros, scene, model_path, expected, tmp_path,
                                                    intra_process):
    params = tmp_path / "params.yaml"
    params.write_text(f"classifier_node:\n  ros__parameters:\n    model_path: {model_path}\n")
    log = open(tmp_path / "container.log", "w")
    container = subprocess.Popen([str(CONTAINER), "--intra-process", intra_process,
                                  "--ros-args", "--params-file", str(params)],
                                 stdout=log, stderr=subprocess.STDOUT,
                                 env=dict(os.environ, PYTHONFAULTHANDLER="1"))
    try:
        probe = Probe(ros)
        scene_msg = cloud_to_msg(scene.cloud)
        # Until every node is up and matched, frames can fall between them: resend until one
        # makes it through (each frame has its own stamp).
        for second in range(1, 40):
            if probe.send(probe.cloud_pub, scene_msg, second,
                          lambda: probe.frames("/pr2/detected_objects", second), timeout_s=1.5):
                break
        else:
            pytest.fail(f"no detections from perception_container:\n"
                        f"{(tmp_path / 'container.log').read_text()}")
        assert_same(result(probe.frames("/pr2/detected_objects", second)[0]), expected)
        assert len(probe.frames("/pr2/clusters", second)[0].objects) == 3
        # The cluster node decodes its input only when it came through DDS.
        assert probe.ros.spin_until(lambda: probe.frames("/pr2/cluster/timing", second), 5)
        stages = probe.frames("/pr2/cluster/timing", second)[0].stages
        assert ("decode" in stages) == (intra_process == "off"), stages
        assert container.poll() is None
    finally:
        container.terminate()
        try:
            status = container.wait(timeout=15)
        except subprocess.TimeoutExpired:
            container.send_signal(signal.SIGABRT)  # faulthandler: the threads' stacks to the log
            container.wait(timeout=10)
            status = "hung"
        log.close()
    assert status == 0, (tmp_path / "container.log").read_text()


# ---------------------------------------------------------------- bad input

def colourless(xyz):
    return arrays_to_msg(xyz, colour_field=None)


def malformed(msg):
    msg.data = msg.data[:-5]  # width * height * point_step no longer matches
    return msg


def test_bad_input_gives_one_warning_and_the_nodes_go_on(ros, scene):
    probe, (filter_node, cluster_node, classifier) = pipeline(ros, model_path="/nonexistent.skops")
    detected = "/pr2/detected_objects"
    table_only = plane_grid((0.4, 0.8), (-0.4, 0.4), 0.61, 0.004)
    cases = [  # (what, message, warning node and text, detections then expected)
        ("zero clusters", cloud_to_msg(table_only), "cluster_node", "no clusters", 0),
        ("empty cloud", cloud_to_msg(Cloud.empty()), "filter_node", "it is empty", 0),
        ("all-NaN points", arrays_to_msg(np.full((12, 10, 3), np.nan, np.float32)), "filter_node",
         "none of its 120 points is finite", 0),
        ("no colour", colourless(scene.cloud.xyz), "filter_node", "without colour", None),
        ("malformed", malformed(cloud_to_msg(scene.cloud)), "filter_node", "data has", None),
    ]
    second = 0
    for what, msg, node_name, text, n_detected in cases:
        for _ in range(2):  # the same problem twice: still one warning
            second += 1
            assert probe.send(probe.cloud_pub, msg, second,
                              lambda: probe.warnings(node_name, text)
                              and (n_detected is None or probe.frames(detected, second))), what
        probe.ros.spin_for(0.3)  # a second warning would have arrived by now
        if n_detected is None:
            assert not probe.frames("/pr2/objects/points", second), what
            assert not probe.frames(detected, second), what
        else:
            assert len(probe.frames(detected, second)[0].objects) == n_detected, what
        assert len(probe.warnings(node_name, text)) == 1, what

    # Bad messages straight into the later nodes.
    second += 1
    assert probe.send(probe.objects_pub, malformed(cloud_to_msg(scene.cloud)), second,
                      lambda: probe.warnings("cluster_node", "malformed"))
    objects, _, _ = filter_scene(scene.cloud)
    good = [DetectedObject(cloud=cloud_to_msg(c)) for c in cluster_objects(objects)[0]]
    mixed = DetectedObjectArray(objects=[DetectedObject(cloud=malformed(cloud_to_msg(objects))),
                                         DetectedObject(cloud=colourless(objects.xyz))] + good)
    second += 1
    assert probe.send(probe.clusters_pub, mixed, second,
                      lambda: probe.frames(detected, second)
                      and probe.warnings("classifier_node", "malformed")
                      and probe.warnings("classifier_node", "no colour"))
    assert len(probe.frames(detected, second)[0].objects) == 3

    # ... and every node still works.
    second += 1
    assert probe.send(probe.cloud_pub, cloud_to_msg(scene.cloud), second,
                      lambda: probe.frames(detected, second))
    assert [o.label for o in probe.frames(detected, second)[0].objects] == ["unknown"] * 3
    assert len(probe.warnings("classifier_node", "nonexistent.skops")) == 1
    assert not any(log.level >= Log.ERROR for log in probe.logs)  # no exception reached the net


def test_core_stages_accept_empty_input():
    objects, table, times = filter_scene(Cloud.empty())
    assert len(objects) == len(table) == 0 and set(times) == {"crop", "voxel", "outliers", "plane"}
    assert filter_scene(Cloud.empty(), crop=False).objects.xyz.shape == (0, 3)
    nan = Cloud(np.full((50, 3), np.nan, np.float32), np.zeros((50, 3), np.uint8))
    result = filter_scene(nan)
    assert len(result.objects) == 0 and "no points with a finite position" in result.problem
    assert cluster_objects(Cloud.empty())[0] == []
    labels, confidences, _ = recognise([], None)
    assert labels == [] and len(confidences) == 0


# ---------------------------------------------------------------- run-time parameters

def set_parameter(ros, probe, node_name, name, value):
    """`ros2 param set` over the node's set_parameters service; returns (successful, reason)."""
    client = probe.node.create_client(SetParameters, f"/{node_name}/set_parameters")
    assert client.wait_for_service(timeout_sec=5.0)
    if isinstance(value, list):
        parameter_value = ParameterValue(type=ParameterType.PARAMETER_DOUBLE_ARRAY, double_array_value=value)
    elif isinstance(value, int):
        parameter_value = ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=value)
    elif isinstance(value, float):
        parameter_value = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
    else:
        parameter_value = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
    future = client.call_async(SetParameters.Request(
        parameters=[ParameterMsg(name=name, value=parameter_value)]))
    assert ros.spin_until(future.done, 5.0)
    probe.node.destroy_client(client)
    outcome = future.result().results[0]
    return outcome.successful, outcome.reason


def test_parameters_change_at_run_time_when_valid(ros, scene, model_path):
    probe, (filter_node, cluster_node, classifier) = pipeline(ros, model_path="/nonexistent.skops")
    scene_msg = cloud_to_msg(scene.cloud)
    detected = "/pr2/detected_objects"

    def frame(second):
        assert probe.send(probe.cloud_pub, scene_msg, second, lambda: probe.frames(detected, second))
        return [o.label for o in probe.frames(detected, second)[0].objects]

    assert frame(1) == ["unknown"] * 3

    ok, reason = set_parameter(ros, probe, "filter_node", "crop_z", [1.0, 0.6])
    assert not ok and "crop_z" in reason and "minimum <= maximum" in reason
    ok, reason = set_parameter(ros, probe, "cluster_node", "cluster_max_size", 10)
    assert not ok and "cluster_max_size must be >= cluster_min_size (30)" in reason
    ok, reason = set_parameter(ros, probe, "filter_node", "voxel_leaf", 0.0)  # below its range
    assert not ok and "voxel_leaf" in reason
    ok, reason = set_parameter(ros, probe, "classifier_node", "feature_colour_space", "lab")
    assert not ok and "colour_space" in reason
    assert filter_node.get_parameter("crop_z").value == pytest.approx(FilterParams().crop_z)
    assert cluster_node.params.cluster_max_size == 20000
    assert len(frame(2)) == 3  # the rejected values changed nothing

    # Only the biscuits (y = -0.24) lie in y < -0.1: one object from the next frame on.
    assert set_parameter(ros, probe, "filter_node", "crop_y", [-0.457, -0.1]) == (True, "")
    assert len(frame(3)) == 1
    assert set_parameter(ros, probe, "filter_node", "crop_y", [-0.457, 0.457]) == (True, "")
    assert set_parameter(ros, probe, "cluster_node", "cluster_min_size", 100_000)[0] is False
    assert set_parameter(ros, probe, "cluster_node", "cluster_max_size", 100_000) == (True, "")
    assert set_parameter(ros, probe, "cluster_node", "cluster_min_size", 100_000) == (True, "")
    assert frame(4) == []
    assert set_parameter(ros, probe, "cluster_node", "cluster_min_size", 30) == (True, "")
    # A model given at run time is loaded and used.
    assert set_parameter(ros, probe, "classifier_node", "model_path", str(model_path)) == (True, "")
    assert sorted(frame(5)) == ["biscuits", "soap", "soap2"]


def test_a_bad_start_up_value_is_refused_naming_parameter_value_and_range(ros):
    from pr2_perception.ros.params import ParameterError

    cases = [
        (FilterNode, dict(voxel_leaf=0.0),
         "filter_node: parameter voxel_leaf = 0.0 is not allowed: it must be a number with a "
         "decimal point from 0.0005 to 1.0"),
        (FilterNode, dict(plane_iterations=2.5),
         "filter_node: parameter plane_iterations = 2.5 is not allowed: it must be an integer "
         "from 1 to 100000"),
        (FilterNode, dict(crop_z=[1.0, 0.6]), "filter_node: crop_z"),
        (ClusterNode, dict(cluster_max_size=10),
         "cluster_node: cluster_max_size must be >= cluster_min_size (30), got 10"),
        (ClassifierNode, dict(feature_use_normals="yes"),
         "classifier_node: parameter feature_use_normals = 'yes' is not allowed: it must be true "
         "or false"),
    ]
    for node_class, values, message in cases:
        with pytest.raises(ParameterError) as error:
            node_class(context=ros.context, parameter_overrides=overrides(**values))
        assert str(error.value).startswith(message), (values, str(error.value))


def test_descriptors_carry_description_and_range(ros):
    node = ros.add(FilterNode(context=ros.context))
    leaf = node.describe_parameter("voxel_leaf")
    assert "voxel grid leaf" in leaf.description and not leaf.read_only
    assert (leaf.floating_point_range[0].from_value, leaf.floating_point_range[0].to_value) == (0.0005, 1.0)
    crop = node.describe_parameter("crop_x")
    assert crop.additional_constraints == "each element from -100.0 to 100.0"


def test_an_unexpected_error_is_logged_and_the_node_goes_on(ros, scene, monkeypatch):
    from pr2_perception.nodes import cluster_node as cluster_module

    real, calls = cluster_module.cluster_objects, []

    def failing_once(cloud, params):
        calls.append(1)
        if len(calls) == 1:
            raise RuntimeError("simulated bug")
        return real(cloud, params)

    monkeypatch.setattr(cluster_module, "cluster_objects", failing_once)
    probe, _ = pipeline(ros, model_path="/nonexistent.skops")
    scene_msg = cloud_to_msg(scene.cloud)
    assert probe.send(probe.cloud_pub, scene_msg, 1,
                      lambda: probe.warnings("cluster_node", "RuntimeError: simulated bug"))
    assert probe.send(probe.cloud_pub, scene_msg, 2,
                      lambda: probe.frames("/pr2/detected_objects", 2))
    assert not probe.frames("/pr2/detected_objects", 1)
    assert len(probe.frames("/pr2/detected_objects", 2)[0].objects) == 3


def test_the_viewpoint_is_the_camera_frame_s_origin_on_tf_at_each_frame_s_stamp(ros, model_path):
    """camera_frame set: the camera's pose comes over a real /tf, interpolated at the clusters'
    stamp; a stamp tf does not cover falls back to the fixed viewpoint, with one warning."""
    from builtin_interfaces.msg import Time
    from geometry_msgs.msg import TransformStamped
    from std_msgs.msg import Header
    from tf2_msgs.msg import TFMessage

    classifier = ros.add(ClassifierNode(context=ros.context, parameter_overrides=overrides(
        model_path=str(model_path), camera_frame="head_camera", viewpoint=[0.0, 0.0, 2.0])))
    node = ros.add(Node("tf_publisher", context=ros.context))
    tf_pub = node.create_publisher(TFMessage, "/tf", qos.TF)
    probe = Probe(ros)
    transforms = []
    for second, z in ((5, 1.2), (6, 1.4)):
        t = TransformStamped(header=Header(frame_id="world", stamp=Time(sec=second)),
                             child_frame_id="head_camera")
        t.transform.translation.x, t.transform.translation.y, t.transform.translation.z = 0.5, -0.25, z
        t.transform.rotation.w = 1.0
        transforms.append(t)
    header = Header(frame_id="world", stamp=Time(sec=5, nanosec=500_000_000))
    assert ros.spin_until(lambda: tf_pub.get_subscription_count() > 0, 15)
    tf_pub.publish(TFMessage(transforms=transforms))

    def viewpoint(at):
        return classifier.with_viewpoint(classifier.params, at).viewpoint

    assert ros.spin_until(lambda: viewpoint(header) != [0.0, 0.0, 2.0], 10)
    assert np.allclose(viewpoint(header), [0.5, -0.25, 1.3])
    late = Header(frame_id="world", stamp=Time(sec=9))
    assert viewpoint(late) == [0.0, 0.0, 2.0]
    assert viewpoint(late) == [0.0, 0.0, 2.0]
    probe.ros.spin_until(lambda: probe.warnings("classifier_node", "head_camera"), 5)
    warned = probe.warnings("classifier_node", "head_camera")
    assert len(warned) == 1 and "fixed viewpoint [0.0, 0.0, 2.0]" in warned[0]
    # Set to '' at run time (ros2 param set): the fixed viewpoint, whatever tf says.
    assert classifier.set_parameters([Parameter("camera_frame", value="")])[0].successful
    assert viewpoint(header) == [0.0, 0.0, 2.0]


@pytest.fixture(scope="module")
def cut_view():
    """Scene 3 from a low Kinect-type camera (the ray caster): its clusters, their objects, and
    the camera. The view's side runs through the snacks box."""
    from pr2_sim.objects import load_catalogue
    from pr2_sim.raycast import RayCamera, RayLight, render
    from pr2_sim.scenes import load_scene
    from pr2_tools import render_check
    from pr2_tools.scene_check import owners

    position, pitch = render_check.MOUNTS["low"]
    camera = RayCamera(**render_check.CAMERAS["kinect"], position=position, pitch=pitch)
    frame = render(load_scene("test3"), load_catalogue(), camera, RayLight(), seed=0)
    params = PerceptionParams().with_viewpoint(camera.origin)
    objects, _, _ = filter_scene(frame.cloud, params, to_working=np.eye(4))
    clusters, _ = cluster_objects(objects, params)
    return clusters, owners(clusters, frame.cloud.xyz, frame.object_index, frame.names), camera


def test_with_the_camera_s_info_a_cluster_the_image_s_edge_cuts_is_a_partial_view(ros, cut_view):
    """camera_info_topic set: a camera driver's CameraInfo (best effort) and its optical frame on
    a real /tf tell the node where the image's edges lie. The snacks box the edge cuts is
    recognised then, and 'unknown' once the topic is set to '' at run time."""
    from geometry_msgs.msg import TransformStamped
    from rclpy.qos import ReliabilityPolicy
    from sensor_msgs.msg import CameraInfo
    from std_msgs.msg import Header
    from tf2_msgs.msg import TFMessage

    from pr2_perception.paths import resolve_data_path
    from pr2_perception.transforms import quaternion_from_matrix

    clusters, truth, camera = cut_view
    image = camera.image
    classifier = ros.add(ClassifierNode(context=ros.context, parameter_overrides=overrides(
        model_path=str(resolve_data_path(PerceptionParams().classifier.model_path)),
        viewpoint=[float(v) for v in camera.origin], camera_info_topic="/kinect/rgb/camera_info")))
    node = ros.add(Node("kinect_driver", context=ros.context))
    tf_pub = node.create_publisher(TFMessage, "/tf_static", qos.TF_STATIC_BROADCASTER)
    info_pub = node.create_publisher(CameraInfo, "/kinect/rgb/camera_info",
                                     qos.keep_last(1, reliability=ReliabilityPolicy.BEST_EFFORT))
    probe = Probe(ros)
    probe.wait_for_subscribers(probe.clusters_pub, classifier.objects_pub, tf_pub, info_pub)
    optical = TransformStamped(header=Header(frame_id="world"), child_frame_id="kinect_optical")
    translation, quaternion = quaternion_from_matrix(image.pose)
    t, q = optical.transform.translation, optical.transform.rotation
    t.x, t.y, t.z = (float(v) for v in translation)
    q.x, q.y, q.z, q.w = (float(v) for v in quaternion)
    tf_pub.publish(TFMessage(transforms=[optical]))
    info = CameraInfo(header=Header(frame_id="kinect_optical"), width=image.width, height=image.height,
                      k=[image.fx, 0.0, image.cx, 0.0, image.fy, image.cy, 0.0, 0.0, 1.0])
    header = Header(frame_id="world")

    def known():
        info_pub.publish(info)
        return classifier.camera_image(header) is not None

    assert ros.spin_until(known, 10)
    assert np.allclose(classifier.camera_image(header).pose, image.pose)
    array = DetectedObjectArray()
    for cluster in clusters:
        array.objects.append(DetectedObject(cloud=cloud_to_msg(cluster, frame_id="world")))

    def labels(second):
        assert probe.send(probe.clusters_pub, array, second,
                          lambda: probe.frames("/pr2/detected_objects", second))
        return [obj.label for obj in probe.frames("/pr2/detected_objects", second)[0].objects]

    assert truth == ["biscuits", "book", "soap", "eraser", "snacks", "sticky_notes", "soap2", "glue"]
    assert labels(1) == truth
    assert classifier.set_parameters([Parameter("camera_info_topic", value="")])[0].successful
    assert classifier.camera_image(header) is None
    assert labels(2) == [name if name != "snacks" else "unknown" for name in truth]
    # A topic nobody publishes on: once the grace after subscribing is over, a warning says so.
    assert classifier.set_parameters([Parameter("camera_info_topic", value="/kinect/camera_info")]
                                     )[0].successful
    assert classifier.camera_image(header) is None and not probe.warnings("classifier_node", "no CameraInfo")
    classifier.camera_info_since -= 10.0
    assert classifier.camera_image(header) is None
    assert ros.spin_until(lambda: probe.warnings("classifier_node", "no CameraInfo on /kinect/camera_info"), 5)
