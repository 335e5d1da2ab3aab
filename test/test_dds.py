"""Our interfaces over the real Fast DDS middleware: in one process and across two."""
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rclpy.node import Node

from pr2_perception.ros import qos
from pr2_perception_interfaces.msg import DetectedObject, DetectedObjectArray
from pr2_perception_interfaces.srv import PickPlace

sys.path.insert(0, str(Path(__file__).parent / "peers"))
from dds_peer import xyz_cloud  # noqa: E402

pytestmark = pytest.mark.dds
PEER = Path(__file__).parent / "peers" / "dds_peer.py"


def pick_request(name, arm):
    request = PickPlace.Request()
    request.test_scene_num.data = 1
    request.object_name.data = name
    request.arm_name.data = arm
    request.pick_pose.position.x = 0.5
    request.place_pose.position.y = -0.71
    return request


def test_two_nodes_exchange_objects_and_call_pick_place(ros):
    talker = ros.add(Node("talker", context=ros.context))
    listener = ros.add(Node("listener", context=ros.context))

    received = []
    listener.create_subscription(DetectedObjectArray, "/test/objects", received.append, qos.CLOUD)
    publisher = talker.create_publisher(DetectedObjectArray, "/test/objects", qos.CLOUD)

    asked = []

    def on_pick(request, response):
        asked.append((request.object_name.data, request.arm_name.data))
        response.success = request.object_name.data == "soap"
        return response

    talker.create_service(PickPlace, "/pick_place_routine", on_pick)
    client = listener.create_client(PickPlace, "/pick_place_routine")

    sent = DetectedObjectArray()
    sent.header.frame_id = "world"
    sent.objects = [DetectedObject(label="soap", confidence=0.9, cloud=xyz_cloud(1000))]
    sent.objects[0].centroid.x = 0.56
    assert ros.spin_until(lambda: publisher.get_subscription_count() > 0)
    publisher.publish(sent)
    assert ros.spin_until(lambda: received)

    got = received[0]
    assert got.header.frame_id == "world"
    assert [o.label for o in got.objects] == ["soap"]
    assert got.objects[0].centroid.x == pytest.approx(0.56)
    cloud = got.objects[0].cloud
    assert (cloud.width, cloud.point_step) == (1000, 12)
    xyz = np.frombuffer(bytes(cloud.data), dtype=np.float32).reshape(-1, 3)
    np.testing.assert_array_equal(xyz, np.arange(3000, dtype=np.float32).reshape(-1, 3))

    assert client.wait_for_service(timeout_sec=5.0)
    good = client.call_async(pick_request("soap", "right"))
    bad = client.call_async(pick_request("book", "left"))
    assert ros.spin_until(lambda: good.done() and bad.done())
    assert good.result().success is True
    assert bad.result().success is False
    assert asked == [("soap", "right"), ("book", "left")]


@pytest.mark.parametrize("n_points", [1000, 640_000], ids=["small", "full_size_cloud"])
def test_across_two_processes(ros, n_points):
    """A separate process is how nodes on different machines talk; 640k points is a full camera cloud."""
    peer = subprocess.Popen([sys.executable, str(PEER), str(n_points)])
    try:
        node = ros.add(Node("cross_process_test", context=ros.context))
        received = []
        node.create_subscription(DetectedObjectArray, "/peer/objects", received.append, qos.CLOUD)
        assert ros.spin_until(lambda: len(received) >= 3, timeout_s=30.0), "no clouds from the peer"
        cloud = received[-1].objects[0].cloud
        assert cloud.width == n_points
        assert len(cloud.data) == 12 * n_points
        tail = np.frombuffer(bytes(cloud.data[-12:]), dtype=np.float32)
        np.testing.assert_array_equal(tail, np.arange(3 * n_points - 3, 3 * n_points, dtype=np.float32))

        client = node.create_client(PickPlace, "/pick_place_routine")
        assert client.wait_for_service(timeout_sec=10.0)
        future = client.call_async(pick_request("soap", "right"))
        assert ros.spin_until(future.done)
        assert future.result().success is True
        future = client.call_async(pick_request("soap", "left"))
        assert ros.spin_until(future.done)
        assert future.result().success is False
    finally:
        peer.terminate()
        peer.wait(timeout=10)
