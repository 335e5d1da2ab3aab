"""What the perception node tests share: a probe node, the three-node pipeline in an
executor, and a tiny model of scene 1's objects (imported by test modules, never a test)."""
from collections import defaultdict

import numpy as np
from rcl_interfaces.msg import Log
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import PointCloud2
from vision_msgs.msg import Detection3DArray
from visualization_msgs.msg import MarkerArray

from pr2_perception.classifier import fit_classifier, save_model
from pr2_perception.filters import voxel_downsample
from pr2_perception.nodes.classifier_node import ClassifierNode
from pr2_perception.nodes.cluster_node import ClusterNode
from pr2_perception.nodes.filter_node import FilterNode
from pr2_perception.pipeline import PerceptionParams, featurise
from pr2_perception.ros import qos
from pr2_perception_interfaces.msg import DetectedObjectArray, StageTimes
from pr2_sim.analytic import object_box, render
from rosutil import overrides

WIDTH, HEIGHT = 512, 288


def write_tiny_model(path):
    """A tiny model of scene 1's objects: single renders at six yaws, features as the pipeline."""
    params = PerceptionParams()
    features, labels = [], []
    for i, name in enumerate(("biscuits", "soap", "soap2")):
        for yaw in np.linspace(0, 2 * np.pi, 6, endpoint=False):
            cloud, _ = render([object_box(name, (0.55, 0.0, 0.61, yaw), 0)], WIDTH, HEIGHT,
                              floor=False, seed=i)
            cloud = voxel_downsample(cloud.select(cloud.xyz[:, 2] > 0.62), params.filter.voxel_leaf)
            features.append(featurise(cloud, params.classifier.feature_config))
            labels.append(name)
    save_model(path, fit_classifier(features, labels, params.classifier.feature_config))
    return path


def stamped(msg, second: int):
    msg.header.frame_id = "world"
    msg.header.stamp.sec, msg.header.stamp.nanosec = second, 0
    return msg


class Probe:
    """A test node: publishes clouds (or clusters) and records every output and log line."""

    OUTPUTS = {"/pr2/objects/points": PointCloud2, "/pr2/clusters": DetectedObjectArray,
               "/pr2/detected_objects": DetectedObjectArray, "/pr2/object_markers": MarkerArray,
               "/pr2/detections_3d": Detection3DArray,
               "/pr2/filter/timing": StageTimes, "/pr2/cluster/timing": StageTimes,
               "/pr2/classifier/timing": StageTimes}

    def __init__(self, ros):
        self.ros = ros
        self.node = ros.add(Node("probe", context=ros.context))
        self.cloud_pub = self.node.create_publisher(PointCloud2, "/pr2/world/points", qos.CLOUD)
        self.objects_pub = self.node.create_publisher(PointCloud2, "/pr2/objects/points", qos.CLOUD)
        self.clusters_pub = self.node.create_publisher(DetectedObjectArray, "/pr2/clusters", qos.CLOUD)
        self.got = defaultdict(list)
        for topic, kind in self.OUTPUTS.items():
            profile = qos.DETECTIONS if kind in (StageTimes, MarkerArray, Detection3DArray) else qos.CLOUD
            self.node.create_subscription(kind, topic, lambda m, t=topic: self.got[t].append(m),
                                          QoSProfile(depth=50, reliability=profile.reliability))
        self.logs = []
        # Transient local, as /rosout is published: lines logged before the probe existed
        # (a node's start-up) arrive too.
        self.node.create_subscription(Log, "/rosout", self.logs.append, QoSProfile(
            depth=1000, reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL))

    def frames(self, topic, second):
        def stamp(m):  # a MarkerArray has no header; its markers have
            return (m.markers[0] if isinstance(m, MarkerArray) else m).header.stamp.sec
        return [m for m in self.got[topic] if stamp(m) == second]

    def warnings(self, node_name, text=""):
        return [log.msg for log in self.logs
                if log.name == node_name and log.level >= Log.WARN and text in log.msg]

    def wait_for_subscribers(self, *publishers, timeout_s=15.0):
        assert self.ros.spin_until(
            lambda: all(p.get_subscription_count() > 0 for p in publishers), timeout_s)

    def send(self, publisher, msg, second, until, timeout_s=10.0):
        """Publish `msg` stamped `second` and spin until `until()`."""
        publisher.publish(stamped(msg, second))
        return self.ros.spin_until(until, timeout_s)


def pipeline(ros, **classifier_params):
    nodes = (ros.add(FilterNode(context=ros.context)), ros.add(ClusterNode(context=ros.context)),
             ros.add(ClassifierNode(context=ros.context,
                                    parameter_overrides=overrides(**classifier_params))))
    probe = Probe(ros)
    filter_node, cluster_node, classifier = nodes
    # The viewers' topics too: the classifier builds them only while someone listens.
    probe.wait_for_subscribers(probe.cloud_pub, filter_node.objects_pub, cluster_node.clusters_pub,
                               classifier.objects_pub, classifier.detections_pub,
                               classifier.markers_pub)
    return probe, nodes


def result(detections):
    return [(obj.label, np.array([obj.centroid.x, obj.centroid.y, obj.centroid.z]))
            for obj in detections.objects]
