"""Pick planning and output_N.yaml, without ROS."""
import numpy as np
import pytest
import yaml

from pr2_perception import paths
from pr2_pick_place.pick_plan import (
    Detection, PickAnswer, PickJournal, StableLabels, check_pick_list, implausible, make_dropboxes,
    make_pick_list, merge_requests, plan_picks, read_output, write_output,
)


def shipped(name):
    with open(paths.config_dir("pr2_pick_place") / name) as stream:
        return yaml.safe_load(stream)["mover_node"]["ros__parameters"]


@pytest.fixture
def dropboxes():
    box = shipped("dropbox.yaml")["dropbox"]
    return make_dropboxes(box["arms"], box["groups"], box["positions"])


def scene_pick_list(n):
    params = shipped(f"pick_list_{n}.yaml")
    return params["test_scene_num"], make_pick_list(params["pick_list"]["objects"], params["pick_list"]["groups"])


def test_shipped_pick_lists_match_the_reference_order_and_groups():
    assert [(i.name, i.group) for i in scene_pick_list(1)[1]] == [
        ("biscuits", "green"), ("soap", "green"), ("soap2", "red")]
    assert [i.name for i in scene_pick_list(2)[1]] == ["biscuits", "soap", "book", "soap2", "glue"]
    scene, items = scene_pick_list(3)
    assert scene == 3 and len(items) == 8
    assert dict((i.name, i.group) for i in items)["soap2"] == "green"


def test_plan_keeps_pick_list_order_and_reports_missing(dropboxes):
    scene, items = scene_pick_list(2)
    detections = [
        Detection("soap2", 0.8, (0.46, 0.225, 0.66)),
        Detection("biscuits", 0.9, (0.57, -0.246, 0.68)),
        Detection("soap2", 0.95, (0.10, 0.20, 0.65)),  # duplicate label: the more confident wins
        Detection("glue", 0.7, (0.63, 0.13, 0.67)),
    ]
    requests, missing = plan_picks(scene, items, dropboxes, detections)
    assert [r.object_name for r in requests] == ["biscuits", "soap2", "glue"]
    assert missing == ["soap", "book"]
    biscuits, soap2, _ = requests
    assert (biscuits.arm_name, biscuits.place_position) == ("right", (0.0, -0.71, 0.605))
    assert (soap2.arm_name, soap2.place_position) == ("left", (0.0, 0.71, 0.605))
    assert soap2.pick_position == (0.10, 0.20, 0.65)


