"""tabletop_sim as a node: clouds, ground truth, camera model and the pick-place service."""
import numpy as np
import pytest
from rclpy.node import Node
from sensor_msgs.msg import CameraInfo, Image, PointCloud2

from pr2_perception.ros import qos
from pr2_perception.ros.pointcloud2 import arrays_to_msg, msg_to_cloud
from pr2_perception_interfaces.msg import DetectedObjectArray, PickReport
from pr2_perception_interfaces.srv import PickPlace
from pr2_pick_place.nodes.mover_node import pick_result_from_msg
from pr2_pick_place.results import PickReason, PickResult
from pr2_sim.sim_node import TabletopSimNode, pick_report_msg
from rosutil import overrides

pytestmark = pytest.mark.dds


def latest(store):
    return store[-1] if store else None


def test_sim_node_publishes_and_picks(ros):
    ros.add(TabletopSimNode(context=ros.context, parameter_overrides=overrides(
        scene="test1", width=256, height=144, shadows=False, rate=10.0)))
    probe = ros.add(Node("probe", context=ros.context))
    clouds, images, infos, truths, reports = [], [], [], [], []
    probe.create_subscription(PickReport, "/pr2/sim/pick_report", reports.append, qos.DETECTIONS)
    probe.create_subscription(PointCloud2, "/pr2/world/points", clouds.append, qos.CLOUD)
    probe.create_subscription(Image, "/camera/rgb/image_raw", images.append, qos.CLOUD)
    probe.create_subscription(CameraInfo, "/camera/rgb/camera_info", infos.append, qos.LATCHED)
    probe.create_subscription(DetectedObjectArray, "/pr2/sim/ground_truth", truths.append, qos.LATCHED)
    assert ros.spin_until(lambda: clouds and images and infos and truths, timeout_s=20)

    cloud = msg_to_cloud(clouds[-1])
    assert clouds[-1].header.frame_id == "world"
    assert len(cloud) > 10_000
    # Points on the front table top exist at the reference height.
    on_table = (np.abs(cloud.xyz[:, 2] - 0.61) < 0.005) & (np.abs(cloud.xyz[:, 0] - 0.6) < 0.2)
    assert on_table.sum() > 500
    assert (images[-1].width, images[-1].height, images[-1].encoding) == (256, 144, "rgb8")
    assert infos[-1].k[0] == pytest.approx(128 / np.tan(0.75), rel=1e-3)  # fx from the 1.5 rad horizontal FOV

    truth = {o.label: o for o in truths[-1].objects}
    assert sorted(truth) == ["biscuits", "soap", "soap2"]
    assert truth["soap"].centroid.x == pytest.approx(0.56, abs=0.05)
    # While nothing moves the objects' messages are reused: restamped with every frame,
    # the same points.
    assert ros.spin_until(lambda: len(truths) >= 3, timeout_s=20)
    first, last = truths[-3], truths[-1]
    assert first.header.stamp != last.header.stamp
    for array in (first, last):
        assert all(o.cloud.header.stamp == array.header.stamp for o in array.objects)
    assert [bytes(o.cloud.data) for o in first.objects] == [bytes(o.cloud.data) for o in last.objects]

    client = probe.create_client(PickPlace, "/pick_place_routine")
    assert client.wait_for_service(timeout_sec=5)

    def call(name, arm, position):
        request = PickPlace.Request()
        request.test_scene_num.data = 1
        request.object_name.data, request.arm_name.data = name, arm
        request.pick_pose.position.x, request.pick_pose.position.y, request.pick_pose.position.z = position
        request.place_pose.position.y = 0.71 if arm == "left" else -0.71
        future = client.call_async(request)
        assert ros.spin_until(future.done, timeout_s=60)
        return future.result().success

    soap = truth["soap"].centroid
    assert call("banana", "right", (0.5, 0.0, 0.7)) is False
    assert call("soap", "middle", (soap.x, soap.y, soap.z)) is False
    assert call("soap", "right", (soap.x, soap.y, soap.z)) is True
    # Each answer's why beside it, on pr2/sim/pick_report.
    assert ros.spin_until(lambda: len(reports) == 3, timeout_s=10)
    assert [(r.object_name, r.arm_name, r.success, r.reason) for r in reports] == [
        ("banana", "right", False, PickReport.UNKNOWN_OBJECT), ("soap", "middle", False, PickReport.UNKNOWN_ARM),
        ("soap", "right", True, PickReport.PLACED)]
    assert reports[0].message.startswith("unknown object 'banana'; objects in scene test1: ")
    assert reports[2].message == "soap placed in the right (green) dropbox by the right arm"
    assert reports[2].header.stamp.sec > 0
    truths.clear()
    assert ros.spin_until(lambda: truths and "soap" not in {o.label for o in truths[-1].objects}, timeout_s=10)
    assert sorted(o.label for o in truths[-1].objects) == ["biscuits", "soap2"]


