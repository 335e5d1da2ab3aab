"""Training on recorded clouds of real objects: capture_features --from-clouds -> dataset ->
train -> a model that labels fresh scans of those objects.

The "real scans" are analytic renders (pr2_sim.analytic: no MuJoCo, milliseconds each) of one
catalogue object on a table, moved into the camera's optical frame as a camera driver
publishes them (z forward, y down, tilted 43 degrees), then saved as a user would: PCD through
save_cloud's writer, PLY and .npz through cloud_io, bags through ros2_subset's BagWriter. The
label folders are named unlike the catalogue objects, so every label the model knows comes
from a folder's name.
"""
import contextlib
import io

import numpy as np
import pytest
import yaml
from builtin_interfaces.msg import Time
from rclpy.serialization import serialize_message

from pr2_perception.atomic import write_bytes_atomic
from pr2_perception.classifier import load_model
from pr2_perception.cloud import Cloud
from pr2_perception.cloud_io import write_npz, write_ply
from pr2_perception.pipeline import PerceptionParams, load_params
from pr2_perception.ros.pointcloud2 import cloud_to_msg
from pr2_sim import analytic, robot
from pr2_tools import capture_features, defaults, detect_cloud, train_svm
from pr2_tools.dataset import read_dataset
from pr2_tools.recorded_clouds import SOURCE
from pr2_tools.save_cloud import pcd_bytes
from ros2_subset._rosbag2 import BagWriter
from ros2_subset.interface import message_definition

WIDTH, HEIGHT = 384, 216  # 3-5 mm a pixel on the table: about one point per 5 mm voxel
# label folder -> the catalogue object its scans show
OBJECTS = {"cookies": "biscuits", "glue_stick": "glue", "soap_bar": "soap"}
TOPIC = "/camera/depth_registered/points"
OTHER_TOPIC = "/camera/depth/points"
FRAME = "head_mount_kinect_rgb_optical_frame"
TABLE = analytic.Box((0.6, 0.0, 0.305), (0.54, 0.914, 0.61), colour=(150, 110, 70))
TABLE_TOP = 0.61


def _optical_frame():
    """The head camera's optical axes (x right, y down, z forward) in the world, as columns."""
    pitch = robot.CAMERA_MOUNT_PITCH
    forward = np.array([np.cos(pitch), 0.0, -np.sin(pitch)])
    up = np.array([np.sin(pitch), 0.0, np.cos(pitch)])
    return np.stack([np.array([0.0, -1.0, 0.0]), -up, forward], axis=1)


def scan(names, seed):
    """A camera-frame scan of the catalogue objects ``names`` standing on the table, each at
    a random place and yaw drawn from ``seed`` (they stand 20 cm apart in y)."""
    rng = np.random.default_rng(seed)
    boxes = [TABLE]
    for i, name in enumerate(names):
        pose = (rng.uniform(0.5, 0.62), rng.uniform(-0.08, 0.08) + 0.2 * i, TABLE_TOP,
                rng.uniform(0, 2 * np.pi))
        boxes.append(analytic.object_box(name, pose, i))
    world, _ = analytic.render(boxes, WIDTH, HEIGHT, seed=seed)
    xyz = (world.xyz - np.asarray(robot.CAMERA_MOUNT_POSITION)) @ _optical_frame()
    return Cloud(xyz.astype(np.float32), world.rgb)


def save_pcd(path, cloud, binary=True):
    """As save_cloud writes a received message."""
    write_bytes_atomic(path, pcd_bytes(cloud, FRAME, Time(sec=7), binary))


def write_bag(folder, clouds, topics=(TOPIC,)):
    """A bag as `ros2 bag record` writes one: every cloud on the first topic, one on each other."""
    writer = BagWriter(str(folder))
    for topic in topics:
        writer.add_topic(topic, "sensor_msgs/msg/PointCloud2",
                         message_definition("sensor_msgs/msg/PointCloud2"),
                         [{"reliability": "reliable", "depth": 10}])
    messages = [(topics[0], cloud) for cloud in clouds]
    messages += [(topic, clouds[0]) for topic in topics[1:]]
    for number, (topic, cloud) in enumerate(messages):
        stamp = Time(sec=100 + number)
        writer.write(topic, serialize_message(cloud_to_msg(cloud, frame_id=FRAME, stamp=stamp)),
                     (100 + number) * 10**9)
    writer.close()


