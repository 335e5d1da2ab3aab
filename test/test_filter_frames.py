"""filter_node with clouds in other frames (tf, /camera/pose, camera_pose, refusals) and from
best-effort publishers, over real DDS. The simulator's camera-frame cloud and its /tf and
/tf_static give the same detections as its world-frame cloud."""
import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped
from rcl_interfaces.msg import Log
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import PointCloud2

from pr2_perception.frames import transform_cloud
from pr2_perception.nodes.cluster_node import ClusterNode
from pr2_perception.nodes.filter_node import FilterNode
from pr2_perception.pipeline import PerceptionParams, filter_scene
from pr2_perception.ros import qos
from pr2_perception.ros.pointcloud2 import cloud_to_msg, msg_to_cloud
from pr2_perception.transforms import invert
from pr2_perception_interfaces.msg import DetectedObjectArray
from pr2_sim.analytic import tabletop_scene
from pr2_sim.sim_node import TabletopSimNode
from rosutil import overrides

pytestmark = pytest.mark.dds

# An arbitrary camera pose in the world: 1.2 m up, looking down at 40 deg, turned 30 deg.
WORLD_FROM_CAMERA = np.eye(4)
WORLD_FROM_CAMERA[:3, :3] = Rotation.from_euler("zyx", [30, 40, 5], degrees=True).as_matrix()
WORLD_FROM_CAMERA[:3, 3] = (0.1, -0.2, 1.2)
POSE = list(WORLD_FROM_CAMERA[:3, 3]) + list(Rotation.from_matrix(WORLD_FROM_CAMERA[:3, :3]).as_quat())


@pytest.fixture(scope="module")
def scene():
    return tabletop_scene(1, width=512, height=288, seed=0)


@pytest.fixture(scope="module")
def world_objects(scene):
    """What the filter finds in the world-frame cloud (which needs no transform)."""
    return filter_scene(scene.cloud, PerceptionParams(), to_working=np.eye(4)).objects


class Probe:
    def __init__(self, ros):
        self.ros = ros
        self.node = ros.add(Node("probe", context=ros.context))
        self.objects = []
        self.node.create_subscription(PointCloud2, "/pr2/objects/points", self.objects.append,
                                      QoSProfile(depth=20))
        self.logs = []
        self.node.create_subscription(Log, "/rosout", self.logs.append, QoSProfile(
            depth=1000, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL))

    def frame(self, second):
        return [m for m in self.objects if m.header.stamp.sec == second]

    def warnings(self, text):
        return [log.msg for log in self.logs if log.name == "filter_node" and log.level >= Log.WARN
                and text in log.msg]

    def send(self, publisher, cloud, frame_id, second, until=None, timeout_s=10.0):
        msg = cloud_to_msg(cloud, frame_id=frame_id)
        msg.header.stamp.sec = second
        publisher.publish(msg)
        return self.ros.spin_until(until or (lambda: self.frame(second)), timeout_s)


def assert_same_objects(msg, expected, atol):
    found = msg_to_cloud(msg)
    assert msg.header.frame_id == "world"
    assert abs(len(found) - len(expected)) <= 0.01 * len(expected)
    np.testing.assert_allclose(found.centroid(), expected.centroid(), atol=atol)


def test_a_best_effort_publisher_started_after_the_node_is_received(ros, scene, world_objects):
    filter_node = ros.add(FilterNode(context=ros.context))
    probe = Probe(ros)
    # A camera driver's QoS (REP 2003 sensor data: best effort), started after the filter.
    best_effort = probe.node.create_publisher(PointCloud2, "/pr2/world/points", qos_profile_sensor_data)
    assert best_effort.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
    for second in range(1, 30):  # until the subscription has been made again and matched
        if probe.send(best_effort, scene.cloud, "world", second, timeout_s=1.0):
            break
    else:
        pytest.fail("the filter never received the best-effort publisher's clouds")
    assert_same_objects(probe.frame(second)[0], world_objects, atol=1e-6)
    # ... and a reliable publisher (the simulator's QoS) is still received.
    reliable = probe.node.create_publisher(PointCloud2, "/pr2/world/points", qos.CLOUD)
    assert probe.ros.spin_until(lambda: reliable.get_subscription_count() > 0)
    assert probe.send(reliable, scene.cloud, "world", 100)
    assert filter_node.cloud_sub.subscription.topic_name == "/pr2/world/points"


