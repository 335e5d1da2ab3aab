"""viewer: watch the robot's world live in a browser on this machine, with no internet.

    viewer                                   # then open http://127.0.0.1:8090/
    viewer --ros-args -p port:=8091 -p raw_max_points:=60000

A node that subscribes to the clouds, the detections and the camera image, and a
small web server (one port, the `websockets` library) that hands the browser a page
of our own (``viewer_page/``) plus a WebSocket carrying the newest frame of each:

  pr2/world/points      the raw camera cloud, decimated to at most ``raw_max_points``
                        (a 1024x576 frame plus its noise copy is ~600k points, 9 MB
                        in our wire format; every 15th point is ~40k, 0.6 MB)
  pr2/objects/points    the filter's object points (all of them)
  pr2/clusters/points   the clusters, coloured one colour per cluster by cluster_node
  pr2/detected_objects  label + confidence at each centroid
  camera/rgb/image_raw  the camera image, scaled to ``image_width`` and sent as JPEG

The page draws the points on a 2-D canvas with its own perspective projection, so it
needs neither WebGL nor anything from the network. Why our own page: Rerun's bundled
web viewer (rerun-sdk 0.41) did not get past "Loading Application Bundle" in headless
Chromium and adds ~660 MB to the venv; the Foxglove app that the Foxglove SDK's
server talks to is a hosted page or a desktop download, neither reachable offline.

Names are relative, so ``--ros-args -r __ns:=/robot1`` watches a namespaced robot.
Only the newest frame of each stream is kept and sent: a slow browser skips frames
instead of queueing them.
"""
from __future__ import annotations

import io
import json
import socket
import threading
from http import HTTPStatus
from pathlib import Path

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import Image, PointCloud2

from pr2_perception.ros import qos
from pr2_perception.ros.diagnostics import ThrottledWarning, guarded
from pr2_perception.ros.params import Param, declare_all
from pr2_perception.ros.pointcloud2 import msg_to_arrays
from pr2_perception.ros.process import spin_node
from pr2_perception_interfaces.msg import DetectedObjectArray

PAGE_DIR = Path(__file__).with_name("viewer_page")
PAGE_FILES = {"/": ("index.html", "text/html; charset=utf-8"),
              "/viewer.js": ("viewer.js", "text/javascript; charset=utf-8")}
SOCKET_PATH = "/stream"
# Cloud topics -> the page's layer names, drawn in this order (later on top).
CLOUD_TOPICS = {"pr2/world/points": "raw", "pr2/objects/points": "objects",
                "pr2/clusters/points": "clusters"}
DETECTIONS_TOPIC = "pr2/detected_objects"
IMAGE_TOPIC = "camera/rgb/image_raw"
GREY = np.array([160, 160, 160], np.uint8)

PARAMS = [
    Param("host", "127.0.0.1", "address the web server listens on (127.0.0.1: this machine only)",
          read_only=True),
    Param("port", 8090, "web server port (0: any free port, printed at start)", 0, 65535,
          read_only=True),
    Param("raw_max_points", 40000, "the raw cloud is decimated to at most this many points "
                                   "(every k-th point) before it is sent", 1000, 2_000_000),
    Param("image_width", 320, "the camera image is scaled to this width before it is sent",
          32, 4096),
    Param("jpeg_quality", 80, "JPEG quality of the camera image", 10, 95),
]


