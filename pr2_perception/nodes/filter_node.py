"""filter_node: the raw noisy scene cloud -> the objects above the table, and the table.

/pr2/world/points (PointCloud2, world frame)
  -> crop to the table region -> voxel grid -> statistical outlier removal -> RANSAC plane
  -> /pr2/objects/points, /pr2/table/points, /pr2/filter/timing (StageTimes)

Bad input never stops the node: a malformed message or one without colour
(the classifier needs colour) is dropped with a warning; an empty or
all-NaN cloud gives a warning and empty outputs, so downstream nodes see
an empty scene rather than a stale one.
"""
from __future__ import annotations

from rclpy.node import Node
from sensor_msgs.msg import PointCloud2

from pr2_perception.ros import qos
from pr2_perception.ros.diagnostics import StageClock, ThrottledWarning, guarded
from pr2_perception.ros.params import core_parameters, declare_all, on_set
from pr2_perception.ros.process import spin_node
from pr2_perception.pipeline import filter_scene, warm_up
from pr2_perception.ros.pointcloud2 import cloud_to_msg, has_colour, msg_to_cloud
from pr2_perception_interfaces.msg import StageTimes

INPUT_TOPIC = "/pr2/world/points"


class FilterNode(Node):
    def __init__(self, **kwargs):
        super().__init__("filter_node", **kwargs)
        specs, build = core_parameters("filter_node")
        self.params = declare_all(self, specs, build)
        on_set(self, specs, build, self.set_params)
        warm_up()
        self.warn = ThrottledWarning(self)
        self.objects_pub = self.create_publisher(PointCloud2, "/pr2/objects/points", qos.CLOUD)
        self.table_pub = self.create_publisher(PointCloud2, "/pr2/table/points", qos.CLOUD)
        self.timing_pub = self.create_publisher(StageTimes, "/pr2/filter/timing", qos.DETECTIONS)
        self.create_subscription(PointCloud2, INPUT_TOPIC, self.on_cloud, qos.CLOUD)

    def set_params(self, params) -> None:
        self.params = params

    @guarded(INPUT_TOPIC)
    def on_cloud(self, msg: PointCloud2) -> None:
        params = self.params  # one frame, one set of parameters, even if they change meanwhile
        clock = StageClock()
        if not has_colour(msg):
            self.warn("colour", f"dropping a cloud without colour on {INPUT_TOPIC} (fields "
                                f"{[f.name for f in msg.fields]}): objects are recognised by colour; "
                                f"publish XYZRGB (an 'rgb' or 'rgba' field)")
            return
        try:
            with clock("decode_crop"):
                # Cropping while decoding unpacks only the table region (~1/4 of the points).
                cloud = msg_to_cloud(msg, box=params.crop_limits)
        except ValueError as error:
            self.warn("malformed", f"dropping a malformed cloud on {INPUT_TOPIC}: {error}")
            return
        input_points = msg.width * msg.height
        if len(cloud) == 0:
            key, reason = ("empty", "it is empty") if input_points == 0 else \
                ("outside", f"none of its {input_points} points is finite and inside the crop box")
            self.warn(key, f"nothing to filter in the cloud on {INPUT_TOPIC}: {reason}; "
                           f"publishing empty objects and table")
        objects, table, core_times = filter_scene(cloud, params, crop=False)
        clock.add({name: seconds * 1000.0 for name, seconds in core_times.items()})
        header = msg.header
        with clock("encode"):
            objects_msg = cloud_to_msg(objects, frame_id=header.frame_id, stamp=header.stamp)
            table_msg = cloud_to_msg(table, frame_id=header.frame_id, stamp=header.stamp)
        with clock("publish"):
            self.objects_pub.publish(objects_msg)
            self.table_pub.publish(table_msg)
        self.timing_pub.publish(clock.message(header, self.get_name(), input_points, len(objects)))
        self.get_logger().debug(f"{input_points} -> {len(objects)} object points in {clock.summary()}")


def main(args=None) -> int:
    return spin_node(FilterNode, args)
