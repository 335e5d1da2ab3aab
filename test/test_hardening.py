"""The safety net, unknown and wrong-typed parameters, stale pick requests and ~/run
from another process."""
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
from std_srvs.srv import Trigger

from pr2_perception.cloud import Cloud
from pr2_perception.nodes.cluster_node import ClusterNode
from pr2_perception.ros.pointcloud2 import cloud_to_msg
from pr2_pick_place.results import PickReason, PickResult
from rosutil import overrides

pytestmark = pytest.mark.dds


def objects_cloud():
    """Two boxes of points above the table, as the filter gives them (weights > 0)."""
    rng = np.random.default_rng(0)
    xyz = np.concatenate([rng.uniform((0.5, -0.1, 0.62), (0.55, -0.05, 0.7), (400, 3)),
                          rng.uniform((0.6, 0.1, 0.62), (0.65, 0.15, 0.7), (400, 3))]).astype(np.float32)
    return Cloud(xyz, np.full((800, 3), 200, np.uint8), np.ones(800, np.float32))


def test_the_safety_net_survives_a_warning_logged_before(ros, monkeypatch, capfd):
    """A warning, then a zero-weight cloud, then an unexpected error: each one line, and the
    node goes on with the next message (rclpy refused an error from the warning's call site)."""
    from pr2_perception.nodes import cluster_node as cluster_module

    node = ros.add(ClusterNode(context=ros.context))
    published = []
    monkeypatch.setattr(node.clusters_pub, "publish", lambda msg, **_: published.append(msg))
    node.on_cloud(cloud_to_msg(Cloud.empty()))  # a warning: no clusters
    zero = objects_cloud()
    node.on_cloud(cloud_to_msg(Cloud(zero.xyz, zero.rgb, np.zeros(len(zero), np.float32))))
    real = cluster_module.cluster_objects
    monkeypatch.setattr(cluster_module, "cluster_objects",
                        lambda cloud, params: (_ for _ in ()).throw(RuntimeError("simulated bug")))
    node.on_cloud(cloud_to_msg(objects_cloud()))
    monkeypatch.setattr(cluster_module, "cluster_objects", real)
    node.on_cloud(cloud_to_msg(objects_cloud()))
    assert [len(array.objects) for array in published] == [0, 2]
    err = capfd.readouterr().err
    assert "'weight' field must be a finite number > 0 for every point; 800 of 800 are not" in err
    assert err.count("RuntimeError: simulated bug") == 1 and "Traceback" not in err


def test_unknown_parameter_names_are_warned_about_once_by_every_node(ros, capfd):
    from pr2_perception.nodes.classifier_node import ClassifierNode
    from pr2_perception.nodes.filter_node import FilterNode
    from pr2_pick_place.nodes.mover_node import MoverNode

    for node_class in (FilterNode, ClusterNode, ClassifierNode, MoverNode):
        ros.add(node_class(context=ros.context, parameter_overrides=overrides(
            voxel_lef=0.01, stable_frame=3, model="")))
    lines = [line for line in capfd.readouterr().err.splitlines() if "unknown parameter" in line]
    assert len(lines) == 4, lines
    for line in lines[:3]:
        assert "ignoring unknown parameter(s) model, stable_frame, voxel_lef" in line or (
            "ignoring unknown parameter(s) stable_frame, voxel_lef" in line)
    assert "ignoring unknown parameter(s) stable_frame, voxel_lef:" in lines[3]


def command(node):
    """The node's console script, as `ros2 run <package> <node>` starts it."""
    from pathlib import Path

    return str(Path(sys.executable).parent / node)


