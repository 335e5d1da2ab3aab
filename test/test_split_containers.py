"""The perception graph split between two containers (bringup side:=camera / side:=perception):
the filter's frames reach the cluster node in the other process although a node beside the
chain (the collision map) works on every frame in the same process.

The camera's side is a real second process publishing frames; the perception side is this
process's pipeline executor (perception_container --executor pipeline) with the nodes in
bringup's order.
"""
import os
import select
import subprocess
import sys
import textwrap
import threading
import time

import pytest
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from std_msgs.msg import Header

from pr2_perception.nodes.container import spin_downstream_first, spin_order
from pr2_perception.ros import intra_process, qos

pytestmark = pytest.mark.dds
FRAMES, SIDE = "/split/frames", "/split/side"
FRAME_COUNT = 20
# The camera side's frame period, and the side node's work on each of its messages: longer
# than its own message period (it always has one ready, as the collision map with the
# filter's table cloud on a loaded machine) and shorter than a frame period.
FRAME_PERIOD, SIDE_PERIOD, SIDE_WORK = 0.2, 0.1, 0.16


def test_the_nodes_beside_the_chain_run_after_its_stages_and_before_the_filter():
    def ordered(names):
        return [names[i] for i in spin_order(names)]

    # Run last .. run first (spin_downstream_first polls the end of the list first).
    assert ordered(["cluster", "classifier", "collision_map"]) == ["collision_map", "cluster", "classifier"]
    assert ordered(["filter", "cluster", "classifier", "collision_map"]) == \
        ["filter", "collision_map", "cluster", "classifier"]
    assert ordered(["classifier", "mine", "filter", "cluster"]) == ["filter", "mine", "cluster", "classifier"]


def test_every_frame_of_the_camera_process_reaches_the_cluster_node(tmp_path):
    script = tmp_path / "camera_side.py"
    script.write_text(textwrap.dedent(f"""
        import time, rclpy
        from rclpy.node import Node
        from std_msgs.msg import Header
        from pr2_perception.ros import qos
        rclpy.init()
        node = Node("camera_side")
        frames = node.create_publisher(Header, "{FRAMES}", qos.CLOUD)
        side = node.create_publisher(Header, "{SIDE}", qos.CLOUD)
        while frames.get_subscription_count() < 1 or side.get_subscription_count() < 1:
            time.sleep(0.05)
        time.sleep(0.5)  # both readers matched the writers too
        for tick in range({FRAME_COUNT} * 2):
            side.publish(Header(frame_id="table"))
            if tick % 2 == 0:
                frames.publish(Header(frame_id=str(tick // 2)))
            time.sleep({SIDE_PERIOD})
        time.sleep(0.5)
        print("done", flush=True)
    """))
    camera = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True,
                              env=dict(os.environ))
    context = rclpy.Context()
    rclpy.init(context=context)
    executor = SingleThreadedExecutor(context=context)
    names = ["cluster", "collision_map"]  # bringup side:=perception's order
    cluster = Node("cluster_node", context=context)
    side = Node("collision_map_node", context=context)
    got = []
    intra_process.Subscription(cluster, Header, FRAMES, lambda msg: got.append(int(msg.frame_id)), qos.CLOUD)
    side.create_subscription(Header, SIDE, lambda msg: time.sleep(SIDE_WORK), qos.CLOUD)
    nodes = [cluster, side]
    for node in nodes:
        executor.add_node(node)

    def spin():
        try:
            spin_downstream_first(executor, [nodes[i] for i in spin_order(names)])
        except ExternalShutdownException:  # the context is shut down below: the end of the run
            pass

    spinner = threading.Thread(target=spin)
    spinner.start()
    try:
        ready, _, _ = select.select([camera.stdout], [], [], 60.0)
        assert ready and camera.stdout.readline().strip() == "done", "the camera-side process did not finish"
    finally:
        camera.terminate()
        camera.wait(timeout=10)
        rclpy.try_shutdown(context=context)
        spinner.join(timeout=10)
        intra_process.release(cluster)
        for node in nodes:
            node.destroy_node()
        executor.shutdown()
    # A frame is lost only when the cluster node's newest-frame-only input is replaced before
    # it runs; with the side node run first (bringup's order as loaded) 15 of 20 arrived here.
    # Up to two may go to scheduling pauses longer than a frame period on a loaded machine.
    assert len(got) >= FRAME_COUNT - 2, f"the cluster node got frames {got} of {FRAME_COUNT}"
    assert got == sorted(set(got))