def _voxel_centres(xyz, voxel=0.01):
    return (np.unique(np.floor(np.asarray(xyz) / voxel), axis=0) + 0.5) * voxel


def test_a_pick_waits_for_the_map_answering_the_latest_exclusion(ros):
    # On another host the map answering an exclusion (stamped with the exclusion's stamp)
    # can arrive after the pick request the mover sent once it saw that map on its own host.
    # Picks run as fast as physics goes (the first in about 1.3 s on the 2-core Xeon, warm-up
    # included), so one that did not wait would have answered within the 2 s below.
    ros.add(TabletopSimNode(context=ros.context, parameter_overrides=overrides(
        scene="test1", width=256, height=144, shadows=False, rate=10.0, pick_real_time_factor=0.0)))
    probe = ros.add(Node("probe", context=ros.context))
    maps = probe.create_publisher(PointCloud2, "/pr2/collision_map/points", qos.LATCHED)
    exclusions = probe.create_publisher(PointCloud2, "/pr2/collision_map/exclude", 10)
    truths = []
    probe.create_subscription(DetectedObjectArray, "/pr2/sim/ground_truth", truths.append, qos.LATCHED)
    assert ros.spin_until(lambda: truths, timeout_s=20)
    objects = {o.label: o for o in truths[-1].objects}
    client = probe.create_client(PickPlace, "/pick_place_routine")
    assert client.wait_for_service(timeout_sec=5)
    xs, ys = np.meshgrid(np.arange(0.40, 0.80, 0.01), np.arange(-0.30, 0.30, 0.01))
    table = _voxel_centres(np.stack([xs.ravel(), ys.ravel(), np.full(xs.size, 0.6099)], axis=1))
    soap_cloud = msg_to_cloud(objects["soap"].cloud).xyz

    def cloud_msg(xyz, stamp):
        return arrays_to_msg(np.asarray(xyz, np.float32), frame_id="world", stamp=stamp, colour_field=None)

    def request(name):
        centroid = objects[name].centroid
        message = PickPlace.Request()
        message.test_scene_num.data = 1
        message.object_name.data, message.arm_name.data = name, "right"
        message.pick_pose.position.x, message.pick_pose.position.y = centroid.x, centroid.y
        message.pick_pose.position.z = centroid.z
        message.place_pose.position.y = -0.71
        return client.call_async(message)

    # The soap excluded, then a map still holding it (published just before the answer, as
    # collision_map_node does when the map changed), and the request.
    excluded = probe.get_clock().now()
    exclusions.publish(cloud_msg(soap_cloud, excluded.to_msg()))
    maps.publish(cloud_msg(np.concatenate([table, _voxel_centres(soap_cloud)]), probe.get_clock().now().to_msg()))
    answer = request("soap")
    ros.spin_for(2.0)  # within EXCLUSION_MAP_WAIT_S
    assert not answer.done(), "the pick must wait for the map answering the exclusion"
    maps.publish(cloud_msg(table, excluded.to_msg()))  # the answer: the table, the soap gone
    assert ros.spin_until(answer.done, timeout_s=30)
    assert answer.result().success is True
    # An exclusion nobody answers: the request waits its bound, then plans on the last map,
    # which shows nothing at soap2's place.
    exclusions.publish(cloud_msg(msg_to_cloud(objects["soap2"].cloud).xyz, probe.get_clock().now().to_msg()))
    ros.spin_for(0.5)
    unanswered = request("soap2")
    assert ros.spin_until(unanswered.done, timeout_s=30)
    assert unanswered.result().success is False


