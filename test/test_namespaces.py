"""Namespaces: every name is relative, so `bringup ns:=robot1` runs a whole graph
under /robot1, and two complete graphs (two simulators, two pipelines, two movers) share
one domain without crossing: each mover picks its own scene in its own simulator.
"""
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from pr2_tools.bringup import DEFAULTS, graph_commands

BIN = Path(sys.executable).parent
SCENE_1_OBJECTS = ["biscuits", "soap", "soap2"]  # config/pick_list_1.yaml, in order
RUN_TIMEOUT = 110.0  # both graphs up, recognised, three picks each, on two shared cores


def test_a_namespaced_graph_puts_every_process_and_params_file_under_the_namespace(tmp_path):
    commands = graph_commands(dict(DEFAULTS, scene="test1", ns="/robot1/"), tmp_path)
    assert [Path(c[0]).name for c in commands] == ["tabletop_sim", "perception_container", "mover_node"]
    for command in commands:
        assert command[-2:] == ["-r", "__ns:=/robot1"], command
    # rcl matches a file's `mover_node:` to /mover_node only: the copies nest it under robot1.
    mover = commands[-1]
    files = [Path(mover[i + 1]) for i, arg in enumerate(mover) if arg == "--params-file"]
    assert [f.parent for f in files] == [tmp_path, tmp_path]
    pick_list = yaml.safe_load(files[0].read_text())
    assert list(pick_list) == ["robot1"] and pick_list["robot1"]["mover_node"]["ros__parameters"][
        "test_scene_num"] == 1
    container = commands[1]
    overrides = [Path(container[i + 1]) for i, arg in enumerate(container) if arg == "--params-file"]
    assert {"filter_node", "cluster_node", "classifier_node"} <= set(
        yaml.safe_load(overrides[0].read_text())["robot1"])
    assert yaml.safe_load(overrides[1].read_text()) == {
        "robot1": {"filter_node": {"ros__parameters": {"working_frame": "world"}}}}
    # A remapped input names the filter's input as it resolves in the namespace.
    remapped = graph_commands(dict(DEFAULTS, scene="test1", ns="robot1", cloud_topic="points"), tmp_path)
    assert "filter_node:/robot1/pr2/world/points:=points" in remapped[1]


def test_a_bad_namespace_is_refused():
    with pytest.raises(ValueError, match="ns must be a ROS namespace"):
        graph_commands(dict(DEFAULTS, scene="test1", ns="robot 1"))
    with pytest.raises(ValueError, match="needs a folder"):
        graph_commands(dict(DEFAULTS, scene="test1", ns="robot1"))


def bringup(ns, output_dir, log):
    script = BIN / "bringup"
    command = [str(script)] if script.is_file() else [sys.executable, "-m", "pr2_tools.bringup"]
    return subprocess.Popen(command + [f"ns:={ns}", "scene:=test1", "width:=512", "height:=288",
                                       "rate:=5.0", f"output_dir:={output_dir}"],
                            stdout=log, stderr=subprocess.STDOUT,
                            env=dict(os.environ, PYTHONUNBUFFERED="1"))


@pytest.mark.dds
@pytest.mark.slow
def test_two_robots_in_one_domain_each_pick_their_own_scene(ros, tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.node import Node
    from rclpy.qos import QoSProfile
    from std_msgs.msg import String

    from pr2_perception.ros import qos

    robots = ("robot1", "robot2")
    probe = ros.add(Node("namespace_probe", context=ros.context))
    reports, sim_status = {}, {}
    for robot in robots:
        probe.create_subscription(String, f"/{robot}/pr2/mover/report",
                                  lambda msg, r=robot: reports.__setitem__(r, yaml.safe_load(msg.data)),
                                  qos.LATCHED)

    def on_diagnostics(msg):
        for status in msg.status:
            if status.name.endswith("tabletop_sim: simulated camera and arms"):
                sim_status[status.name.split("/")[0]] = {kv.key: kv.value for kv in status.values}

    probe.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics, QoSProfile(depth=50))
    logs = {robot: open(tmp_path / f"{robot}.log", "w") for robot in robots}
    graphs = {robot: bringup(robot, tmp_path / robot, logs[robot]) for robot in robots}

    def finished():
        return all(reports.get(r, {}).get("state") in ("done", "error") for r in robots)

    def describe():
        return "\n".join(f"{r}: {reports.get(r)}\n{(tmp_path / f'{r}.log').read_text()[-2500:]}"
                         for r in robots)

    try:
        assert ros.spin_until(finished, timeout_s=RUN_TIMEOUT), describe()
        ros.spin_for(1.5)  # the simulators' next /diagnostics, with the last answer counted
        topics = {name for name, _ in probe.get_topic_names_and_types()}
    finally:
        for graph in graphs.values():
            graph.send_signal(signal.SIGINT)
        for graph in graphs.values():
            try:
                graph.wait(timeout=30)
            except subprocess.TimeoutExpired:
                graph.kill()
                graph.wait()
        for log in logs.values():
            log.close()

    for robot in robots:
        report = reports[robot]
        assert report["state"] == "done" and report["error"] is None, describe()
        assert [p["object"] for p in report["picks"]] == SCENE_1_OBJECTS, report
        assert all(p["success"] for p in report["picks"]), report
        entries = yaml.safe_load((tmp_path / robot / "output_1.yaml").read_text())["object_list"]
        assert [e["object_name"] for e in entries] == SCENE_1_OBJECTS
        # Each simulator answered its own mover's three requests, none of the other's.
        assert sim_status[robot]["pick-place requests requested"] == "3", sim_status
        assert sim_status[robot]["pick-place requests succeeded"] == "3", sim_status
        assert {f"/{robot}/pr2/world/points", f"/{robot}/tf", f"/{robot}/pr2/detected_objects"} <= topics
    # Nothing of either graph at the root: the course's names stay free for a third robot.
    assert not topics & {"/pr2/world/points", "/tf", "/pr2/detected_objects"}, sorted(topics)