def test_output_file_matches_reference_format_key_for_key(tmp_path, dropboxes):
    scene, items = scene_pick_list(1)
    requests, _ = plan_picks(scene, items, dropboxes, [Detection("biscuits", 0.9, (0.54, -0.24, 0.70))])
    path = write_output(tmp_path / "output_1.yaml", requests)
    text = path.read_text()
    entry = yaml.safe_load(text)["object_list"][0]
    assert list(entry) == ["test_scene_num", "arm_name", "object_name", "pick_pose", "place_pose"]
    assert entry["test_scene_num"] == 1 and entry["arm_name"] == "right" and entry["object_name"] == "biscuits"
    assert entry["pick_pose"] == {"position": {"x": 0.54, "y": -0.24, "z": 0.70},
                                  "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 0.0}}
    assert list(entry["place_pose"]["position"]) == ["x", "y", "z"]
    assert "position: {x: 0.54, y: -0.24, z: 0.7}" in text  # leaf mappings inline, like the original
    assert not list(tmp_path.glob(".*tmp"))  # no temporary left behind


def test_failed_write_keeps_the_previous_file(tmp_path, dropboxes, monkeypatch):
    scene, items = scene_pick_list(1)
    path = tmp_path / "output_1.yaml"
    requests, _ = plan_picks(scene, items, dropboxes, [Detection("soap", 1.0, (0.5, 0.0, 0.66))])
    write_output(path, requests)
    before = path.read_text()

    def broken_dump(*args, **kwargs):
        raise OSError("disk full")

    import pr2_perception.atomic as atomic
    monkeypatch.setattr(atomic.os, "fsync", broken_dump)
    with pytest.raises(OSError):
        write_output(path, [])
    assert path.read_text() == before
    assert not list(tmp_path.glob(".*tmp"))


@pytest.mark.parametrize("objects,groups,message", [
    ([], [], "empty"),
    (["soap"], ["green", "red"], "one group per object"),
    (["soap", "soap"], ["green", "green"], "more than once"),
])
def test_malformed_pick_lists_are_rejected_clearly(objects, groups, message):
    with pytest.raises(ValueError, match=message):
        make_pick_list(objects, groups)


def test_unknown_objects_and_groups_are_named(dropboxes):
    items = make_pick_list(["soap", "banana"], ["green", "blue"])
    with pytest.raises(ValueError) as error:
        check_pick_list(items, dropboxes, known_labels=["soap", "glue"])
    text = str(error.value)
    assert "banana" in text and "'blue'" in text and "soap," not in text.split("does not know")[1].split("(")[0]


def test_bad_dropboxes_are_rejected():
    with pytest.raises(ValueError, match="do not match"):
        make_dropboxes(["left"], ["red"], [0.0, 0.7])
    with pytest.raises(ValueError, match="'left' or 'right'"):
        make_dropboxes(["middle"], ["red"], [0.0, 0.7, 0.6])


def test_stability_needs_k_identical_frames():
    stable = StableLabels(3)
    assert not stable.update({"a", "b"})
    assert not stable.update({"a", "b"})
    assert stable.update({"b", "a"})
    assert not stable.update({"a"})
    assert not stable.update({"a"})
    assert stable.update({"a"})
    with pytest.raises(ValueError):
        StableLabels(0)


WORKSPACE = ((-1.0, 2.0), (-2.0, 2.0), (0.0, 2.0))


def test_implausible_detections_are_named_with_the_reason():
    assert implausible(Detection("soap", 0.9, (0.5, 0.0, 0.65)), WORKSPACE) is None
    assert "not finite" in implausible(Detection("soap", 0.9, (np.nan, 0.0, 0.65)), WORKSPACE)
    assert "not finite" in implausible(Detection("soap", 0.9, (0.5, np.inf, 0.65)), WORKSPACE)
    assert "outside the workspace" in implausible(Detection("soap", 0.9, (0.5, 0.0, 1e6)), WORKSPACE)


def test_empty_frames_are_never_stable():
    stability = StableLabels(3)
    assert not any(stability.update([]) for _ in range(10))
    assert [stability.update(["soap"]) for _ in range(3)] == [False, False, True]


def test_a_resumed_output_never_shrinks_and_keeps_where_placed_objects_were(tmp_path, dropboxes):
    scene, pick_list = scene_pick_list(1)
    first, _ = plan_picks(scene, pick_list, dropboxes, [
        Detection("biscuits", 0.9, (0.5, -0.2, 0.7)), Detection("soap", 0.9, (0.6, 0.0, 0.65)),
        Detection("soap2", 0.9, (0.45, 0.2, 0.66))])
    path = write_output(tmp_path / "output_1.yaml", first)
    assert read_output(path) == first
    # After a restart: biscuits was placed, soap is gone too, a stray 'biscuits' is seen elsewhere.
    again, _ = plan_picks(scene, pick_list, dropboxes, [
        Detection("biscuits", 0.9, (0.7, 0.3, 0.7)), Detection("soap2", 0.9, (0.46, 0.21, 0.66))])
    merged = merge_requests(pick_list, again, read_output(path), placed={"biscuits"})
    assert [r.object_name for r in merged] == ["biscuits", "soap", "soap2"]
    assert merged[0] == first[0] and merged[1] == first[1] and merged[2] == again[1]
    assert read_output(tmp_path / "none.yaml") == []
    (tmp_path / "bad.yaml").write_text("object_list: [{test_scene_num: one}]\n")
    with pytest.raises(ValueError, match="bad.yaml is not an output file"):
        read_output(tmp_path / "bad.yaml")


def test_the_journal_is_written_atomically_and_read_back(tmp_path):
    journal = PickJournal.for_output(tmp_path / "output_2.yaml", 2)
    assert journal.path == tmp_path / "output_2.picks.yaml" and not journal.load()
    journal.record(PickAnswer("soap", "right", True))
    journal.record(PickAnswer("book", "left", False))
    journal.record(PickAnswer("glue", "left", None))
    again = PickJournal.for_output(tmp_path / "output_2.yaml", 2)
    assert again.load() and again.picks == journal.picks and again.placed() == {"soap"}
    assert again.picks[2] == PickAnswer("glue", "left", None)
    assert not list(tmp_path.glob(".*.tmp"))
    with pytest.raises(ValueError, match="of scene 2, not 3"):
        PickJournal.for_output(tmp_path / "output_2.yaml", 3).load()
    journal.path.write_text("picks: [\n")
    with pytest.raises(ValueError, match="damaged pick journal"):
        again.load()
    journal.remove()
    assert not journal.path.exists()