def test_reset_service_puts_the_objects_back_and_is_refused_during_a_pick(ros):
    from rclpy.parameter import Parameter
    from std_srvs.srv import Trigger

    sim_node = ros.add(TabletopSimNode(context=ros.context, parameter_overrides=overrides(
        scene="test1", width=256, height=144, shadows=False, rate=10.0)))
    sim = sim_node.sim
    probe = ros.add(Node("probe", context=ros.context))
    picker = probe.create_client(PickPlace, "/pick_place_routine")
    resetter = probe.create_client(Trigger, "/tabletop_sim/reset")
    truths = []
    probe.create_subscription(DetectedObjectArray, "/pr2/sim/ground_truth", truths.append, qos.LATCHED)
    assert picker.wait_for_service(timeout_sec=5) and resetter.wait_for_service(timeout_sec=5)

    def pick(name, arm):
        request = PickPlace.Request()
        request.object_name.data, request.arm_name.data = name, arm
        request.pick_pose.position.x, request.pick_pose.position.y, request.pick_pose.position.z = \
            sim.object_centre(name)
        request.place_pose.position.y = 0.71 if arm == "left" else -0.71
        return picker.call_async(request)

    def reset():
        future = resetter.call_async(Trigger.Request())
        assert ros.spin_until(future.done, timeout_s=10)
        return future.result()

    placed = pick("soap", "right")
    assert ros.spin_until(placed.done, timeout_s=60) and placed.result().success
    assert not sim.is_on_table("soap")

    # At 4x real time the next pick runs about 3 s: a reset meanwhile is refused.
    sim_node.set_parameters([Parameter("pick_real_time_factor", value=4.0)])
    running = pick("biscuits", "left")
    assert ros.spin_until(sim.pick_lock.locked, timeout_s=10)
    refused = reset()
    assert not refused.success and refused.message.startswith("refused: a pick-place is running")
    assert sim.dropbox_containing("soap") is not None
    assert ros.spin_until(running.done, timeout_s=60) and running.result().success

    done = reset()
    assert done.success and done.message == "scene test1 reset: 3 objects at their scene poses, the arms home"
    for name in sim.object_names:
        assert np.linalg.norm(sim.object_position(name) - sim.scene.object(name).position) < 0.001, name
        assert sim.is_on_table(name)
    truths.clear()
    assert ros.spin_until(lambda: truths and len(truths[-1].objects) == 3, timeout_s=10)
    assert sorted(o.label for o in truths[-1].objects) == ["biscuits", "soap", "soap2"]


def test_the_pick_report_constants_are_the_pick_reasons():
    constants = {name: getattr(PickReport, name) for name in dir(PickReport)
                 if name.isupper() and name != "SLOT_TYPES"}
    assert constants == {reason.name: reason.value for reason in PickReason}


def test_a_pick_report_carries_a_pick_result_there_and_back():
    result = PickResult(PickReason.GRASP_FAILED, "grasp failed: the left gripper closed without holding soap",
                        (("l_gripper_l_finger_tip_link", "obj_book"), ("l_gripper_palm_link", "table")))
    msg = pick_report_msg("soap", "left", result, stamp=PickReport().header.stamp)
    assert (msg.object_name, msg.arm_name, msg.success, msg.reason) == ("soap", "left", False, 14)
    assert list(msg.touched_other_bodies) == ["obj_book", "table"]
    assert pick_result_from_msg(msg) == result
    msg.touched_other_bodies = ["obj_book"]
    with pytest.raises(ValueError, match="2 touched arm bodies but 1 other bodies"):
        pick_result_from_msg(msg)
    with pytest.raises(ValueError, match="is not a valid PickReason"):
        pick_result_from_msg(PickReport(reason=200))
    with pytest.raises(ValueError, match="success is True with reason GRASP_FAILED"):
        pick_result_from_msg(PickReport(reason=PickReport.GRASP_FAILED, success=True))


def test_unknown_scene_is_a_clear_error(ros):
    with pytest.raises(ValueError, match="unknown scene 'kitchen'.*test1"):
        TabletopSimNode(context=ros.context, parameter_overrides=overrides(scene="kitchen"))


def test_a_bad_start_up_value_is_refused_naming_it(ros):
    from pr2_perception.ros.params import ParameterError

    with pytest.raises(ParameterError, match="tabletop_sim: parameter width = 8 is not allowed: "
                                             "it must be an integer from 16 to 4096"):
        TabletopSimNode(context=ros.context, parameter_overrides=overrides(width=8))


