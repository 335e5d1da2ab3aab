"""What a real robot's user runs: bringup without the simulator, and save_cloud capturing a scan."""
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import PointCloud2

from pr2_perception.cloud_io import read_cloud
from pr2_perception.ros.pointcloud2 import cloud_to_msg
from pr2_perception.synthetic import plane_grid
from pr2_tools.bringup import DEFAULTS, graph_commands

SAVE_CLOUD = Path(sys.executable).parent / "save_cloud"


def test_bringup_without_the_simulator_remaps_the_filters_input_and_frame(tmp_path):
    pick_list = tmp_path / "my_pick_list.yaml"
    pick_list.write_text("mover_node:\n  ros__parameters:\n    dropbox: {arms: [left]}\n")
    commands = graph_commands(dict(DEFAULTS, sim="false", cloud_topic="/my/points",
                                   working_frame="base_link", pick_list=str(pick_list)))
    assert [Path(c[0]).name for c in commands] == ["perception_container", "mover_node"]
    container = commands[0]
    assert "filter_node:working_frame:=base_link" in container
    assert "filter_node:/pr2/world/points:=/my/points" in container
    separate = graph_commands(dict(DEFAULTS, sim="false", composed="false", cloud_topic="/my/points"))
    assert [Path(c[0]).name for c in separate] == ["filter_node", "cluster_node", "classifier_node",
                                                    "collision_map_node"]  # no pick list: no mover
    assert all("filter_node:/pr2/world/points:=/my/points" in c for c in separate[:3])
    # The default topic needs no remapping; a pick list of one's own replaces the scene's.
    own = graph_commands(dict(DEFAULTS, sim="false", scene="test1", pick_list=str(pick_list)))
    assert not any(arg.startswith("filter_node:/pr2") for arg in own[0])
    assert own[-1][own[-1].index("--params-file") + 1] == str(pick_list)
    with pytest.raises(ValueError, match="pick list not found: /nowhere.yaml"):
        graph_commands(dict(DEFAULTS, sim="false", pick_list="/nowhere.yaml"))
    with pytest.raises(ValueError, match="sim must be true or false, got 'no'"):
        graph_commands(dict(DEFAULTS, sim="no"))


@pytest.mark.dds
def test_save_cloud_writes_one_message_of_a_best_effort_topic(ros, tmp_path):
    table = plane_grid((0.4, 0.8), (-0.4, 0.4), 0.61, 0.01)
    probe = ros.add(Node("driver", context=ros.context))
    publisher = probe.create_publisher(PointCloud2, "/kinect/points", qos_profile_sensor_data)
    msg = cloud_to_msg(table, frame_id="kinect_rgb_optical_frame")
    output = tmp_path / "scans" / "scan.pcd"
    saver = subprocess.Popen([str(SAVE_CLOUD), str(output), "--topic", "/kinect/points", "--timeout", "30"],
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=dict(os.environ))
    while saver.poll() is None:
        publisher.publish(msg)
        ros.spin_for(0.1)
    log = saver.stdout.read()
    assert saver.returncode == 0, log
    assert f"{len(table)} of {len(table)} points (frame 'kinect_rgb_optical_frame')" in log
    header = output.read_bytes()[:300].decode("ascii", "replace")
    assert "# frame_id: kinect_rgb_optical_frame" in header and "DATA binary" in header
    saved = read_cloud(output)
    np.testing.assert_array_equal(saved.xyz, table.xyz)
    np.testing.assert_array_equal(saved.rgb, table.rgb)
    assert [p.name for p in output.parent.iterdir()] == ["scan.pcd"]  # no temporary left behind


@pytest.mark.dds
def test_save_cloud_says_when_nothing_arrives(tmp_path):
    result = subprocess.run([str(SAVE_CLOUD), str(tmp_path / "x.pcd"), "--topic", "/silent", "--timeout", "1"],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 1
    assert "no PointCloud2 on /silent within 1 s" in result.stderr
    assert not (tmp_path / "x.pcd").exists()
