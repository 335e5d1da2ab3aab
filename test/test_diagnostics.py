"""/diagnostics: each node's status, as diagnostic_updater publishes it.

A node fed good clouds is OK with its frame rate and stage times; the same node fed clouds
it must drop goes WARN naming why and counts the dropped messages; with no input at all it
is STALE; a classifier without a model is ERROR. The rules themselves (NodeDiagnostics)
are checked without DDS first.
"""
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node
from rclpy.qos import QoSProfile
from sensor_msgs.msg import PointCloud2

from pr2_perception.cloud import Cloud
from pr2_perception.nodes.classifier_node import ClassifierNode
from pr2_perception.nodes.cluster_node import ClusterNode
from pr2_perception.ros import qos
from pr2_perception.ros.diagnostics import NodeDiagnostics, StageClock, ThrottledWarning
from pr2_perception.ros.pointcloud2 import cloud_to_msg
from rosutil import overrides


def values(status: DiagnosticStatus) -> dict:
    return {kv.key: kv.value for kv in status.values}


class Listener:
    """Collects /diagnostics; ``latest(name)`` is a status's newest report."""

    def __init__(self, ros):
        self.node = ros.add(Node("diagnostics_probe", context=ros.context))
        self.statuses = []
        self.node.create_subscription(DiagnosticArray, "/diagnostics",
                                      lambda msg: self.statuses.extend(msg.status), QoSProfile(depth=50))

    def latest(self, name):
        mine = [s for s in self.statuses if s.name == name]
        return mine[-1] if mine else None


def object_points() -> PointCloud2:
    """Three coloured boxes of points above a table at z = 0.75: what the filter sends."""
    rng = np.random.default_rng(0)
    centres = np.array([[0.6, -0.2, 0.8], [0.6, 0.0, 0.8], [0.6, 0.2, 0.8]])
    xyz = np.concatenate([c + rng.uniform(-0.03, 0.03, (400, 3)) for c in centres])
    rgb = np.repeat(np.array([[200, 30, 30], [30, 200, 30], [30, 30, 200]], np.uint8), 400, axis=0)
    return cloud_to_msg(Cloud(xyz.astype(np.float32), rgb), frame_id="world")


def colourless(msg: PointCloud2) -> PointCloud2:
    bad = PointCloud2(header=msg.header, height=msg.height, width=msg.width, is_dense=msg.is_dense,
                      is_bigendian=msg.is_bigendian, point_step=msg.point_step, row_step=msg.row_step,
                      data=msg.data)
    bad.fields = [f for f in msg.fields if f.name in ("x", "y", "z")]
    return bad


# -- the rules, no DDS --------------------------------------------------------------
def test_the_status_is_stale_then_ok_with_a_rate_then_warn_then_error(ros):
    node = ros.add(Node("rules_probe", context=ros.context))
    diagnostics = NodeDiagnostics(node, "task", input_topic="in", hold_s=0.3, stale_after_s=0.3)
    assert diagnostics.name == "rules_probe: task"  # diagnostic_updater's "<node>: <task>"
    first = diagnostics.status(reset=True)
    assert first.level == DiagnosticStatus.STALE and "no message on /in yet" in first.message

    for _ in range(5):
        clock = StageClock()
        with clock("work"):
            time.sleep(0.002)
        diagnostics.frame(clock)
    healthy = diagnostics.status(reset=True)
    assert healthy.level == DiagnosticStatus.OK, healthy.message
    assert float(values(healthy)["frame rate (Hz)"]) > 0 and values(healthy)["frames"] == "5"
    assert float(values(healthy)["work (ms)"]) >= 2.0
    assert float(values(healthy)["total (ms)"]) >= float(values(healthy)["work (ms)"])
    assert healthy.hardware_id == "none"

    warn = ThrottledWarning(node, report=diagnostics.problem)
    warn("bad", "dropping a bad message: it is bad", dropped=True)
    warn("bad", "dropping a bad message: it is bad", dropped=True)  # throttled in the log, counted here
    warned = diagnostics.status()
    assert warned.level == DiagnosticStatus.WARN and warned.message == "dropping a bad message: it is bad"
    assert values(warned)["dropped messages"] == "2" and values(warned)["warnings"] == "2"
    warn("broken", "it broke", error=True)
    assert diagnostics.status().level == DiagnosticStatus.ERROR
    assert diagnostics.status().message == "it broke"

    time.sleep(0.4)  # past hold_s and stale_after_s: the problems are over, the input too
    quiet = diagnostics.status()
    assert quiet.level == DiagnosticStatus.STALE and "for 0 s" in quiet.message


def test_the_status_name_carries_the_namespace(ros):
    node = ros.add(Node("rules_probe", namespace="/robot1", context=ros.context))
    diagnostics = NodeDiagnostics(node, "task", input_topic="pr2/clusters")
    assert diagnostics.name == "robot1/rules_probe: task"
    assert values(diagnostics.status())["input"] == "/robot1/pr2/clusters"
    assert diagnostics.publisher.topic_name == "/diagnostics"  # never namespaced: the monitors read it


# -- live nodes ----------------------------------------------------------------------
@pytest.mark.dds
def test_a_healthy_cluster_node_is_ok_with_its_rate_and_a_fed_badly_one_warns_why(ros):
    ros.add(ClusterNode(context=ros.context))
    listener = Listener(ros)
    publisher = listener.node.create_publisher(PointCloud2, "/pr2/objects/points", qos.CLOUD)
    name = "cluster_node: clustering"
    assert ros.spin_until(lambda: listener.latest(name) is not None, timeout_s=10)
    assert listener.latest(name).level == DiagnosticStatus.STALE  # nothing received yet
    assert ros.spin_until(lambda: publisher.get_subscription_count() > 0)

    good = object_points()

    def feed(msg, seconds):
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            publisher.publish(msg)
            ros.spin_for(0.1)

    feed(good, 2.5)
    healthy = listener.latest(name)
    assert healthy.level == DiagnosticStatus.OK, healthy.message
    assert "frames/s" in healthy.message
    assert float(values(healthy)["frame rate (Hz)"]) > 1.0
    assert "cluster (ms)" in values(healthy) and values(healthy)["dropped messages"] == "0"

    feed(colourless(good), 2.5)
    warned = listener.latest(name)
    assert warned.level == DiagnosticStatus.WARN
    assert "without colour" in warned.message and "/pr2/objects/points" in warned.message
    assert int(values(warned)["dropped messages"]) >= 5


@pytest.mark.dds
def test_a_classifier_without_a_model_reports_error_with_the_reason(ros, tmp_path):
    ros.add(ClassifierNode(context=ros.context, parameter_overrides=overrides(
        model_path=str(tmp_path / "missing.skops"))))
    listener = Listener(ros)
    name = "classifier_node: recognition"
    assert ros.spin_until(lambda: listener.latest(name) is not None, timeout_s=10)
    status = listener.latest(name)
    assert status.level == DiagnosticStatus.ERROR
    assert "missing.skops" in status.message and "unknown" in status.message
