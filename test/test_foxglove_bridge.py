"""foxglove_bridge: what a Foxglove client receives, decoded with the schemas it is given.

The bridge runs as its own process (real DDS between it and the publisher in this
process). The tests talk to its WebSocket server as the Foxglove app does: the
``foxglove.sdk.v1`` subprotocol (the Foxglove SDK's name for the Foxglove WebSocket
protocol; its server refuses any other), JSON control messages, binary messageData
frames. Every payload is decoded with protobuf classes built from the schema the
channel advertised, so a wrong schema fails as surely as a wrong value.
"""
import base64
import contextlib
import json
import socket
import struct
import subprocess
import threading
import time
from collections import defaultdict

import numpy as np
import pytest
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from websockets.protocol import State

from cliutil import start_tool

pytestmark = pytest.mark.dds

SUBPROTOCOL = "foxglove.sdk.v1"
START_TIMEOUT = 60.0     # bridge process up and listening
DATA_TIMEOUT = 60.0      # DDS discovery + first messages through
CLOUD_STRIDE = 4
BACKLOG = 16
CHANNELS = {
    "/camera/rgb/image_raw": "foxglove.RawImage",
    "/pr2/world/points": "foxglove.PointCloud",
    "/pr2/clusters/points": "foxglove.PointCloud",
    "/pr2/detections_3d": "foxglove.SceneUpdate",
    "/tf": "foxglove.FrameTransforms",
    "/tf_static": "foxglove.FrameTransforms",
}
MESSAGE_DATA = 0x01      # binary opcode: subscription id (u32), log time (u64), payload


@pytest.fixture(scope="module")
def bridge(tmp_path_factory):
    """`foxglove_bridge` in its own process on a free port; yields its ws:// URL."""
    log = tmp_path_factory.mktemp("bridge") / "bridge.log"
    process, found = start_tool(
        "foxglove_bridge", "pr2_tools.foxglove_bridge",
        ["--ros-args", "-p", "port:=0", "-p", f"cloud_stride:={CLOUD_STRIDE}",
         "-p", f"message_backlog:={BACKLOG}"], log, r"server at (ws://\S+) ", START_TIMEOUT)
    try:
        yield found.group(1)
        assert process.poll() is None, f"the bridge stopped: {log.read_text()}"
    finally:
        process.terminate()
        try:
            process.wait(timeout=15)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


def message_class(channel: dict):
    """The protobuf class of a channel, built from the FileDescriptorSet it advertised."""
    files = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel["schema"]))
    pool = descriptor_pool.DescriptorPool()
    for file in files.file:   # dependencies come first in the set
        pool.Add(file)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(channel["schemaName"]))


class Client:
    """A Foxglove WebSocket client: the advertised channels, subscriptions, decoded messages.

    ``rcvbuf`` shrinks the socket's receive buffer; with ``max_queue=1`` the websockets
    library stops reading the socket as soon as one frame waits unread, so a client that
    never calls ``recv`` pushes back on the server within a few kilobytes."""

    def __init__(self, url: str, *, rcvbuf: int | None = None):
        from websockets.sync.client import connect

        host, port = url.removeprefix("ws://").rsplit(":", 1)
        sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        if rcvbuf:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
        sock.connect((host, int(port)))
        self.stack = contextlib.ExitStack()
        self.ws = self.stack.enter_context(connect(
            url, sock=sock, subprotocols=[SUBPROTOCOL], compression=None, max_size=None,
            max_queue=1 if rcvbuf else 64, open_timeout=20))
        self.channels: dict[str, dict] = {}
        self.classes: dict[int, type] = {}     # subscription id -> message class
        self.topics: dict[int, str] = {}       # subscription id -> topic
        deadline = time.monotonic() + 20
        while set(self.channels) < set(CHANNELS) and time.monotonic() < deadline:
            reply = self.ws.recv(timeout=max(0.1, deadline - time.monotonic()))
            if isinstance(reply, str) and json.loads(reply)["op"] == "advertise":
                self.channels.update({c["topic"]: c for c in json.loads(reply)["channels"]})

    def subscribe(self, *topics: str) -> None:
        subscriptions = []
        for topic in topics:
            sid = len(self.topics) + 1
            self.topics[sid] = topic
            self.classes[sid] = message_class(self.channels[topic])
            subscriptions.append({"id": sid, "channelId": self.channels[topic]["id"]})
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subscriptions}))

    def receive(self, timeout: float):
        """``(topic, decoded message)`` of the next messageData frame, or None after ``timeout``."""
        deadline = time.monotonic() + timeout
        while (left := deadline - time.monotonic()) > 0:
            try:
                frame = self.ws.recv(timeout=left)
            except TimeoutError:
                return None
            if isinstance(frame, bytes) and frame[0] == MESSAGE_DATA:
                sid, = struct.unpack_from("<I", frame, 1)
                return self.topics[sid], self.classes[sid].FromString(frame[13:])
        return None

    def close(self) -> None:
        self.stack.close()


