"""filter_node: a raw scene cloud in any frame -> the objects standing on support surfaces, and the surfaces.

pr2/world/points (PointCloud2, any frame; reliable or best-effort publishers)
  -> into the working frame (`working_frame`, gravity-aligned, z up) -> optional workspace crop
  -> voxel grid -> outlier removal -> support surfaces -> points above them
  -> pr2/objects/points, pr2/table/points (both in the working frame), pr2/filter/timing
Names are relative: they resolve under the node's namespace (/pr2/world/points at the root).
Its status goes to /diagnostics about once a second.

The transform from the cloud's frame_id into the working frame comes from, in order:
tf (tf and tf_static, looked up at the cloud's stamp); the latched camera/pose
(the camera's pose in the working frame, as the simulator publishes it); the
`camera_pose` parameter; else, with `auto_level` on, the core takes "up" from the
dominant plane. A cloud already in the working frame needs none of them. The node
logs which one it uses whenever that changes.

Bad input never stops the node: a malformed message or one without colour
(the classifier needs colour) is dropped with a warning; an empty cloud, one
that cannot be brought into the working frame, one with no support surface
or no point in the workspace gives one throttled warning naming the likely
cause and the parameter to change, and empty outputs, so downstream nodes see
an empty scene rather than a stale one.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import partial

import numpy as np
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import PointCloud2

from pr2_perception.cloud import Cloud
from pr2_perception.filters import crop_box
from pr2_perception.frames import IDENTITY
from pr2_perception.pipeline import FilterParams, filter_scene, warm_up
from pr2_perception.ros import intra_process, qos
from pr2_perception.ros.diagnostics import NodeDiagnostics, StageClock, ThrottledWarning, guarded
from pr2_perception.ros.params import Param, declare_pipeline_parameters
from pr2_perception.ros.pointcloud2 import cloud_to_msg, compile_decoder, has_colour, msg_to_cloud
from pr2_perception.ros.process import spin_node
from pr2_perception.ros.serialized_cloud import SerializedCloud, read_cloud
from pr2_perception.ros.tf_listener import TransformListener, frame_name, stamp_seconds
from pr2_perception.transforms import TransformBuffer, TransformError, matrix_from_quaternion, pose_matrix
from pr2_perception_interfaces.msg import StageTimes

INPUT_TOPIC = "pr2/world/points"
CAMERA_POSE_TOPIC = "camera/pose"

# The node's own parameters: where its clouds come from and go to. The pipeline's are
# FilterParams' fields (pipeline.py).
FRAME_PARAMETERS = [
    Param("working_frame", "world", "the gravity-aligned (z up) frame the filter works and publishes "
                                    "in: a frame of your tf tree (world, map, base_link)"),
    Param("camera_pose", [], "pose of the cloud's frame in the working frame, [x, y, z, qx, qy, qz, "
                             "qw], used when neither tf nor /camera/pose gives one; [] = unset",
          -100.0, 100.0, type=Parameter.Type.DOUBLE_ARRAY),
]


@dataclass(frozen=True)
class FilterSettings:
    core: FilterParams
    working_frame: str
    camera_pose: np.ndarray | None


class FilterNode(Node):
    def __init__(self, **kwargs):
        super().__init__("filter_node", **kwargs)
        self.set_settings(declare_pipeline_parameters(self, "filter_node", self.set_settings,
                                                      own=FRAME_PARAMETERS, settings=settings_from))
        warm_up()
        compile_decoder()
        self.diagnostics = NodeDiagnostics(self, "cloud filter", input_topic=INPUT_TOPIC)
        self.warn = ThrottledWarning(self, report=self.diagnostics.problem)
        self.transforms = TransformBuffer()
        self.tf_listener = TransformListener(self, self.transforms, self.warn)
        self.camera_pose: PoseStamped | None = None
        # Messages name topics as resolved (under the namespace, after remapping).
        self.camera_pose_topic = self.create_subscription(PoseStamped, CAMERA_POSE_TOPIC, self.on_camera_pose,
                                                          qos.LATCHED).topic_name
        self.frame_source: str | None = None  # what the last frame's transform came from
        # Through the in-process hand-off: in a container, cluster_node takes the decoded
        # objects cloud without a PointCloud2 in between (ros/intra_process.py).
        self.objects_pub = intra_process.Publisher(self, PointCloud2, "pr2/objects/points", qos.CLOUD)
        self.table_pub = intra_process.Publisher(self, PointCloud2, "pr2/table/points", qos.CLOUD)
        self.timing_pub = self.create_publisher(StageTimes, "pr2/filter/timing", qos.DETECTIONS)
        # Composed with the simulator (or a camera node of one's own publishing CloudFrames), the
        # scene cloud comes decoded too; from other processes, from reliable and best-effort
        # publishers alike, read where the serialised bytes hold its points (no copy of them).
        self.cloud_sub = intra_process.Subscription(self, PointCloud2, INPUT_TOPIC, self.on_cloud,
                                                    qos.CLOUD_INPUT, on_payload=self.on_cloud_frame,
                                                    any_reliability=True, read_serialized=read_cloud)
        self.input_topic = self.cloud_sub.topic_name

    def destroy_node(self):
        intra_process.release(self)
        self.tf_listener.close()
        return super().destroy_node()

    def set_settings(self, settings: FilterSettings) -> None:
        self.settings = settings
        self.params = settings.core

    def on_camera_pose(self, msg: PoseStamped) -> None:
        self.camera_pose = msg

    def to_working(self, header, settings: FilterSettings) -> tuple[np.ndarray | None, str]:
        """``(cloud frame -> working frame 4x4, or None to auto-level; where it came from)``.

        TransformError, naming every source tried, when there is none and auto_level is off.
        """
        frame, working = frame_name(header.frame_id), settings.working_frame
        if frame == working:
            return IDENTITY, "none needed (the cloud is in the working frame)"
        tried = []
        if frame:
            try:
                return self.transforms.lookup(working, frame, stamp_seconds(header.stamp)), "tf (/tf, /tf_static)"
            except TransformError as error:
                tried.append(f"tf: {error}")
        else:
            tried.append("the cloud has no frame_id")
        pose = self.camera_pose
        if pose is not None and frame_name(pose.header.frame_id) == working:
            p, q = pose.pose.position, pose.pose.orientation
            return matrix_from_quaternion((p.x, p.y, p.z), (q.x, q.y, q.z, q.w)), self.camera_pose_topic
        tried.append(f"{self.camera_pose_topic}: " + ("none received" if pose is None else
                                               f"in frame '{pose.header.frame_id}', not '{working}'"))
        if settings.camera_pose is not None:
            return settings.camera_pose, "the camera_pose parameter"
        tried.append("camera_pose: unset")
        if settings.core.auto_level:
            return None, "auto-levelled, as none is known (" + "; ".join(tried) + ")"
        raise TransformError(
            f"cannot bring the cloud from frame '{frame}' into the working frame '{working}' ("
            + "; ".join(tried) + "): publish the transform on /tf or /tf_static, set camera_pose, set "
            "working_frame to a frame tf knows, or set auto_level true")

    @guarded(INPUT_TOPIC)
    def on_cloud(self, msg: PointCloud2 | SerializedCloud) -> None:
        if not has_colour(msg):
            self.warn("colour", f"dropping a cloud without colour on {self.input_topic} (fields "
                                f"{[f.name for f in msg.fields]}): objects are recognised by colour; "
                                f"publish XYZRGB (an 'rgb' or 'rgba' field)", dropped=True)
            self.diagnostics.frame()
            return
        self.filter(msg.header, msg.width * msg.height, lambda box: msg_to_cloud(msg, box=box))

    @guarded(INPUT_TOPIC)
    def on_cloud_frame(self, frame: intra_process.CloudFrame) -> None:
        """A cloud handed over in this process (a composed camera node's): already decoded."""
        cloud = frame.cloud
        self.filter(frame.header, len(cloud), lambda box: crop_box(cloud, box) if box else cloud)

    def filter(self, header, input_points: int, decode) -> None:
        """One frame: ``decode(box)`` gives its cloud, only the points inside ``box`` when that
        is given (the workspace hint, for a cloud already in the working frame); ValueError
        for a malformed message."""
        settings = self.settings  # one frame, one set of parameters, even if they change meanwhile
        params = settings.core
        clock = StageClock()
        topic = self.input_topic
        try:
            to_working, source = self.to_working(header, settings)
        except TransformError as error:
            self.warn("frame", f"{error}; publishing empty objects and table")
            self.publish_outputs(Cloud.empty(), Cloud.empty(), header, settings, clock, input_points)
            return
        if source != self.frame_source:  # say it once, not with every frame
            self.get_logger().info(f"transform of clouds in frame '{header.frame_id}' into the working "
                                   f"frame '{settings.working_frame}': {source}")
            self.frame_source = source
        # A cloud already in the working frame is cropped while decoding: only the workspace
        # hint's points are unpacked (~1/4 of the simulator's); others are cropped after the transform.
        crop_on_decode = to_working is IDENTITY and params.crop_limits is not None
        try:
            with clock("decode_crop" if crop_on_decode else "decode"):
                cloud = decode(params.crop_limits if crop_on_decode else None)
        except ValueError as error:
            self.warn("malformed", f"dropping a malformed cloud on {topic}: {error}", dropped=True)
            self.diagnostics.frame()
            return
        if len(cloud) == 0:
            where = " and inside the workspace hint (crop_x, crop_y, crop_z)" if crop_on_decode else ""
            key, reason = ("empty", "it is empty") if input_points == 0 else \
                ("outside", f"none of its {input_points} points is finite{where}")
            self.warn(key, f"nothing to filter in the cloud on {topic}: {reason}; "
                           f"publishing empty objects and table")
        result = filter_scene(cloud, params, to_working=to_working, crop=not crop_on_decode)
        if result.problem is not None and len(cloud):
            key = "surface" if result.points["workspace"] else "workspace"
            self.warn(key, f"no objects in the cloud on {topic}: {result.problem}")
        clock.add({name: seconds * 1000.0 for name, seconds in result.times.items()})
        self.publish_outputs(result.objects, result.surfaces, header, settings, clock, input_points)

    def publish_outputs(self, objects: Cloud, surfaces: Cloud, header, settings: FilterSettings,
                clock: StageClock, input_points: int) -> None:
        """Both outputs in the working frame, stamped like the input, and the frame's timing."""
        working = settings.working_frame
        encode_objects = partial(cloud_to_msg, objects, frame_id=working, stamp=header.stamp)
        with clock("encode"):
            # Only for DDS or a subscriber without the payload hand-off (none in a container).
            objects_msg = encode_objects() if self.objects_pub.wants_message() else None
            # The surfaces are for viewing and the collision map: built only while someone
            # listens (the topic is volatile, so a new listener just gets the next frame).
            table_msg = None
            if self.table_pub.get_subscription_count() > 0:
                table_msg = cloud_to_msg(surfaces, frame_id=working, stamp=header.stamp)
        with clock("publish"):
            # The outputs' header (std_msgs/Header, the input's type): the working frame.
            frame = intra_process.CloudFrame(type(header)(frame_id=working, stamp=header.stamp), objects)
            self.objects_pub.publish(objects_msg, payload=frame, encode=encode_objects)
            if table_msg is not None:
                self.table_pub.publish(table_msg)
        self.timing_pub.publish(clock.message(header, self.get_name(), input_points, len(objects)))
        self.diagnostics.frame(clock)
        self.get_logger().debug(f"{input_points} -> {len(objects)} object points in {clock.summary()}")


def settings_from(core: FilterParams, values: dict) -> FilterSettings:
    """The node's settings from the validated pipeline parameters and the frame parameters;
    ValueError naming the parameter for a bad one."""
    working = frame_name(values["working_frame"])
    if not working:
        raise ValueError("working_frame must name a frame, e.g. 'world' or 'base_link'")
    pose = list(values["camera_pose"])
    try:
        camera_pose = pose_matrix(pose) if pose else None
    except ValueError as error:
        raise ValueError(f"camera_pose: {error}") from None
    return FilterSettings(core, working, camera_pose)


def main(args=None) -> int:
    return spin_node(FilterNode, args)
