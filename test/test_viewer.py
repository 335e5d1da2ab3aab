"""The live view: its wire format, and the page in a real headless Chromium.

The browser tests start `viewer` as its own process (real DDS between it and the
publisher in this process), load its page in Debian's chromium driven over the
DevTools protocol, and read what the page shows: the counters it updates and the
pixels of a screenshot. With no publisher the same page must show nothing, so the
measurements cannot pass on an empty view.
"""
import base64
import contextlib
import io
import itertools
import json
import shutil
import subprocess
import time
import urllib.request
from pathlib import Path

import numpy as np
import psutil
import pytest
from PIL import Image as PILImage

from cliutil import start_tool
from pr2_tools.viewer import (cloud_frame, decimate, detections_frame, encode_frame, image_frame,
                              image_rgb)

BACKGROUND = np.array([21, 24, 28])   # viewer.js BACKGROUND
START_TIMEOUT = 60.0                  # viewer process up and serving
DATA_TIMEOUT = 60.0                   # DDS discovery + first frames drawn
RAW_POINTS, RAW_MAX_POINTS = 60000, 20000
BOX_POINTS = 1500


# ---- the wire format (no DDS, no browser) ----------------------------------------------

def decode(frame: bytes):
    length = int.from_bytes(frame[:4], "little")
    return json.loads(frame[4:4 + length]), frame[4 + length:], 4 + length


def test_decimate_keeps_every_kth_point_up_to_the_limit():
    xyz = np.arange(600_000 * 3, dtype=np.float32).reshape(-1, 3)
    rgb = np.zeros((600_000, 3), np.uint8)
    kept, kept_rgb, stride = decimate(xyz, rgb, 40_000)
    assert stride == 15 and len(kept) == 40_000 and len(kept_rgb) == 40_000
    np.testing.assert_array_equal(kept[1], xyz[15])
    small = decimate(xyz[:100], rgb[:100], 40_000)
    assert small[2] == 1 and len(small[0]) == 100


def test_cloud_frame_payload_is_aligned_xyz_then_rgb():
    xyz = np.array([[1, 2, 3], [4, 5, 6.5]], np.float32)
    rgb = np.array([[255, 0, 0], [0, 0, 255]], np.uint8)
    header, payload, offset = decode(cloud_frame("objects", xyz, rgb, stride=1))
    assert header == {"kind": "cloud", "layer": "objects", "points": 2, "stride": 1}
    assert offset % 4 == 0   # a Float32Array view on it needs 4-byte alignment
    np.testing.assert_array_equal(np.frombuffer(payload[:24], "<f4").reshape(2, 3), xyz)
    np.testing.assert_array_equal(np.frombuffer(payload[24:], np.uint8).reshape(2, 3), rgb)
    for extra in range(8):   # any header length pads to alignment
        assert decode(encode_frame({"k": "x" * extra}))[2] % 4 == 0


def test_detections_frame_carries_label_confidence_centroid():
    from geometry_msgs.msg import Point
    from pr2_perception_interfaces.msg import DetectedObject, DetectedObjectArray

    msg = DetectedObjectArray(objects=[DetectedObject(label="soap", confidence=0.8712,
                                                      centroid=Point(x=1.0, y=2.0, z=3.0))])
    header, payload, _ = decode(detections_frame(msg))
    assert header == {"kind": "detections",
                      "objects": [{"label": "soap", "confidence": 0.871,
                                   "centroid": [1.0, 2.0, 3.0]}]}
    assert payload == b""


def test_image_rgb_reads_encodings_and_padded_rows():
    from sensor_msgs.msg import Image

    rgb = np.random.default_rng(0).integers(0, 256, (4, 5, 3), dtype=np.uint8)
    padded = np.zeros((4, 16), np.uint8)
    padded[:, :15] = rgb.reshape(4, 15)
    msg = Image(height=4, width=5, encoding="rgb8", step=16, data=padded.tobytes())
    np.testing.assert_array_equal(image_rgb(msg), rgb)
    bgr = Image(height=4, width=5, encoding="bgr8", step=15, data=rgb[:, :, ::-1].tobytes())
    np.testing.assert_array_equal(image_rgb(bgr), rgb)
    mono = Image(height=4, width=5, encoding="mono8", step=5, data=rgb[:, :, 0].tobytes())
    np.testing.assert_array_equal(image_rgb(mono)[:, :, 2], rgb[:, :, 0])
    with pytest.raises(ValueError, match="encoding '16UC1'"):
        image_rgb(Image(height=4, width=5, encoding="16UC1", step=10, data=bytes(40)))
    with pytest.raises(ValueError, match="expected step"):
        image_rgb(Image(height=4, width=5, encoding="rgb8", step=15, data=bytes(30)))


