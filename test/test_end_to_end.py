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
