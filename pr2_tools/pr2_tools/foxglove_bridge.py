"""foxglove_bridge: watch the robot live in the Foxglove app, through the Foxglove SDK's server.

    foxglove_bridge                                  # then open ws://localhost:8765 in the app
    foxglove_bridge --ros-args -p host:=0.0.0.0      # reachable from other machines

A node that subscribes to what a user watches and logs it on Foxglove channels, each
with a Foxglove schema (protobuf), served by the ``foxglove-sdk`` package's WebSocket
server:

  camera/rgb/image_raw  -> foxglove.RawImage         (the pixels as they are)
  pr2/world/points      -> foxglove.PointCloud       (every ``cloud_stride``-th point)
  pr2/clusters/points   -> foxglove.PointCloud       (all points, one colour per cluster)
  pr2/detections_3d     -> foxglove.SceneUpdate      (a cube and a label per detection)
  tf, tf_static         -> foxglove.FrameTransforms

Each channel is named after the resolved ROS topic (``/pr2/world/points``, or
``/robot1/pr2/world/points`` under ``-r __ns:=/robot1``), since the names here are relative.

A slow client never holds up the graph: ``log`` hands the encoded message to the SDK,
which queues it per client (at most ``message_backlog`` messages; when a client's queue
is full its oldest message is dropped) and writes to the sockets from its own threads.
A callback converts only while some client subscribes to its channel, and converts
with whole-array NumPy.
"""
from __future__ import annotations

from types import SimpleNamespace

import foxglove
import numpy as np
from foxglove.channels import (FrameTransformsChannel, PointCloudChannel, RawImageChannel,
                               SceneUpdateChannel)
from foxglove.messages import (Color, CubePrimitive, FrameTransform, FrameTransforms,
                               PackedElementField, PackedElementFieldNumericType, PointCloud, Pose,
                               Quaternion, RawImage, SceneEntity, SceneEntityDeletion,
                               SceneEntityDeletionType, SceneUpdate, TextPrimitive, Timestamp,
                               Vector3)
from rclpy.node import Node
from sensor_msgs.msg import Image, PointCloud2
from tf2_msgs.msg import TFMessage
from vision_msgs.msg import Detection3DArray

from pr2_perception.ros import qos
from pr2_perception.ros.diagnostics import ThrottledWarning, guarded
from pr2_perception.ros.params import Param, declare_all, on_set
from pr2_perception.ros.pointcloud2 import msg_to_arrays, msg_to_structured
from pr2_perception.ros.process import spin_node

IMAGE_TOPIC = "camera/rgb/image_raw"
WORLD_TOPIC = "pr2/world/points"
CLUSTERS_TOPIC = "pr2/clusters/points"
DETECTIONS_TOPIC = "pr2/detections_3d"
TF_TOPIC, TF_STATIC_TOPIC = "tf", "tf_static"

# One point on the wire: x, y, z float32, then red, green, blue, alpha uint8 (the field
# names the 3D panel colours points by).
POINT_STRIDE = 16
BOX_RGBA = (0.2, 0.8, 0.3, 0.35)   # translucent, so the object's points show through
LABEL_RGBA = (1.0, 1.0, 1.0, 1.0)
LABEL_LIFT = 0.03                  # m above the box's top
LABEL_PIXELS = 14.0                # font size on screen, whatever the distance
IDENTITY = Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)

PARAMS = [
    Param("host", "127.0.0.1", "address the WebSocket server listens on (127.0.0.1: this "
                               "machine only; 0.0.0.0: every interface)", read_only=True),
    Param("port", 8765, "WebSocket server port (0: any free port, printed at start)", 0, 65535,
          read_only=True),
    Param("cloud_stride", 8, "the world cloud is sent with every k-th point (16 bytes a "
                             "point: the simulator's 577k-point frame is 9.2 MB whole)", 1, 1000),
    Param("message_backlog", 32, "messages the server queues per client; when a slow client's "
                                 "queue is full its oldest message is dropped", 1, 100000,
          read_only=True),
]


def _timestamp(stamp) -> Timestamp:
    return Timestamp(int(stamp.sec), int(stamp.nanosec))


def _vector(v) -> Vector3:
    return Vector3(x=v.x, y=v.y, z=v.z)


def _quaternion(q) -> Quaternion:
    return Quaternion(x=q.x, y=q.y, z=q.z, w=q.w)


def _colour(rgba) -> Color:
    return Color(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])