def test_image_frame_is_a_scaled_jpeg():
    header, payload, _ = decode(image_frame(np.zeros((288, 512, 3), np.uint8), 128, 80))
    assert header == {"kind": "image", "width": 128, "height": 72}
    assert PILImage.open(io.BytesIO(payload)).format == "JPEG"


# ---- the page in headless Chromium ------------------------------------------------------

class Browser:
    """Debian's chromium, headless, driven over the DevTools protocol (a WebSocket)."""

    def __init__(self, profile: Path, width=1280, height=800):
        from websockets.sync.client import connect

        executable = shutil.which("chromium")
        assert executable, "chromium is not installed: `make setup` installs it (scripts/setup.sh)"
        profile.mkdir(parents=True, exist_ok=True)
        port_file = profile / "DevToolsActivePort"
        port_file.unlink(missing_ok=True)   # a reused profile's stale port
        # --no-sandbox: Chromium's sandbox refuses to run as root, which tests and CI are.
        self.process = subprocess.Popen(
            [executable, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
             f"--user-data-dir={profile}", "--remote-debugging-port=0",
             f"--window-size={width},{height}", "about:blank"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        self.closing = contextlib.ExitStack()
        self.closing.callback(stop_process_tree, self.process)
        try:
            deadline = time.monotonic() + 30.0
            while not (port_file.exists() and port_file.read_text().strip()):
                assert time.monotonic() < deadline and self.process.poll() is None, \
                    "chromium did not start"
                time.sleep(0.1)
            port = int(port_file.read_text().split()[0])
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=10) as answer:
                page = next(t for t in json.load(answer) if t["type"] == "page")
            self.socket = self.closing.enter_context(
                connect(page["webSocketDebuggerUrl"], max_size=None, open_timeout=10))
        except BaseException:
            self.closing.close()   # no chromium left behind by a failed start
            raise
        self.ids = itertools.count(1)

    def call(self, method, **params):
        call_id = next(self.ids)
        self.socket.send(json.dumps({"id": call_id, "method": method, "params": params}))
        while True:
            reply = json.loads(self.socket.recv(timeout=30))
            if reply.get("id") == call_id:
                assert "error" not in reply, reply["error"]
                return reply["result"]

    def open(self, url):
        self.call("Page.navigate", url=url)

    def evaluate(self, expression):
        result = self.call("Runtime.evaluate", expression=expression, returnByValue=True)
        return result["result"].get("value")

    def screenshot(self) -> np.ndarray:
        png = base64.b64decode(self.call("Page.captureScreenshot", format="png")["data"])
        return np.asarray(PILImage.open(io.BytesIO(png)).convert("RGB"))

    def close(self):
        self.closing.close()   # the DevTools socket, then chromium


def stop_process_tree(process):
    """Terminate `process` and its children, by pid."""
    try:
        children = psutil.Process(process.pid).children(recursive=True)
    except psutil.NoSuchProcess:
        children = []
    for each in [process, *children]:
        try:
            each.terminate()
        except (psutil.NoSuchProcess, ProcessLookupError):
            pass
    try:
        process.wait(timeout=15)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait()
    psutil.wait_procs(children, timeout=5)
    for child in children:
        if child.is_running():
            child.kill()


@pytest.fixture
def viewer(tmp_path):
    """`viewer` in its own process on a free port; yields its URL."""
    process, found = start_tool(
        "viewer", "pr2_tools.viewer",
        ["--ros-args", "-p", "port:=0", "-p", f"raw_max_points:={RAW_MAX_POINTS}"],
        tmp_path / "viewer.log", r"live view at (http://\S+/)", START_TIMEOUT)
    try:
        yield found.group(1)
    finally:
        stop_process_tree(process)


@pytest.fixture
def browser(tmp_path):
    chromium = Browser(tmp_path / "chromium-profile")
    yield chromium
    chromium.close()


def page_state(browser):
    """What the page shows, or None while it is still loading (its elements not there yet)."""
    shown = browser.evaluate("""document.getElementById('status') && JSON.stringify({
        status: document.getElementById('status').textContent,
        drawn: +document.getElementById('points-drawn').textContent,
        frames: +document.body.dataset.frames,
        raw: +document.getElementById('count-raw').textContent,
        objects: +document.getElementById('count-objects').textContent,
        clusters: +document.getElementById('count-clusters').textContent,
        labels: [...document.querySelectorAll('#labels tr')].map(r => r.textContent),
        camera: document.getElementById('camera').naturalWidth,
        canvas: (r => [r.left, r.top, r.width, r.height])(
            document.getElementById('scene').getBoundingClientRect()),
    })""")
    return json.loads(shown) if shown else None


def coloured_pixels(browser, state) -> int:
    """Pixels of the 3-D view that are not its background colour."""
    left, top, width, height = (round(v) for v in state["canvas"])
    view = browser.screenshot()[top:top + height, left:left + width].astype(int)
    return int((np.abs(view - BACKGROUND).sum(axis=2) > 30).sum())


def scene_messages(stamp):
    """A table top (RAW_POINTS points), two boxes on it, their clusters, detections, an image."""
    from geometry_msgs.msg import Point
    from sensor_msgs.msg import Image

    from pr2_perception.ros.pointcloud2 import arrays_to_msg
    from pr2_perception_interfaces.msg import DetectedObject, DetectedObjectArray

    grid = np.stack(np.meshgrid(np.linspace(0.4, 1.0, 300), np.linspace(-0.5, 0.5, 200)), -1)
    table = np.column_stack([grid.reshape(-1, 2), np.full(RAW_POINTS, 0.7)]).astype(np.float32)
    rng = np.random.default_rng(1)
    centres = np.array([[0.7, -0.15, 0.76], [0.7, 0.15, 0.78]], np.float32)
    boxes = [c + rng.uniform(-0.05, 0.05, (BOX_POINTS, 3)).astype(np.float32) for c in centres]
    objects = np.concatenate(boxes)
    raw = np.concatenate([table, objects])[:RAW_POINTS]
    tan = np.broadcast_to(np.array([200, 170, 110], np.uint8), objects.shape)
    cluster_rgb = np.repeat(np.array([[230, 25, 75], [0, 130, 200]], np.uint8), BOX_POINTS, 0)
    clouds = {
        "pr2/world/points": arrays_to_msg(raw, np.full(raw.shape, 120, np.uint8), stamp=stamp),
        "pr2/objects/points": arrays_to_msg(objects, tan, stamp=stamp),
        "pr2/clusters/points": arrays_to_msg(objects, cluster_rgb, stamp=stamp),
    }
    detections = DetectedObjectArray(objects=[
        DetectedObject(label=label, confidence=confidence,
                       centroid=Point(x=float(c[0]), y=float(c[1]), z=float(c[2])))
        for label, confidence, c in [("soap", 0.87, centres[0]), ("biscuits", 0.91, centres[1])]])
    detections.header.frame_id = "world"
    pixels = np.zeros((48, 64, 3), np.uint8)
    pixels[:, :, 0] = np.arange(64, dtype=np.uint8) * 4
    image = Image(height=48, width=64, encoding="rgb8", step=192, data=pixels.tobytes())
    return clouds, detections, image


def test_page_shows_the_live_clouds_labels_and_image(ros, viewer, browser):
    from rclpy.node import Node
    from sensor_msgs.msg import Image, PointCloud2

    from pr2_perception.ros import qos
    from pr2_perception_interfaces.msg import DetectedObjectArray

    node = ros.add(Node("viewer_test_publisher", context=ros.context))
    clouds, detections, image = scene_messages(node.get_clock().now().to_msg())
    cloud_pubs = {topic: node.create_publisher(PointCloud2, topic, qos.CLOUD) for topic in clouds}
    detections_pub = node.create_publisher(DetectedObjectArray, "pr2/detected_objects",
                                           qos.DETECTIONS)
    image_pub = node.create_publisher(Image, "camera/rgb/image_raw", qos.CLOUD)
    browser.open(viewer)

    def everything_shown():
        for topic, msg in clouds.items():
            cloud_pubs[topic].publish(msg)
        detections_pub.publish(detections)
        image_pub.publish(image)
        ros.spin_for(0.3)
        state = page_state(browser) or {}
        done = all(state.get(key) for key in ("raw", "objects", "clusters", "camera")) \
            and len(state["labels"]) == 2
        return state if done else None

    deadline, state = time.monotonic() + DATA_TIMEOUT, None
    while state is None and time.monotonic() < deadline:
        state = everything_shown()
    assert state is not None, f"the page never showed every stream: {page_state(browser)}"
    assert state["status"] == "live" and state["frames"] >= 5
    assert state["raw"] == RAW_MAX_POINTS              # 60000 decimated by a stride of 3
    assert state["objects"] == state["clusters"] == 2 * BOX_POINTS
    # The view is fitted to the objects: all of theirs and the clusters' land on the canvas.
    assert state["drawn"] >= 4 * BOX_POINTS
    assert sorted(state["labels"]) == ["biscuits0.91", "soap0.87"]
    assert state["camera"] == 64
    assert coloured_pixels(browser, state) > 5000


def test_page_without_data_shows_nothing(viewer, browser):
    browser.open(viewer)
    deadline = time.monotonic() + START_TIMEOUT
    while (page_state(browser) or {}).get("status") != "waiting":
        assert time.monotonic() < deadline, page_state(browser)
        time.sleep(0.2)
    time.sleep(3.0)   # long enough for frames to arrive, were anything publishing
    state = page_state(browser)
    assert state["frames"] == state["drawn"] == state["raw"] == state["objects"] == 0
    assert state["labels"] == [] and state["camera"] == 0
    assert coloured_pixels(browser, state) == 0