def test_head_pan_parameter_turns_the_published_camera(ros):
    from geometry_msgs.msg import PoseStamped
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient
    from scipy.spatial.transform import Rotation

    ros.add(TabletopSimNode(context=ros.context, parameter_overrides=overrides(
        scene="challenge", width=256, height=144, shadows=False, rate=10.0, noise=False)))
    probe = ros.add(Node("probe", context=ros.context))
    poses, clouds, truths = [], [], []
    probe.create_subscription(PoseStamped, "/camera/pose", poses.append, qos.LATCHED)
    probe.create_subscription(PointCloud2, "/pr2/world/points", clouds.append, qos.CLOUD)
    probe.create_subscription(DetectedObjectArray, "/pr2/sim/ground_truth", truths.append, qos.LATCHED)

    def optical_axis_yaw(pose):
        q = pose.pose.orientation
        axis = Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix()[:, 2]
        return np.arctan2(axis[1], axis[0])

    assert ros.spin_until(lambda: poses and clouds and truths, timeout_s=20)
    assert optical_axis_yaw(poses[-1]) == pytest.approx(0.0, abs=1e-3)
    assert {o.label for o in truths[-1].objects} == set()  # every object is beside the robot

    # What `ros2 param set /tabletop_sim head_pan 1.57` does.
    client = AsyncParameterClient(probe, "tabletop_sim")
    assert client.wait_for_services(timeout_sec=5)
    future = client.set_parameters([Parameter("head_pan", value=1.57)])
    assert ros.spin_until(future.done, timeout_s=10)
    assert future.result().results[0].successful

    # Frames captured just before the change can still be on their way (their stamps are
    # their publication times): find the first turned frame, then its cloud and ground truth.
    def turned():
        return [p for p in poses if optical_axis_yaw(p) == pytest.approx(1.57, abs=1e-3)]

    assert ros.spin_until(turned, timeout_s=20)
    pose = turned()[0]

    def same_frame(store):
        return [m for m in store if m.header.stamp == pose.header.stamp]

    assert ros.spin_until(lambda: same_frame(clouds) and same_frame(truths), timeout_s=20)
    assert pose.pose.position.y == pytest.approx(0.082, abs=0.005)  # the camera swings round the pan axis
    # The world-frame cloud now holds the left wing's upper step (world y 0.75..1.25 at z 0.825).
    cloud = msg_to_cloud(same_frame(clouds)[0])
    wing = (cloud.xyz[:, 1] > 0.8) & (np.abs(cloud.xyz[:, 2] - 0.825) < 0.005)
    assert wing.sum() > 500
    labels = {o.label for o in same_frame(truths)[0].objects}
    assert {"biscuits", "eraser", "glue"} <= labels <= {"biscuits", "book", "eraser", "glue"}

    future = client.set_parameters([Parameter("head_pan", value=3.5)])  # beyond the joint
    assert ros.spin_until(future.done, timeout_s=10)
    assert not future.result().results[0].successful


def test_objects_dirs_parameter_adds_a_users_objects(ros, tmp_path):
    from catalogue_fixtures import make_mesh_catalogue

    make_mesh_catalogue(tmp_path)
    node = ros.add(TabletopSimNode(context=ros.context, parameter_overrides=overrides(
        scene="random", n_objects=10, seed=1, objects_dirs=[str(tmp_path)], width=64, height=36,
        shadows=False, rate=1.0)))
    assert list(node.get_parameter("objects_dirs").value) == [str(tmp_path)]
    assert "dice" in node.sim.object_names and len(node.sim.object_names) == 10
    assert node.sim.catalogue["dice"].folder == (tmp_path / "dice").resolve()


def test_without_objects_dirs_the_package_catalogue_is_used(ros):
    node = ros.add(TabletopSimNode(context=ros.context, parameter_overrides=overrides(
        scene="test1", width=64, height=36, shadows=False, rate=1.0)))
    assert node.settings["objects_dirs"] == []
    assert "dice" not in node.sim.catalogue and "soap" in node.sim.catalogue
    # Read-only: the catalogue is fixed once the world is built.
    from rclpy.parameter import Parameter

    refused = node.set_parameters([Parameter("objects_dirs", value=["/tmp"])])[0]
    assert not refused.successful and "read-only" in refused.reason


def test_without_a_cloud_subscriber_no_haze_is_made_and_a_new_one_gets_clouds(ros):
    sim_node = ros.add(TabletopSimNode(context=ros.context, parameter_overrides=overrides(
        scene="test1", width=128, height=72, shadows=False, rate=10.0)))
    probe = ros.add(Node("probe", context=ros.context))
    truths, clouds = [], []
    probe.create_subscription(DetectedObjectArray, "/pr2/sim/ground_truth", truths.append, qos.LATCHED)
    assert ros.spin_until(lambda: len(truths) >= 2 and sim_node.frames >= 2, timeout_s=20)
    # Frames went out (the ground truth) but nobody took the cloud: its haze, a voxel copy
    # of the camera points, was never made.
    assert sim_node.sim._drawing.view is not None and sim_node.sim._drawing.view._haze_voxels is None
    probe.create_subscription(PointCloud2, "/pr2/world/points", clouds.append, qos.CLOUD)
    assert ros.spin_until(lambda: clouds, timeout_s=20)
    camera_points = len(sim_node.sim._drawing.view.cloud)
    assert len(msg_to_cloud(clouds[-1])) > camera_points  # the camera points and their haze