def pack_points(xyz: np.ndarray, rgb: np.ndarray | None) -> bytes:
    """(N, 3) float32 positions and (N, 3) uint8 colours as N 16-byte points (opaque)."""
    block = np.empty((len(xyz), POINT_STRIDE // 4), np.float32)
    block[:, :3] = xyz
    colour = block.view(np.uint8)[:, 12:]
    colour[:, :3] = 255 if rgb is None else rgb
    colour[:, 3] = 255
    return block.tobytes()


def every_kth(msg: PointCloud2, stride: int):
    """A stand-in for ``msg`` holding only its every ``stride``-th point (row-major, as the
    camera's pixels), so that only those are decoded. The points are picked as rows of
    raw bytes: a strided copy of the structured array is field by field, ~3x slower."""
    if stride == 1:
        return msg
    step = int(msg.point_step)
    points = msg_to_structured(msg).reshape(-1)   # also checks the sizes
    rows = np.ascontiguousarray(points.view(np.uint8).reshape(-1, step)[::stride])
    return SimpleNamespace(header=msg.header, fields=msg.fields, is_bigendian=msg.is_bigendian,
                           point_step=step, height=1, width=len(rows), row_step=rows.size,
                           data=rows.reshape(-1))


def point_cloud(msg: PointCloud2, stride: int = 1) -> PointCloud:
    """The foxglove PointCloud of the valid ones among every ``stride``-th point of ``msg``;
    ValueError for a malformed cloud. A cloud without colour is sent white, for the panel
    to colour by another field."""
    xyz, rgb = msg_to_arrays(every_kth(msg, stride))
    f32, u8 = PackedElementFieldNumericType.Float32, PackedElementFieldNumericType.Uint8
    fields = [PackedElementField(name=name, offset=offset, type=kind) for name, offset, kind in
              [("x", 0, f32), ("y", 4, f32), ("z", 8, f32),
               ("red", 12, u8), ("green", 13, u8), ("blue", 14, u8), ("alpha", 15, u8)]]
    return PointCloud(timestamp=_timestamp(msg.header.stamp), frame_id=msg.header.frame_id,
                      point_stride=POINT_STRIDE, fields=fields, data=pack_points(xyz, rgb))


def entity_id(index: int) -> str:
    # Detections are not tracked from frame to frame: an entity is a place in the list.
    return f"detection {index}"


def scene_update(msg: Detection3DArray, shown: int) -> SceneUpdate:
    """The SceneUpdate that shows ``msg``'s detections (a box and a "label score" text each)
    and deletes the entities of the previous update (``shown`` of them) that ``msg`` has no
    detection for."""
    entities = []
    for index, detection in enumerate(msg.detections):
        centre, size = detection.bbox.center, detection.bbox.size
        best = max(detection.results, key=lambda r: r.hypothesis.score, default=None)
        text = "?" if best is None else f"{best.hypothesis.class_id} {best.hypothesis.score:.2f}"
        above = Vector3(x=centre.position.x, y=centre.position.y,
                        z=centre.position.z + size.z / 2 + LABEL_LIFT)
        header = detection.header if detection.header.frame_id else msg.header
        entities.append(SceneEntity(
            timestamp=_timestamp(header.stamp), frame_id=header.frame_id, id=entity_id(index),
            cubes=[CubePrimitive(pose=Pose(position=_vector(centre.position),
                                           orientation=_quaternion(centre.orientation)),
                                 size=_vector(size), color=_colour(BOX_RGBA))],
            texts=[TextPrimitive(pose=Pose(position=above, orientation=IDENTITY), billboard=True,
                                 scale_invariant=True, font_size=LABEL_PIXELS, text=text,
                                 color=_colour(LABEL_RGBA))]))
    deletions = [SceneEntityDeletion(timestamp=_timestamp(msg.header.stamp),
                                     type=SceneEntityDeletionType.MatchingId, id=entity_id(index))
                 for index in range(len(msg.detections), shown)]
    return SceneUpdate(deletions=deletions, entities=entities)


def frame_transforms(transforms) -> FrameTransforms:
    """foxglove FrameTransforms of geometry_msgs TransformStamped."""
    return FrameTransforms(transforms=[FrameTransform(
        timestamp=_timestamp(t.header.stamp), parent_frame_id=t.header.frame_id,
        child_frame_id=t.child_frame_id, translation=_vector(t.transform.translation),
        rotation=_quaternion(t.transform.rotation)) for t in transforms])


def raw_image(msg: Image) -> RawImage:
    """A foxglove RawImage of the same pixels (the app reads rgb8, bgr8, mono8, ...);
    ValueError when the data is shorter than step * height."""
    if len(msg.data) < msg.step * msg.height:
        raise ValueError(f"image data has {len(msg.data)} bytes, expected step * height = "
                         f"{msg.step} * {msg.height}")
    return RawImage(timestamp=_timestamp(msg.header.stamp), frame_id=msg.header.frame_id,
                    width=int(msg.width), height=int(msg.height), encoding=msg.encoding,
                    step=int(msg.step), data=bytes(msg.data))


class StaticReplay:
    """Gives a client that subscribes to the tf_static channel every static transform so far.

    ROS latches tf_static (each broadcaster keeps its last message for late joiners); a
    Foxglove channel keeps nothing, so without this a client connected after the
    broadcasters started would never see the static frames. The SDK calls
    ``on_subscribe`` from its own thread; the channel and message are swapped whole."""

    def __init__(self):
        self.channel = None
        self.message = None

    def on_subscribe(self, client, channel) -> None:
        if self.channel is not None and self.message is not None \
                and channel.id == self.channel.id():
            self.channel.log(self.message)


class FoxgloveBridge(Node):
    def __init__(self, **kwargs):
        super().__init__("foxglove_bridge", **kwargs)
        self.params = declare_all(self, PARAMS)
        on_set(self, PARAMS, dict, self.params.update)   # `ros2 param set` changes the stride live
        self.warn = ThrottledWarning(self)
        self.sdk_context = foxglove.Context()   # ours alone, not the SDK's global one
        self.static_transforms: dict[str, object] = {}   # child frame -> its latest transform
        self.shown_detections = 0
        self.replay = StaticReplay()

        def channel(kind, topic):
            return kind(self.resolve_topic_name(topic), context=self.sdk_context)

        self.image_channel = channel(RawImageChannel, IMAGE_TOPIC)
        self.world_channel = channel(PointCloudChannel, WORLD_TOPIC)
        self.clusters_channel = channel(PointCloudChannel, CLUSTERS_TOPIC)
        self.detections_channel = channel(SceneUpdateChannel, DETECTIONS_TOPIC)
        self.tf_channel = channel(FrameTransformsChannel, TF_TOPIC)
        self.replay.channel = self.tf_static_channel = channel(FrameTransformsChannel,
                                                               TF_STATIC_TOPIC)
        # Any reliability for camera data: our simulator publishes reliable, a camera
        # driver best effort (qos.py).
        qos.AnyReliabilitySubscription(self, Image, IMAGE_TOPIC, self.on_image)
        qos.AnyReliabilitySubscription(self, PointCloud2, WORLD_TOPIC, self.on_world)
        qos.AnyReliabilitySubscription(self, PointCloud2, CLUSTERS_TOPIC, self.on_clusters)
        self.create_subscription(Detection3DArray, DETECTIONS_TOPIC, self.on_detections,
                                 qos.DETECTIONS)
        self.create_subscription(TFMessage, TF_TOPIC, self.on_tf, qos.TF)
        self.create_subscription(TFMessage, TF_STATIC_TOPIC, self.on_tf_static,
                                 qos.TF_STATIC_LISTENER)
        host, port = self.params["host"], self.params["port"]
        try:
            self.server = foxglove.start_server(
                name=self.get_fully_qualified_name(), host=host, port=port,
                context=self.sdk_context, server_listener=self.replay,
                message_backlog_size=self.params["message_backlog"])
        except RuntimeError as error:  # spin_node reports a ValueError in one line
            raise ValueError(f"foxglove_bridge cannot listen on {host}:{port}: {error} (choose "
                             f"another with --ros-args -p port:=N)") from None
        self.url = f"ws://{host}:{self.server.port}"
        self.get_logger().info(f"Foxglove WebSocket server at {self.url} (world cloud_stride "
                               f"{self.params['cloud_stride']})")

    @guarded(IMAGE_TOPIC)
    def on_image(self, msg: Image) -> None:
        if not self.image_channel.has_sinks():
            return
        try:
            image = raw_image(msg)
        except ValueError as error:
            self.warn("malformed:image", f"not sending a malformed camera image: {error}")
            return
        self.image_channel.log(image)

    @guarded(WORLD_TOPIC)
    def on_world(self, msg: PointCloud2) -> None:
        self.log_cloud(self.world_channel, msg, self.params["cloud_stride"])

    @guarded(CLUSTERS_TOPIC)
    def on_clusters(self, msg: PointCloud2) -> None:
        self.log_cloud(self.clusters_channel, msg, 1)

    def log_cloud(self, channel, msg: PointCloud2, stride: int) -> None:
        if not channel.has_sinks():
            return
        try:
            cloud = point_cloud(msg, stride)
        except ValueError as error:
            self.warn(f"malformed:{channel.topic()}",
                      f"not sending a malformed cloud on {channel.topic()}: {error}")
            return
        channel.log(cloud)

    @guarded(DETECTIONS_TOPIC)
    def on_detections(self, msg: Detection3DArray) -> None:
        if self.detections_channel.has_sinks():
            self.detections_channel.log(scene_update(msg, self.shown_detections))
            self.shown_detections = len(msg.detections)

    @guarded(TF_TOPIC)
    def on_tf(self, msg: TFMessage) -> None:
        if self.tf_channel.has_sinks():
            self.tf_channel.log(frame_transforms(msg.transforms))

    @guarded(TF_STATIC_TOPIC)
    def on_tf_static(self, msg: TFMessage) -> None:
        for transform in msg.transforms:
            self.static_transforms[transform.child_frame_id] = transform
        self.replay.message = frame_transforms(list(self.static_transforms.values()))
        self.tf_static_channel.log(self.replay.message)

    def destroy_node(self):
        server = getattr(self, "server", None)
        if server is not None:
            server.stop()
        return super().destroy_node()


def main(args=None) -> int:
    return spin_node(FoxgloveBridge, args)


if __name__ == "__main__":
    raise SystemExit(main())
