"""Scene 1 of the task, end to end, as `make demo` runs it: simulator, perception, mover, picks."""
import subprocess
import sys

import pytest
import yaml

pytestmark = [pytest.mark.dds, pytest.mark.slow]

REFERENCE_KEYS = ["test_scene_num", "arm_name", "object_name", "pick_pose", "place_pose"]


def test_scene_1_end_to_end(tmp_path):
    demo = subprocess.run(
        [sys.executable, "-m", "pr2_tools.demo", "--scenes", "1", "--output-dir", str(tmp_path),
         "--timeout", "150"],
        capture_output=True, text=True, timeout=300,
    )
    assert demo.returncode == 0, demo.stdout[-3000:] + demo.stderr[-3000:]

    entries = yaml.safe_load((tmp_path / "output_1.yaml").read_text())["object_list"]
    assert [e["object_name"] for e in entries] == ["biscuits", "soap", "soap2"]  # pick-list order
    for entry in entries:
        assert list(entry) == REFERENCE_KEYS
        assert entry["test_scene_num"] == 1
        assert list(entry["pick_pose"]) == ["position", "orientation"]
    assert [e["arm_name"] for e in entries] == ["right", "right", "left"]
    assert entries[2]["place_pose"]["position"] == {"x": 0.0, "y": 0.71, "z": 0.605}

    card = (tmp_path / "scorecard.md").read_text()
    row = next(line for line in card.splitlines() if line.startswith("| 1 |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[1] == "3/3" and cells[2].startswith("PASS") and cells[4] == "3/3", card
    numbers = yaml.safe_load((tmp_path / "scorecard_1.yaml").read_text())
    assert (numbers["recognised"], numbers["picks_ok"], numbers["passed"]) == (3, 3, True), numbers
    for picture in ("scene_1_labels.png", "scene_1_clusters.png"):
        path = tmp_path / picture
        assert path.exists(), f"no {picture}; demo said:\n{demo.stdout[-2000:]}"
        assert path.stat().st_size > 10_000


def test_the_demo_refuses_to_run_beside_a_graph_already_on_its_domain(tmp_path):
    # A graph left running (a bringup in another terminal) on the demo's domain would mix its
    # topics with the demo's; the demo says so and starts nothing.
    node = subprocess.Popen(
        [sys.executable, "-c", "import rclpy\nrclpy.init()\nnode = rclpy.create_node('tabletop_sim')\n"
                               "print('up', flush=True)\nrclpy.spin(node)"],
        stdout=subprocess.PIPE, text=True)
    try:
        assert node.stdout.readline().strip() == "up"
        demo = subprocess.run(
            [sys.executable, "-m", "pr2_tools.demo", "--scenes", "1", "--output-dir", str(tmp_path)],
            capture_output=True, text=True, timeout=120)
    finally:
        node.terminate()
        node.wait(timeout=30)
    assert demo.returncode == 2, demo.stdout[-2000:] + demo.stderr[-2000:]
    last = demo.stderr.strip().splitlines()[-1]
    assert last.startswith("demo: error: a graph is already running on ROS_DOMAIN_ID=") and "(/tabletop_sim)" in last
    assert "run the demo with another ROS_DOMAIN_ID" in last
    assert not (tmp_path / "output_1.yaml").exists() and not (tmp_path / "logs" / "scene_1.log").exists()
