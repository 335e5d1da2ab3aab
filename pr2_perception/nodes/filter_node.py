"""filter_node: the raw noisy scene cloud -> the objects above the table, and the table.

/pr2/world/points (PointCloud2, world frame)
  -> crop to the table region -> voxel grid -> statistical outlier removal -> RANSAC plane
  -> /pr2/objects/points, /pr2/table/points, /pr2/filter/timing (StageTimes)
"""
from __future__ import annotations

from rclpy.node import Node
from sensor_msgs.msg import PointCloud2

from pr2_perception import qos
from pr2_perception.nodes.common import (
    StageClock, ThrottledWarning, declare_core_parameters, spin_node, validate_updates_with,
)
from pr2_perception.pipeline import filter_scene, warm_up
from pr2_perception.pointcloud2 import cloud_to_msg, msg_to_cloud
from pr2_perception_interfaces.msg import StageTimes


class FilterNode(Node):
    def __init__(self, **kwargs):
        super().__init__("filter_node", **kwargs)
        specs, build, self.params = declare_core_parameters(self, "filter_node")
        validate_updates_with(self, specs, build, self.set_params)
        warm_up()
        self.warn = ThrottledWarning(self)
        self.objects_pub = self.create_publisher(PointCloud2, "/pr2/objects/points", qos.CLOUD)
        self.table_pub = self.create_publisher(PointCloud2, "/pr2/table/points", qos.CLOUD)
        self.timing_pub = self.create_publisher(StageTimes, "/pr2/filter/timing", qos.DETECTIONS)
        self.create_subscription(PointCloud2, "/pr2/world/points", self.on_cloud, qos.CLOUD)

    def set_params(self, params) -> None:
        self.params = params

    def on_cloud(self, msg: PointCloud2) -> None:
        clock = StageClock()
        try:
            with clock("decode"):
                cloud = msg_to_cloud(msg)
        except ValueError as error:
            self.warn("malformed", f"dropping a malformed cloud on /pr2/world/points: {error}")
            return
        if len(cloud) == 0:
            self.warn("empty", "the input cloud has no valid points (empty or all NaN); nothing to filter")
        objects, table, core_times = filter_scene(cloud, self.params)
        clock.add({name: seconds * 1000.0 for name, seconds in core_times.items()})
        with clock("encode"):
            objects_msg = cloud_to_msg(objects, frame_id=msg.header.frame_id, stamp=msg.header.stamp)
            table_msg = cloud_to_msg(table, frame_id=msg.header.frame_id, stamp=msg.header.stamp)
        with clock("publish"):
            self.objects_pub.publish(objects_msg)
            self.table_pub.publish(table_msg)
        self.timing_pub.publish(clock.message(msg.header, self.get_name(), len(cloud), len(objects)))
        self.get_logger().debug(f"{len(cloud)} -> {len(objects)} object points in {clock.summary()}")


def main(args=None) -> int:
    return spin_node(FilterNode, args)