def decimate(xyz: np.ndarray, rgb: np.ndarray, max_points: int):
    """Every k-th point, k the smallest stride that leaves at most ``max_points``.

    A stride keeps the camera's row-major order evenly sampled over the whole image,
    which a random subset does too but not reproducibly frame to frame (the view
    would shimmer)."""
    stride = -(-len(xyz) // max_points) if len(xyz) > max_points else 1
    return xyz[::stride], rgb[::stride], stride


def encode_frame(header: dict, payload: bytes = b"") -> bytes:
    """One binary WebSocket message: uint32 header length, JSON header, payload.

    The JSON is padded with spaces to a multiple of 4 bytes so that the page can
    view the payload's float32 block in place (a Float32Array needs 4-byte alignment).
    """
    text = json.dumps(header, separators=(",", ":")).encode()
    text += b" " * (-(4 + len(text)) % 4)
    return len(text).to_bytes(4, "little") + text + payload


def cloud_frame(layer: str, xyz: np.ndarray, rgb: np.ndarray, **extra) -> bytes:
    """A cloud as float32 x, y, z for every point, then uint8 r, g, b for every point."""
    xyz = np.ascontiguousarray(xyz, "<f4")
    rgb = np.ascontiguousarray(rgb, np.uint8)
    return encode_frame({"kind": "cloud", "layer": layer, "points": len(xyz), **extra},
                        xyz.tobytes() + rgb.tobytes())


def detections_frame(msg: DetectedObjectArray) -> bytes:
    objects = [{"label": o.label, "confidence": round(float(o.confidence), 3),
                "centroid": [o.centroid.x, o.centroid.y, o.centroid.z]} for o in msg.objects]
    return encode_frame({"kind": "detections", "objects": objects})


def image_rgb(msg: Image) -> np.ndarray:
    """(height, width, 3) uint8 from an rgb8, bgr8, rgba8, bgra8 or mono8 Image."""
    channels = {"rgb8": 3, "bgr8": 3, "rgba8": 4, "bgra8": 4, "mono8": 1}.get(msg.encoding)
    if channels is None:
        raise ValueError(f"image encoding {msg.encoding!r} is not shown (rgb8, bgr8, rgba8, "
                         f"bgra8 or mono8 are)")
    height, width, step = int(msg.height), int(msg.width), int(msg.step)
    buffer = np.frombuffer(msg.data, np.uint8)
    if buffer.size < step * height or step < width * channels:
        raise ValueError(f"image data has {buffer.size} bytes, expected step * height = "
                         f"{step} * {height} with step >= {width * channels}")
    pixels = buffer[:step * height].reshape(height, step)[:, :width * channels]
    pixels = pixels.reshape(height, width, channels)
    if channels == 1:
        return np.repeat(pixels, 3, axis=2)
    return pixels[:, :, 2::-1] if msg.encoding.startswith("bgr") else pixels[:, :, :3]


def image_frame(rgb: np.ndarray, width: int, quality: int) -> bytes:
    from PIL import Image as PILImage

    picture = PILImage.fromarray(np.ascontiguousarray(rgb))
    if picture.width > width:
        picture = picture.resize((width, max(1, round(picture.height * width / picture.width))))
    jpeg = io.BytesIO()
    picture.save(jpeg, "JPEG", quality=quality)
    return encode_frame({"kind": "image", "width": picture.width, "height": picture.height},
                        jpeg.getvalue())


class LatestFrames:
    """The newest encoded frame of each stream, and a version counter to wait on.

    ROS callbacks put frames (executor thread); each browser connection's thread sends
    whatever changed since it last looked, so a slow browser skips frames."""

    def __init__(self):
        self.changed = threading.Condition()
        self.frames: dict[str, tuple[int, bytes]] = {}
        self.version = 0
        self.closed = False

    def put(self, stream: str, frame: bytes) -> None:
        with self.changed:
            self.version += 1
            self.frames[stream] = (self.version, frame)
            self.changed.notify_all()

    def newer_than(self, seen: int, timeout: float):
        """``(version, [frames newer than seen])`` once there are any (or after timeout)."""
        with self.changed:
            self.changed.wait_for(lambda: self.version > seen or self.closed, timeout)
            return self.version, [frame for version, frame in self.frames.values()
                                  if version > seen]

    def close(self) -> None:
        with self.changed:
            self.closed = True
            self.changed.notify_all()


class WebServer:
    """The page and the frame stream on one port, each browser served by its own thread."""

    def __init__(self, frames: LatestFrames, host: str, port: int):
        from websockets.sync.server import serve

        self.frames = frames
        self.connections: set = set()  # the browsers being served, to cut off on close
        # No per-message compression: deflating 0.6 MB of floats per frame costs more CPU
        # on two cores than the loopback saves.
        try:
            self.server = serve(self.handle, host, port, process_request=self.serve_page,
                                compression=None, max_size=None)
        except OSError as error:  # spin_node reports a ValueError in one line
            raise ValueError(f"viewer cannot listen on {host}:{port}: {error.strerror} "
                             f"(choose another with --ros-args -p port:=N)") from None
        self.port = self.server.socket.getsockname()[1]
        self.thread = threading.Thread(target=self.server.serve_forever, name="viewer-web",
                                       daemon=True)
        self.thread.start()

    def serve_page(self, connection, request):
        from websockets.datastructures import Headers
        from websockets.http11 import Response

        path = request.path.split("?", 1)[0]
        if path == SOCKET_PATH:
            return None  # go on with the WebSocket handshake
        if path not in PAGE_FILES:
            return connection.respond(HTTPStatus.NOT_FOUND, f"no such page: {path}\n")
        name, content_type = PAGE_FILES[path]
        body = (PAGE_DIR / name).read_bytes()
        headers = Headers([("Content-Type", content_type), ("Content-Length", str(len(body))),
                           ("Cache-Control", "no-store"), ("Connection", "close")])
        return Response(HTTPStatus.OK, "OK", headers, body)

    def handle(self, connection) -> None:
        from websockets.exceptions import ConnectionClosed

        seen = 0
        self.connections.add(connection)
        try:
            while not self.frames.closed:
                seen, ready = self.frames.newer_than(seen, timeout=1.0)
                for frame in ready:
                    connection.send(frame)
        except (ConnectionClosed, OSError):
            pass  # the tab was closed or reloaded, or close() cut it off
        finally:
            self.connections.discard(connection)

    def close(self) -> None:
        self.frames.close()
        # A send to a slow browser blocks until its socket drains, and the server's handler
        # threads are joined at exit: cut every connection off so that Ctrl-C never waits.
        for connection in list(self.connections):
            try:
                connection.socket.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
        self.server.shutdown()
        self.thread.join(timeout=5.0)


class ViewerNode(Node):
    def __init__(self, **kwargs):
        super().__init__("viewer", **kwargs)
        self.params = declare_all(self, PARAMS)
        self.warn = ThrottledWarning(self)
        self.frames = LatestFrames()
        for topic, layer in CLOUD_TOPICS.items():
            # Any reliability: our clouds are reliable, a camera driver's best effort.
            qos.AnyReliabilitySubscription(self, PointCloud2, topic,
                                           self.cloud_callback(topic, layer))
        self.create_subscription(DetectedObjectArray, DETECTIONS_TOPIC, self.on_detections,
                                 qos.DETECTIONS)
        qos.AnyReliabilitySubscription(self, Image, IMAGE_TOPIC, self.on_image)
        self.web = WebServer(self.frames, self.params["host"], self.params["port"])
        self.url = f"http://{self.params['host']}:{self.web.port}/"
        self.get_logger().info(f"live view at {self.url} (raw cloud decimated to at most "
                               f"{self.params['raw_max_points']} points)")

    def cloud_callback(self, topic: str, layer: str):
        @guarded(topic)
        def on_cloud(node, msg):
            node.show_cloud(msg, layer)
        return lambda msg: on_cloud(self, msg)

    def show_cloud(self, msg: PointCloud2, layer: str) -> None:
        try:
            xyz, rgb = msg_to_arrays(msg)
        except ValueError as error:
            self.warn(f"malformed:{layer}", f"not showing a malformed {layer} cloud: {error}")
            return
        if rgb is None:
            rgb = np.broadcast_to(GREY, xyz.shape)
        stride = 1
        if layer == "raw":
            xyz, rgb, stride = decimate(xyz, rgb, self.params["raw_max_points"])
        self.frames.put(layer, cloud_frame(layer, xyz, rgb, stride=stride,
                                           frame_id=msg.header.frame_id))

    @guarded(DETECTIONS_TOPIC)
    def on_detections(self, msg: DetectedObjectArray) -> None:
        self.frames.put("detections", detections_frame(msg))

    @guarded(IMAGE_TOPIC)
    def on_image(self, msg: Image) -> None:
        try:
            rgb = image_rgb(msg)
        except ValueError as error:
            self.warn("image", f"not showing the camera image: {error}")
            return
        self.frames.put("image", image_frame(rgb, self.params["image_width"],
                                             self.params["jpeg_quality"]))

    def destroy_node(self):
        self.web.close()
        return super().destroy_node()


def main(args=None) -> int:
    return spin_node(ViewerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