@pytest.fixture
def connect(bridge):
    clients = []

    def open_client(**options) -> Client:
        clients.append(Client(bridge, **options))
        return clients[-1]

    yield open_client
    for client in clients:
        with contextlib.suppress(Exception):
            client.close()


def transform(parent: str, child: str, xyz, stamp):
    from geometry_msgs.msg import TransformStamped

    t = TransformStamped()
    t.header.frame_id, t.header.stamp, t.child_frame_id = parent, stamp, child
    t.transform.translation.x, t.transform.translation.y, t.transform.translation.z = \
        (float(v) for v in xyz)
    t.transform.rotation.w = 1.0
    return t


def detections(boxes, stamp):
    """A Detection3DArray in `world` of (label, score, centre, size) boxes."""
    from vision_msgs.msg import (BoundingBox3D, Detection3D, Detection3DArray, ObjectHypothesis,
                                 ObjectHypothesisWithPose)

    array = Detection3DArray()
    array.header.frame_id, array.header.stamp = "world", stamp
    for label, score, centre, size in boxes:
        box = BoundingBox3D()
        box.center.position.x, box.center.position.y, box.center.position.z = centre
        box.center.orientation.w = 1.0
        box.size.x, box.size.y, box.size.z = size
        array.detections.append(Detection3D(header=array.header, bbox=box, results=[
            ObjectHypothesisWithPose(hypothesis=ObjectHypothesis(class_id=label, score=score))]))
    return array


class Publisher:
    """The test's node, with a publisher per topic the bridge reads."""

    def __init__(self, ros):
        from rclpy.node import Node
        from sensor_msgs.msg import Image, PointCloud2
        from tf2_msgs.msg import TFMessage
        from vision_msgs.msg import Detection3DArray

        from pr2_perception.ros import qos

        self.ros = ros
        self.node = ros.add(Node("foxglove_test_publisher", context=ros.context))
        make = self.node.create_publisher
        self.pubs = {"/camera/rgb/image_raw": make(Image, "camera/rgb/image_raw", qos.CLOUD),
                     "/pr2/world/points": make(PointCloud2, "pr2/world/points", qos.CLOUD),
                     "/pr2/clusters/points": make(PointCloud2, "pr2/clusters/points", qos.CLOUD),
                     "/pr2/detections_3d": make(Detection3DArray, "pr2/detections_3d",
                                                qos.DETECTIONS),
                     "/tf": make(TFMessage, "tf", qos.TF),
                     "/tf_static": make(TFMessage, "tf_static", qos.TF_STATIC_BROADCASTER)}

    def stamp(self):
        return self.node.get_clock().now().to_msg()

    def publish(self, topic: str, msg) -> None:
        self.pubs[topic].publish(msg)