@pytest.mark.parametrize("node, argument, line", [
    ("mover_node", "stable_frames:=three", "parameter stable_frames = 'three' is not allowed: it must "
                                           "be an integer from 1 to 100"),
    ("mover_node", "stable_frames:=0", "parameter stable_frames = 0 is not allowed"),
    ("mover_node", "test_scene_num:=one", "parameter test_scene_num = 'one' is not allowed: it must "
                                          "be an integer"),
    ("mover_node", "pick_list.objects:=soap", "parameter pick_list.objects = 'soap' is not allowed: "
                                              "it must be a list of strings"),
    ("mover_node", "workspace_z:=[1.0]", "workspace_z must be [min, max], got [1.0]"),
    ("filter_node", "voxel_leaf:=fine", "parameter voxel_leaf = 'fine' is not allowed"),
    ("cluster_node", "cluster_min_size:=many", "parameter cluster_min_size = 'many' is not allowed"),
    ("classifier_node", "feature_colour_space:=5", "parameter feature_colour_space = 5 is not allowed: "
                                                   "it must be a string"),
    ("tabletop_sim", "rate:=100", "parameter rate = 100 is not allowed: it must be a number with a "
                                  "decimal point from 0.1 to 60.0"),
    ("tabletop_sim", "seed:=abc", "parameter seed = 'abc' is not allowed: it must be an integer"),
])
def test_a_wrong_typed_parameter_is_one_line_and_exit_1(node, argument, line):
    run = subprocess.run([command(node), "--ros-args", "-p", argument],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 1, run.stderr
    assert "Traceback" not in run.stderr
    last = run.stderr.strip().splitlines()[-1]
    assert last.startswith(f"[ERROR] {node}: ") and line in last, run.stderr


class SlowSim:
    """Stands in for the Simulator: each pick-place takes `seconds`."""

    def __init__(self, seconds):
        self.seconds, self.ran = seconds, []

    def pick_place(self, name, arm, pick, place, real_time_factor=None):
        time.sleep(self.seconds)
        self.ran.append(name)
        return PickResult(PickReason.PLACED, "placed")


def test_a_request_that_waited_longer_than_max_request_age_is_refused_as_stale():
    from pr2_sim.pick_place import RequestQueue

    sim = SlowSim(0.4)
    picks = RequestQueue(sim)
    answers = {}
    finished = threading.Event()

    def done(name):
        def record(result):
            answers[name] = result
            if len(answers) == 3:
                finished.set()
        return record

    # "abandoned" waits ~0.4 s behind "first": longer than 0.2 s. "late" comes after both.
    picks.submit(done("first"), "first", "right", (0, 0, 0), (0, 0, 0), max_wait=0.2)
    picks.submit(done("abandoned"), "abandoned", "right", (0, 0, 0), (0, 0, 0), max_wait=0.2)
    time.sleep(0.6)
    picks.submit(done("late"), "late", "right", (0, 0, 0), (0, 0, 0), max_wait=0.2)
    assert finished.wait(5.0)
    picks.close()
    assert sim.ran == ["first", "late"]
    assert answers["first"].success and answers["late"].message == "placed"
    assert answers["abandoned"].reason is PickReason.STALE and not answers["abandoned"].success
    assert "max_request_age 0.2 s" in answers["abandoned"].message


def test_run_service_works_from_another_process(ros, tmp_path):
    """~/run as `ros2 service call /mover_node/run std_srvs/srv/Trigger` would call it: the
    mover runs as its own command, the client is this test's process."""
    mover = subprocess.Popen(
        [command("mover_node"), "--ros-args",
         "-p", f"output_dir:={tmp_path}", "-p", "model:=''", "-p", "test_scene_num:=1",
         "-p", "pick_list.objects:=[soap]", "-p", "pick_list.groups:=[red]",
         "-p", "dropbox.arms:=[left]", "-p", "dropbox.groups:=[red]",
         "-p", "dropbox.positions:=[0.0, 0.71, 0.605]"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        from rclpy.node import Node

        client = ros.add(Node("caller", context=ros.context)).create_client(Trigger, "/mover_node/run")
        assert ros.spin_until(client.service_is_ready, timeout_s=30)
        # Ready means the server reads requests; its reply writer may not have matched this
        # client's reader yet, and DDS drops a reply with no matched reader: a first call can
        # go unanswered, so it is asked again (the mover answers every call the same way).
        for _ in range(3):
            future = client.call_async(Trigger.Request())
            if ros.spin_until(future.done, timeout_s=10):
                break
        assert future.done()
        assert future.result().success and future.result().message == "waiting for stable detections"
    finally:
        mover.terminate()
        out, err = mover.communicate(timeout=20)
    assert mover.returncode == 0, err
    assert "Traceback" not in err
