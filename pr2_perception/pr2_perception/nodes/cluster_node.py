"""cluster_node: object points -> one cluster per object (no labels yet).

pr2/objects/points -> Euclidean clustering ->
  pr2/clusters (DetectedObjectArray, empty labels), pr2/clusters/points (one colour
  per cluster, for viewing), pr2/cluster/timing (StageTimes)
Names are relative (they resolve under the node's namespace); status on /diagnostics.

A malformed or colourless input cloud is dropped with a warning; no clusters
(an empty table) give a warning and an empty pr2/clusters, so the
classifier and the mover see that the table is empty.
"""
from __future__ import annotations

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import PointCloud2

from pr2_perception.ros import intra_process, qos
from pr2_perception.cloud import Cloud
from pr2_perception.ros.diagnostics import NodeDiagnostics, StageClock, ThrottledWarning, guarded
from pr2_perception.ros.params import declare_pipeline_parameters
from pr2_perception.ros.process import spin_node
from pr2_perception.pipeline import cluster_objects, warm_up
from pr2_perception.ros.pointcloud2 import cloud_to_msg, has_colour, msg_to_cloud
from pr2_perception_interfaces.msg import DetectedObject, DetectedObjectArray, StageTimes

# Distinct colours for viewing clusters, cycled.
CLUSTER_COLOURS = np.array([
    (230, 25, 75), (60, 180, 75), (255, 225, 25), (0, 130, 200), (245, 130, 48),
    (145, 30, 180), (70, 240, 240), (240, 50, 230), (210, 245, 60), (250, 190, 212),
], np.uint8)
INPUT_TOPIC = "pr2/objects/points"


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
        self.params = declare_pipeline_parameters(self, "cluster_node", self.set_params)
        warm_up()
        self.diagnostics = NodeDiagnostics(self, "clustering", input_topic=INPUT_TOPIC)
        self.warn = ThrottledWarning(self, report=self.diagnostics.problem)
        # Through the in-process hand-off (ros/intra_process.py): in a container the objects
        # cloud comes from filter_node decoded, and the clusters go to classifier_node with
        # their clouds decoded too.
        self.clusters_pub = intra_process.Publisher(self, DetectedObjectArray, "pr2/clusters", qos.CLOUD)
        self.points_pub = intra_process.Publisher(self, PointCloud2, "pr2/clusters/points", qos.CLOUD)
        self.timing_pub = self.create_publisher(StageTimes, "pr2/cluster/timing", qos.DETECTIONS)
        # Messages name topics as resolved (under the namespace, after remapping).
        self.input_topic = intra_process.Subscription(self, PointCloud2, INPUT_TOPIC, self.on_cloud,
                                                      qos.CLOUD, on_payload=self.on_objects).topic_name

    def destroy_node(self):
        intra_process.release(self)
        return super().destroy_node()

    def set_params(self, params) -> None:
        self.params = params

    @guarded(INPUT_TOPIC)
    def on_objects(self, frame: intra_process.CloudFrame) -> None:
        """The filter's objects handed over in this process: already decoded."""
        self.cluster(frame.cloud, frame.header, StageClock())

    @guarded(INPUT_TOPIC)
    def on_cloud(self, msg: PointCloud2) -> None:
        clock = StageClock()
        if not has_colour(msg):
            self.warn("colour", f"dropping a cloud without colour on {self.input_topic}: objects are "
                                f"recognised by colour", dropped=True)
            self.diagnostics.frame()
            return
        try:
            with clock("decode"):
                cloud = msg_to_cloud(msg)
        except ValueError as error:
            self.warn("malformed", f"dropping a malformed cloud on {self.input_topic}: {error}",
                      dropped=True)
            self.diagnostics.frame()
            return
        self.cluster(cloud, msg.header, clock)

    def cluster(self, cloud: Cloud, header, clock: StageClock) -> None:
        params = self.params
        clusters, core_times = cluster_objects(cloud, params)
        clock.add({name: seconds * 1000.0 for name, seconds in core_times.items()})
        if not clusters:
            self.warn("none", f"no clusters of {params.cluster_min_size}..{params.cluster_max_size} "
                              f"points in {len(cloud)} object points (is anything on the table?); "
                              f"publishing an empty {self.clusters_pub.topic_name}")
        with clock("encode"):
            array = DetectedObjectArray(header=header)
            for cluster in clusters:
                obj = DetectedObject(cloud=cloud_to_msg(cluster, frame_id=header.frame_id,
                                                        stamp=header.stamp))
                obj.centroid.x, obj.centroid.y, obj.centroid.z = (
                    float(v) for v in cluster.centroid())
                array.objects.append(obj)
            # The viewing cloud is built only while someone (RViz, a recorder) listens.
            points = None
            if self.points_pub.get_subscription_count() > 0:
                points = cloud_to_msg(colour_by_cluster(clusters), frame_id=header.frame_id,
                                      stamp=header.stamp)
        with clock("publish"):
            self.clusters_pub.publish(array, payload=intra_process.ClustersFrame(array, tuple(clusters)))
            if points is not None:
                self.points_pub.publish(points)
        self.timing_pub.publish(clock.message(header, self.get_name(), len(cloud), len(clusters)))
        self.diagnostics.frame(clock)
        self.get_logger().debug(f"{len(clusters)} clusters in {clock.summary()}")


def main(args=None) -> int:
    return spin_node(ClusterNode, args)
