"""cluster_node: object points -> one cluster per object (no labels yet).

/pr2/objects/points -> Euclidean clustering ->
  /pr2/clusters (DetectedObjectArray, empty labels), /pr2/clusters/points (one colour
  per cluster, for viewing), /pr2/cluster/timing (StageTimes)
"""
from __future__ import annotations

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import PointCloud2

from pr2_perception import qos
from pr2_perception.cloud import Cloud
from pr2_perception.nodes.common import (
    StageClock, ThrottledWarning, declare_core_parameters, spin_node, validate_updates_with,
)
from pr2_perception.pipeline import cluster_objects
from pr2_perception.pointcloud2 import cloud_to_msg, msg_to_cloud
from pr2_perception_interfaces.msg import DetectedObject, DetectedObjectArray, StageTimes

# Distinct colours for viewing clusters, cycled.
CLUSTER_COLOURS = np.array([
    (230, 25, 75), (60, 180, 75), (255, 225, 25), (0, 130, 200), (245, 130, 48),
    (145, 30, 180), (70, 240, 240), (240, 50, 230), (210, 245, 60), (250, 190, 212),
], np.uint8)


def colour_by_cluster(clusters) -> Cloud:
    """All clusters in one cloud, each painted one colour."""
    if not clusters:
        return Cloud.empty()
    xyz = np.concatenate([c.xyz for c in clusters])
    index = np.repeat(np.arange(len(clusters)), [len(c) for c in clusters])
    return Cloud(xyz, CLUSTER_COLOURS[index % len(CLUSTER_COLOURS)])


class ClusterNode(Node):
    def __init__(self, **kwargs):
        super().__init__("cluster_node", **kwargs)
        specs, build, self.params = declare_core_parameters(self, "cluster_node")
        validate_updates_with(self, specs, build, self.set_params)
        self.warn = ThrottledWarning(self)
        self.clusters_pub = self.create_publisher(DetectedObjectArray, "/pr2/clusters", qos.CLOUD)
        self.points_pub = self.create_publisher(PointCloud2, "/pr2/clusters/points", qos.CLOUD)
        self.timing_pub = self.create_publisher(StageTimes, "/pr2/cluster/timing", qos.DETECTIONS)
        self.create_subscription(PointCloud2, "/pr2/objects/points", self.on_cloud, qos.CLOUD)

    def set_params(self, params) -> None:
        self.params = params

    def on_cloud(self, msg: PointCloud2) -> None:
        clock = StageClock()
        try:
            with clock("decode"):
                cloud = msg_to_cloud(msg)
        except ValueError as error:
            self.warn("malformed", f"dropping a malformed cloud on /pr2/objects/points: {error}")
            return
        clusters, core_times = cluster_objects(cloud, self.params)
        clock.add({name: seconds * 1000.0 for name, seconds in core_times.items()})
        if not clusters:
            self.warn("none", f"no clusters in {len(cloud)} object points (is anything on the table?)")
        stamp, frame = msg.header.stamp, msg.header.frame_id
        with clock("encode"):
            array = DetectedObjectArray(header=msg.header)
            for cluster in clusters:
                obj = DetectedObject(cloud=cloud_to_msg(cluster, frame_id=frame, stamp=stamp))
                obj.centroid.x, obj.centroid.y, obj.centroid.z = (float(v) for v in cluster.xyz.mean(axis=0))
                array.objects.append(obj)
            points = cloud_to_msg(colour_by_cluster(clusters), frame_id=frame, stamp=stamp)
        with clock("publish"):
            self.clusters_pub.publish(array)
            self.points_pub.publish(points)
        self.timing_pub.publish(clock.message(msg.header, self.get_name(), len(cloud), len(clusters)))
        self.get_logger().debug(f"{len(clusters)} clusters in {clock.summary()}")


def main(args=None) -> int:
    return spin_node(ClusterNode, args)