@pytest.fixture(scope="module")
def clouds_dir(tmp_path_factory):
    """DIR with the three layouts: cookies/ of PCD files (binary and ascii, one in a
    sub-folder, plus a scan of the bare table and one of two packets side by side);
    glue_stick/ of PLY files, an .npz and a bag of its own; soap_bar/, itself a bag with a
    second PointCloud2 topic."""
    root = tmp_path_factory.mktemp("scans")
    for label in OBJECTS:
        (root / label).mkdir()
    (root / "cookies" / "monday").mkdir()
    for i in range(6):
        folder = root / "cookies" / ("monday" if i == 5 else "")
        save_pcd(folder / f"scan_{i:02d}.pcd", scan(["biscuits"], 10 + i), binary=i % 2 == 0)
    save_pcd(root / "cookies" / "empty_table.pcd", scan([], 30))
    save_pcd(root / "cookies" / "two_packets.pcd", scan(["biscuits", "biscuits"], 31))
    for i in range(3):
        write_ply(root / "glue_stick" / f"scan_{i:02d}.ply", scan(["glue"], 40 + i), binary=i != 1)
    write_npz(root / "glue_stick" / "scan_03.npz", scan(["glue"], 43))
    write_bag(root / "glue_stick" / "turntable", [scan(["glue"], 44 + i) for i in range(2)])
    (root / "soap_bar").rmdir()  # BagWriter makes the folder
    write_bag(root / "soap_bar", [scan(["soap"], 50 + i) for i in range(6)], (TOPIC, OTHER_TOPIC))
    return root


def run(argv):
    """capture_features' exit status, stdout and stderr."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = capture_features.main(argv)
    return status, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def trained(clouds_dir, tmp_path_factory):
    folder = tmp_path_factory.mktemp("trained")
    paths = {"dataset": folder / "training_set.npz", "model": folder / "model.skops"}
    status, out, err = run(["--from-clouds", str(clouds_dir), "--topic", TOPIC.lstrip("/"),
                            "--output", str(paths["dataset"]), "--train", "--model",
                            str(paths["model"]), "--report-dir", str(folder / "report"), "--quiet"])
    assert status == 0, err
    return paths, out, err


def test_the_largest_cluster_of_every_cloud_is_a_row_labelled_by_its_folder(trained):
    paths, out, err = trained
    dataset = read_dataset(paths["dataset"])
    # 6 scans each; cookies' bare table gives no row, its two packets one (the larger).
    assert dataset.counts == {"cookies": 7, "glue_stick": 6, "soap_bar": 6}
    assert dataset.feature_config == load_params(defaults.params_file()).classifier.feature_config
    assert np.isfinite(dataset.features).all()
    assert "cookies/empty_table.pcd: no object cluster" in err
    assert "cookies/two_packets.pcd: 2 clusters of similar size" in err
    assert "5-fold cross-validated accuracy: 1.0000" in out
    assert load_model(paths["model"]).labels == ("cookies", "glue_stick", "soap_bar")


def test_the_dataset_says_where_each_row_came_from(trained, clouds_dir):
    dataset = read_dataset(trained[0]["dataset"])
    capture = dataset.capture
    assert capture["source"] == SOURCE and capture["clouds_dir"] == str(clouds_dir.resolve())
    assert capture["topics"] == [TOPIC] and capture["params_file"] is None
    # Without --params: the built-in defaults, recorded as used.
    assert dataset.params == PerceptionParams().to_yaml_dict()
    rows = capture["rows"]
    assert len(rows) == len(dataset.labels)
    assert [row["file"] for row in rows[:2]] == ["cookies/monday/scan_05.pcd",
                                                 "cookies/scan_00.pcd"]
    assert rows[10] == {"file": "glue_stick/scan_03.npz"}
    assert rows[11] == {"file": "glue_stick/turntable", "topic": TOPIC, "message": 1,
                        "frame_id": FRAME}
    assert {row["file"] for row, label in zip(rows, dataset.labels) if label == "soap_bar"} == {
        "soap_bar"}
    assert [(s["label"], s["file"]) for s in capture["skipped"]] == [
        ("cookies", "cookies/empty_table.pcd")]
    assert capture["clouds"] == {"cookies": 8, "glue_stick": 6, "soap_bar": 6}
    assert load_model(trained[0]["model"]).metadata["capture"]["source"] == SOURCE


def test_the_model_labels_fresh_scans_of_the_objects(trained, tmp_path, capsys):
    labels = {}
    for i, (label, name) in enumerate(OBJECTS.items()):
        path = tmp_path / f"{label}.pcd"
        save_pcd(path, scan([name], 900 + i))  # a seed no training scan used: new pose, noise
        assert detect_cloud.main([str(path), "--model", str(trained[0]["model"])]) == 0
        report = yaml.safe_load(capsys.readouterr().out)
        labels[label] = [d["label"] for d in report["detections"]]
    assert labels == {"cookies": ["cookies"], "glue_stick": ["glue_stick"],
                      "soap_bar": ["soap_bar"]}


def test_train_svm_trains_on_the_dataset_unchanged(trained, tmp_path, capsys):
    model = tmp_path / "again.skops"
    assert train_svm.main([str(trained[0]["dataset"]), "--model", str(model), "--report-dir",
                           str(tmp_path), "--quiet"]) == 0
    assert "5-fold cross-validated accuracy: 1.0000" in capsys.readouterr().out
    assert load_model(model).labels == ("cookies", "glue_stick", "soap_bar")


def test_the_default_params_are_the_shipped_file_but_its_simulator_frame():
    """Why --from-clouds defaults to the built-in defaults: they are the shipped values but
    for the four keys that describe the simulator's world frame."""
    shipped = load_params(defaults.params_file()).to_yaml_dict()
    builtin = PerceptionParams().to_yaml_dict()
    differ = {(node, key) for node in shipped for key, value in
              shipped[node]["ros__parameters"].items()
              if builtin[node]["ros__parameters"][key] != value}
    assert differ == {("filter_node", key) for key in ("crop_x", "crop_y", "crop_z", "auto_level")}