def wait_for(client: Client, wanted, publish, timeout=DATA_TIMEOUT):
    """Call ``publish()`` and read until ``wanted(topic, msg)`` is true; that (topic, msg)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        publish()
        until = time.monotonic() + 0.5
        while (got := client.receive(until - time.monotonic())) is not None:
            if wanted(*got):
                return got
    raise AssertionError("the bridge never delivered the message looked for")


def cloud_points(cloud) -> tuple[np.ndarray, np.ndarray]:
    """(xyz float32, rgba uint8) of a decoded foxglove.PointCloud, read through its fields."""
    fields = {f.name: f.offset for f in cloud.fields}
    dtype = np.dtype({"names": list(fields), "formats": ["<f4"] * 3 + ["u1"] * 4,
                      "offsets": list(fields.values()), "itemsize": cloud.point_stride})
    points = np.frombuffer(cloud.data, dtype)
    return (np.column_stack([points[a] for a in "xyz"]),
            np.column_stack([points[c] for c in ("red", "green", "blue", "alpha")]))


def test_a_cloud_keeps_the_valid_ones_of_every_kth_point_in_camera_order():
    """The conversion alone, decoded with the SDK's own PointCloud schema: an organised
    cloud with holes (NaN) and no colour comes out as its every 3rd pixel's point, the
    holes dropped, white."""
    from pr2_perception.ros.pointcloud2 import arrays_to_msg
    from pr2_tools.foxglove_bridge import point_cloud

    xyz = np.arange(4 * 6 * 3, dtype=np.float32).reshape(4, 6, 3)
    xyz[1, 3] = np.nan     # pixel 9: one of every 3rd
    xyz[2, 1] = np.nan     # pixel 13: not one of them
    cloud = point_cloud(arrays_to_msg(xyz, colour_field=None), stride=3)
    schema = type(cloud).get_schema()
    decoded = message_class({"schema": base64.b64encode(schema.data), "schemaName": schema.name}
                            ).FromString(cloud.encode())
    got_xyz, got_rgba = cloud_points(decoded)
    every_third = xyz.reshape(-1, 3)[::3]
    np.testing.assert_array_equal(got_xyz, np.delete(every_third, 9 // 3, axis=0))
    assert (got_rgba == 255).all()


def test_every_channel_is_advertised_with_its_foxglove_schema(connect):
    client = connect()
    assert {topic: c["schemaName"] for topic, c in client.channels.items()} == CHANNELS
    for topic, channel in client.channels.items():
        assert (channel["encoding"], channel["schemaEncoding"]) == ("protobuf", "protobuf"), topic
        assert message_class(channel).DESCRIPTOR.full_name == CHANNELS[topic]


def test_what_is_published_comes_back_exactly(ros, connect):
    from sensor_msgs.msg import Image
    from tf2_msgs.msg import TFMessage

    from pr2_perception.ros.pointcloud2 import arrays_to_msg

    publisher = Publisher(ros)
    stamp = publisher.stamp()
    # Latched before any client connects: a client must still get it.
    publisher.publish("/tf_static", TFMessage(transforms=[
        transform("base_link", "head_plate_frame", (0.1, 0.0, 1.2), stamp)]))
    rng = np.random.default_rng(7)
    xyz = rng.uniform(-1, 1, (40, 3)).astype(np.float32)
    rgb = rng.integers(0, 256, (40, 3), dtype=np.uint8)
    world = arrays_to_msg(xyz, rgb, frame_id="world", stamp=stamp)
    clusters = arrays_to_msg(xyz[:10], rgb[:10], frame_id="world", stamp=stamp)
    boxes = [("soap", 0.87, (0.7, -0.15, 0.76), (0.06, 0.09, 0.12)),
             ("biscuits", 0.91, (0.7, 0.15, 0.78), (0.15, 0.05, 0.2))]
    pixels = rng.integers(0, 256, (6, 8, 3), dtype=np.uint8)
    image = Image(height=6, width=8, encoding="rgb8", step=24, data=pixels.tobytes())
    image.header.frame_id = "camera_rgb_optical_frame"
    tf = TFMessage(transforms=[transform("world", "base_link", (0.5, -0.25, 0.0), stamp)])

    client = connect()
    client.subscribe(*CHANNELS)
    latest = {}

    def everything():
        for topic, msg in [("/pr2/world/points", world), ("/pr2/clusters/points", clusters),
                           ("/pr2/detections_3d", detections(boxes, stamp)),
                           ("/camera/rgb/image_raw", image), ("/tf", tf)]:
            publisher.publish(topic, msg)
        ros.spin_for(0.05)

    def all_seen(topic, msg):
        latest[topic] = msg
        return set(latest) == set(CHANNELS)

    wait_for(client, all_seen, everything)

    got_xyz, got_rgba = cloud_points(latest["/pr2/world/points"])
    np.testing.assert_array_equal(got_xyz, xyz[::CLOUD_STRIDE])
    np.testing.assert_array_equal(got_rgba[:, :3], rgb[::CLOUD_STRIDE])
    assert (got_rgba[:, 3] == 255).all()
    assert latest["/pr2/world/points"].frame_id == "world"
    assert latest["/pr2/world/points"].timestamp.seconds == stamp.sec
    got_xyz, got_rgba = cloud_points(latest["/pr2/clusters/points"])   # never decimated
    np.testing.assert_array_equal(got_xyz, xyz[:10])
    np.testing.assert_array_equal(got_rgba[:, :3], rgb[:10])

    scene = latest["/pr2/detections_3d"]
    assert [e.id for e in scene.entities] == ["detection 0", "detection 1"]
    for entity, (label, score, centre, size) in zip(scene.entities, boxes):
        assert entity.frame_id == "world"
        cube, = entity.cubes
        position = cube.pose.position
        assert (position.x, position.y, position.z) == pytest.approx(centre)
        assert (cube.size.x, cube.size.y, cube.size.z) == pytest.approx(size)
        text, = entity.texts
        assert text.text == f"{label} {score:.2f}"
        assert text.pose.position.z == pytest.approx(centre[2] + size[2] / 2 + 0.03)

    image_out = latest["/camera/rgb/image_raw"]
    assert (image_out.width, image_out.height, image_out.encoding, image_out.step) == \
        (8, 6, "rgb8", 24)
    assert image_out.data == pixels.tobytes()
    assert image_out.frame_id == "camera_rgb_optical_frame"

    for topic, (parent, child, xyz_t) in [
            ("/tf", ("world", "base_link", (0.5, -0.25, 0.0))),
            ("/tf_static", ("base_link", "head_plate_frame", (0.1, 0.0, 1.2)))]:
        moved, = latest[topic].transforms
        assert (moved.parent_frame_id, moved.child_frame_id) == (parent, child), topic
        t = moved.translation
        assert (t.x, t.y, t.z) == pytest.approx(xyz_t), topic
        assert moved.rotation.w == 1.0

    # One box fewer: the update that shows it deletes the box no longer detected.
    def one_box():
        publisher.publish("/pr2/detections_3d", detections(boxes[:1], stamp))
        ros.spin_for(0.05)

    _, fewer = wait_for(client, lambda topic, msg: topic == "/pr2/detections_3d"
                        and len(msg.entities) == 1, one_box)
    assert [(d.id, d.type) for d in fewer.deletions] == [("detection 1", 0)]   # 0: MATCHING_ID


def test_a_client_that_never_reads_holds_up_neither_the_others_nor_the_graph(ros, connect):
    """A stalled client subscribed to everything while ~1 MB clouds and numbered
    transforms stream through: the reading client still gets every transform, in order
    (so the bridge's tf subscription took every one), and the stalled client is dropped
    messages instead of being waited for."""
    from tf2_msgs.msg import TFMessage

    from pr2_perception.ros.pointcloud2 import arrays_to_msg

    publisher = Publisher(ros)
    stalled = connect(rcvbuf=4096)
    stalled.subscribe(*CHANNELS)
    reader = connect()
    reader.subscribe("/tf", "/pr2/clusters/points")
    rng = np.random.default_rng(3)
    points = 60000   # 16 bytes each on the wire: ~1 MB a cloud
    cloud = arrays_to_msg(rng.uniform(-1, 1, (points, 3)).astype(np.float32),
                          rng.integers(0, 256, (points, 3), dtype=np.uint8), frame_id="world")

    def numbered(i: int):
        return TFMessage(transforms=[transform("world", "base_link", (float(i), 0.0, 0.0),
                                               publisher.stamp())])

    # Warm up: discovery done once a transform gets through.
    wait_for(reader, lambda topic, msg: topic == "/tf",
             lambda: (publisher.publish("/tf", numbered(-1)), ros.spin_for(0.05)))

    seen = defaultdict(list)   # topic -> what the reader got, in order
    done = threading.Event()

    def read():
        while not done.is_set():
            got = reader.receive(0.2)
            if got is not None:
                topic, msg = got
                seen[topic].append(msg.transforms[0].translation.x if topic == "/tf"
                                   else len(msg.data) // msg.point_stride)

    thread = threading.Thread(target=read, daemon=True)
    thread.start()
    count, lag = 120, 10
    try:
        for i in range(count):
            publisher.publish("/pr2/clusters/points", cloud)
            publisher.publish("/tf", numbered(i))
            ros.spin_for(0.01)
            # Go on only while the reader keeps up: were the bridge blocked by the stalled
            # client, nothing would reach the reader and this would time out.
            deadline = time.monotonic() + DATA_TIMEOUT
            while [x for x in seen["/tf"] if x >= 0][-1:] < [i - lag]:
                assert time.monotonic() < deadline, f"the reader got stuck after {seen['/tf'][-1:]}"
                time.sleep(0.01)
        deadline = time.monotonic() + DATA_TIMEOUT
        while [x for x in seen["/tf"] if x >= 0][-1:] != [count - 1]:
            assert time.monotonic() < deadline, f"the last transform never came: {seen['/tf'][-3:]}"
            time.sleep(0.05)
    finally:
        done.set()
        thread.join(timeout=5)
    assert [x for x in seen["/tf"] if x >= 0] == list(range(count))
    assert seen["/pr2/clusters/points"] and set(seen["/pr2/clusters/points"]) == {points}

    # The stalled client, read at last: it holds at most its backlog plus what the socket
    # buffers held, far fewer than the 120 clouds and 120 transforms sent.
    delivered = 0
    while stalled.receive(2.0) is not None:
        delivered += 1
    assert delivered < count, f"the stalled client was sent {delivered} messages, none dropped"
    # Dropped messages, not dropped: it is still connected (docs/foxglove.md says so).
    assert stalled.ws.state is State.OPEN