def test_clouds_in_other_frames_via_camera_pose_topic_and_parameter(ros, scene, world_objects):
    filter_node = ros.add(FilterNode(context=ros.context, parameter_overrides=overrides(auto_level=False)))
    probe = Probe(ros)
    clouds = probe.node.create_publisher(PointCloud2, "/pr2/world/points", qos.CLOUD)
    assert ros.spin_until(lambda: clouds.get_subscription_count() > 0)
    in_camera = transform_cloud(scene.cloud, invert(WORLD_FROM_CAMERA))

    # No transform known and auto_level off: one warning naming what to change, empty outputs.
    for second in (1, 2):
        assert probe.send(clouds, in_camera, "kinect_rgb", second)
        assert len(probe.frame(second)[0].data) == 0 and probe.frame(second)[0].header.frame_id == "world"
    assert ros.spin_until(lambda: probe.warnings("kinect_rgb"))
    ros.spin_for(0.3)
    (warning,) = probe.warnings("kinect_rgb")  # throttled: two frames, one warning
    for hint in ("working frame 'world'", "frame 'kinect_rgb' is not in the transform tree",
                 "/tf_static", "camera_pose", "working_frame", "auto_level"):
        assert hint in warning, hint

    # The camera_pose parameter.
    assert filter_node.set_parameters([Parameter("camera_pose", value=POSE)])[0].successful
    assert probe.send(clouds, in_camera, "kinect_rgb", 3)
    assert_same_objects(probe.frame(3)[0], world_objects, atol=0.005)
    assert filter_node.frame_source == "the camera_pose parameter"
    refused = filter_node.set_parameters([Parameter("camera_pose", value=[0.0, 0.0, 1.0])])[0]
    assert not refused.successful and "camera_pose" in refused.reason and "7 numbers" in refused.reason

    # The latched /camera/pose (the simulator's) is preferred to the parameter.
    pose_pub = probe.node.create_publisher(PoseStamped, "/camera/pose", qos.LATCHED)
    pose = PoseStamped()
    pose.header.frame_id = "world"
    p, q = pose.pose.position, pose.pose.orientation
    p.x, p.y, p.z, q.x, q.y, q.z, q.w = POSE
    pose_pub.publish(pose)
    assert ros.spin_until(lambda: filter_node.camera_pose is not None)
    assert probe.send(clouds, in_camera, "kinect_rgb", 4)
    assert_same_objects(probe.frame(4)[0], world_objects, atol=0.005)
    assert filter_node.frame_source == "/camera/pose"


def cluster_centroids(msg):
    return np.array(sorted((o.centroid.x, o.centroid.y, o.centroid.z) for o in msg.objects))


def test_the_simulators_camera_frame_cloud_and_tf_give_the_world_frame_detections(ros):
    sim = ros.add(TabletopSimNode(context=ros.context, parameter_overrides=overrides(
        scene="test1", width=640, height=360, shadows=False, rate=5.0, noise=False,
        publish_image=False)))
    filter_node = ros.add(FilterNode(context=ros.context))
    ros.add(ClusterNode(context=ros.context))
    probe = ros.add(Node("probe", context=ros.context))
    clouds, clusters = [], []
    probe.create_subscription(PointCloud2, "/pr2/world/points", clouds.append, qos.CLOUD)
    probe.create_subscription(DetectedObjectArray, "/pr2/clusters", clusters.append, QoSProfile(depth=20))

    def clusters_of(frame_id):
        stamps = {m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
                  for m in clouds if m.header.frame_id == frame_id}
        return [m for m in clusters if m.header.stamp.sec * 10**9 + m.header.stamp.nanosec in stamps]

    assert ros.spin_until(lambda: clusters_of("world"), timeout_s=60)
    world = cluster_centroids(clusters_of("world")[0])
    assert len(world) == 3 and filter_node.frame_source.startswith("none needed")

    assert sim.set_parameters([Parameter("cloud_frame", value="camera")])[0].successful
    assert ros.spin_until(lambda: clusters_of("camera_rgb_optical_frame"), timeout_s=60)
    camera_cloud = next(m for m in clouds if m.header.frame_id == "camera_rgb_optical_frame")
    # The cloud really is in the optical frame: everything lies in front of the camera (z > 0).
    assert np.all(msg_to_cloud(camera_cloud).xyz[:, 2] > 0)
    assert filter_node.frame_source == "tf (/tf, /tf_static)"
    from_camera = clusters_of("camera_rgb_optical_frame")[0]
    assert from_camera.header.frame_id == "world"
    np.testing.assert_allclose(cluster_centroids(from_camera), world, atol=0.005)
    refused = sim.set_parameters([Parameter("cloud_frame", value="head")])[0]
    assert not refused.successful and "cloud_frame must be one of ['camera', 'world']" in refused.reason


def test_the_tf_listener_thread_ends_quietly_when_ctrl_c_shuts_the_context_mid_wait():
    """Ctrl-C shuts the context down from the signal handler; if that lands between the
    listener's check and the executor's wait, rclpy raises "context is not valid". The
    thread must take that as the shutdown it is, not print a traceback."""
    import threading

    import rclpy
    from rclpy._rclpy_pybind11 import RCLError

    from pr2_perception.ros.tf_listener import TransformListener
    from pr2_perception.transforms import TransformBuffer

    context = rclpy.Context()
    rclpy.init(context=context)
    node = Node("tf_shutdown_probe", context=context)
    uncaught = []
    hook, threading.excepthook = threading.excepthook, lambda args: uncaught.append(args.exc_value)
    try:
        listener = TransformListener(node, TransformBuffer())

        def shut_down_then_wait(timeout_sec=None):
            rclpy.shutdown(context=context)
            raise RCLError("failed to create wait set: the given context is not valid")

        listener._executor.spin_once = shut_down_then_wait
        listener._thread.join(timeout=5.0)
        assert not listener._thread.is_alive()
    finally:
        threading.excepthook = hook
        if context.ok():
            rclpy.shutdown(context=context)
    assert uncaught == []