def test_the_simulator_params_on_camera_frame_scans_fail_and_say_why(clouds_dir, tmp_path):
    status, _, err = run(["--from-clouds", str(clouds_dir), "--objects", "glue_stick", "--topic",
                          TOPIC, "--params", str(defaults.params_file()), "--output",
                          str(tmp_path / "set.npz"), "--quiet"])
    assert status == 2 and not (tmp_path / "set.npz").exists()
    # The shipped file takes the cloud's z as up (auto_level: false): the first cloud says so.
    assert "glue_stick/scan_00.ply: no object cluster (no support surface" in err
    assert "auto_level is false" in err and "scan_01.ply: no object cluster (as above)" in err
    last = err.strip().splitlines()[-1]
    assert last.startswith("capture_features: error: ") and "glue_stick: none of its 6" in last


def test_a_cloud_without_colour_is_used_and_named(tmp_path):
    (tmp_path / "scans" / "mug").mkdir(parents=True)
    np.savez(tmp_path / "scans" / "mug" / "grey.npz", xyz=scan(["soap"], 70).xyz)
    status, _, err = run(["--from-clouds", str(tmp_path / "scans"), "--output",
                          str(tmp_path / "set.npz"), "--quiet"])
    assert status == 0 and read_dataset(tmp_path / "set.npz").counts == {"mug": 1}
    assert "mug/grey.npz: no colour, so its colour histograms are of grey" in err


def _unreadable(root):
    """A scan cut short, as an interrupted copy leaves it."""
    (root / "mug").mkdir()
    save_pcd(root / "mug" / "scan.pcd", scan(["soap"], 60))
    with open(root / "mug" / "scan.pcd", "r+b") as handle:
        handle.truncate(5000)


@pytest.mark.parametrize("make, argv, expected", [
    (lambda root: None, [], "holds no label folders; put each object's clouds in a folder"),
    (lambda root: (root / "mug").mkdir() or (root / "mug" / "notes.txt").write_text("mug"), [],
     "mug: no cloud for label 'mug': no .pcd, .ply, .npz file and no bag; save mug's clouds"),
    (_unreadable, [], "mug/scan.pcd: binary PCD data has 4"),
    (None, ["--objects", "soap_bar"], "soap_bar has 2 PointCloud2 topics (/camera/depth/points, "
                                      f"{TOPIC}); name one with --topic"),
    (None, ["--topic", "/points"], "has no PointCloud2 topic /points (its PointCloud2 topics: "),
    (None, ["--objects", "mug"], "unknown object(s) ['mug']; the label folders in "),
    (None, ["--width", "320"], "--width shape(s) simulated captures"),
], ids=["empty", "no_cloud", "unreadable", "two_topics", "no_such_topic", "no_such_label",
        "simulator_option"])
def test_a_bad_folder_or_option_is_one_line_naming_it(make, argv, expected, clouds_dir, tmp_path):
    root = clouds_dir
    if make is not None:
        root = tmp_path / "scans"
        root.mkdir()
        make(root)
    status, _, err = run(["--from-clouds", str(root), "--output", str(tmp_path / "set.npz"),
                          "--quiet", *argv])
    last = err.strip().splitlines()[-1]
    assert status == 2 and expected in last and last.startswith("capture_features: error: ")
    assert not (tmp_path / "set.npz").exists()
    if make is _unreadable:
        assert "save the cloud again (save_cloud) or move the file out of the label folder" in last
