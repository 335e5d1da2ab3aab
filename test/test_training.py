"""Training on simulated captures: capture_features -> dataset -> train_svm -> model -> predict.

Small and fast: two objects (a catalogue soap and a new mesh object from a folder of its
own, the "add a folder, run one command" workflow), a few captures at a low resolution.
"""
import json

import numpy as np
import pytest

from pr2_perception.classifier import load_model, predict
from pr2_perception.cloud import Cloud
from pr2_perception.features import FeatureConfig
from pr2_perception.pipeline import load_params
from pr2_perception.paths import models_dir
from pr2_tools import capture_features, defaults, train_svm
from pr2_tools.dataset import (Dataset, DatasetFeatureMismatch, light_groups, read_dataset,
                               write_dataset)
from pr2_tools.ground_truth import NO_OWNER, match_clusters, select_catalogue

from catalogue_fixtures import make_mesh_catalogue

WIDTH, HEIGHT = 384, 216
PER_OBJECT = 6


def _capture_args(own_models, output, seed=3, per_object=PER_OBJECT, objects="soap,dice"):
    return ["--models-dir", str(models_dir("pr2_sim") / "objects"), "--models-dir", str(own_models),
            "--objects", objects, "--per-object", str(per_object), "--seed", str(seed),
            "--width", str(WIDTH), "--height", str(HEIGHT), "--jobs", "1", "--quiet",
            "--output", str(output)]


@pytest.fixture(scope="module")
def own_models(tmp_path_factory):
    root = tmp_path_factory.mktemp("own_models")
    make_mesh_catalogue(root)  # a red 6 cm cube "dice" (OBJ + PNG texture)
    return root


@pytest.fixture(scope="module")
def dataset_path(own_models, tmp_path_factory):
    path = tmp_path_factory.mktemp("dataset") / "training_set.npz"
    assert capture_features.main(_capture_args(own_models, path)) == 0
    return path


def test_dataset_holds_the_runtime_configuration(dataset_path):
    dataset = read_dataset(dataset_path)
    params = load_params(defaults.params_file())
    assert dataset.counts == {"dice": PER_OBJECT, "soap": PER_OBJECT}
    assert dataset.feature_config == params.classifier.feature_config
    assert dataset.features.shape == (2 * PER_OBJECT, dataset.feature_config.length)
    assert np.isfinite(dataset.features).all()
    # Each row is a distribution per histogram: colour channels sum to 1 each.
    bins = dataset.feature_config.colour_bins
    assert np.allclose(dataset.features[:, :bins].sum(axis=1), 1.0)
    assert dataset.seed == 3
    assert dataset.params == params.to_yaml_dict()
    assert dataset.capture["width"] == WIDTH and dataset.capture["failed"] == {}


def test_train_writes_model_and_confusion_matrices_and_it_recognises_a_fresh_capture(
        dataset_path, own_models, tmp_path, capsys):
    model_path, report_dir = tmp_path / "model.skops", tmp_path / "report"
    assert train_svm.main([str(dataset_path), "--model", str(model_path),
                           "--report-dir", str(report_dir)]) == 0
    out = capsys.readouterr().out
    assert "5-fold cross-validated accuracy: 1.0000" in out
    assert "confused pairs: none" in out
    for name in ("confusion_matrix.png", "confusion_matrix_normalised.png"):
        assert (report_dir / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

    params = load_params(defaults.params_file())
    model = load_model(model_path, params.classifier.feature_config)
    assert model.labels == ("dice", "soap")
    assert model.metadata["samples"] == 2 * PER_OBJECT

    from pr2_sim.capture import TableCaptureStation

    catalogue = select_catalogue([str(models_dir("pr2_sim") / "objects"), str(own_models)], "soap,dice")
    station = TableCaptureStation(catalogue, WIDTH, HEIGHT)
    try:
        for name in ("soap", "dice"):
            # An index the dataset never used: a new pose and new noise.
            features, points, _ = capture_features.capture_sample(station, name, 1000, 3,
                                                                  params, 0.0)
            assert points >= params.cluster.cluster_min_size
            labels, confidences = predict(model, features)
            assert labels == [name] and confidences[0] > 0.5
    finally:
        station.close()


def test_train_returns_its_result_and_logs_what_the_command_prints(dataset_path, tmp_path):
    lines = []
    result = train_svm.train(dataset_path, load_params(defaults.params_file()),
                             model_path=tmp_path / "model.skops", report_dir=tmp_path / "report",
                             log=lines.append)
    assert result.accuracy == 1.0 and len(result.fold_accuracies) == train_svm.DEFAULT_FOLDS
    assert result.names == ["dice", "soap"]
    assert np.array_equal(result.matrix, np.diag([PER_OBJECT, PER_OBJECT]))
    assert result.model.labels == ("dice", "soap")
    assert result.model_path.is_file() and all(image.is_file() for image in result.images)
    assert lines[-1].startswith(f"model: {result.model_path}")
    assert "5-fold cross-validated accuracy: 1.0000" in lines[1]


def test_capture_with_train_trains_and_checks_scenes_in_one_command(dataset_path, own_models,
                                                                    tmp_path, capsys):
    model_path, output = tmp_path / "model.skops", tmp_path / "set.npz"
    assert capture_features.main(_capture_args(own_models, output) + [
        "--train", "--model", str(model_path), "--report-dir", str(tmp_path / "report"),
        "--check-scenes", "test1"]) == 0
    out = capsys.readouterr().out
    assert output.read_bytes() == dataset_path.read_bytes()
    assert "5-fold cross-validated accuracy: 1.0000" in out
    assert load_model(model_path).labels == ("dice", "soap")
    # The scene check ran with the new model: it knows no biscuits, so test1 is not 3/3.
    assert "test1: " in out and "test1: 3/3" not in out
    assert (tmp_path / "report" / "confusion_matrix.png").is_file()


def test_clusters_are_matched_to_the_object_most_of_their_points_lie_on():
    def cloud(xyz):
        xyz = np.asarray(xyz, np.float32)
        return Cloud(xyz, np.zeros_like(xyz, dtype=np.uint8))

    line = np.stack([np.linspace(0.0, 0.1, 11), np.zeros(11), np.zeros(11)], axis=1)
    truth = np.concatenate([line, line + [0.0, 1.0, 0.0]])   # object 0, then object 1
    owners = np.repeat([0, 1], 11)
    shifted = defaults.MATCH_DISTANCE / 2
    far = [0.0, 0.0, 1.0]
    clusters = [
        cloud(line[:6] + [0.0, 1.0 + shifted, 0.0]),                  # 6 of 6 on object 1
        cloud(np.concatenate([line[:3], line[:5] + far])),            # 3 of 8: nobody's
        cloud(np.concatenate([line[:2], line[:7] + [0.0, 1.0, 0.0],   # 2 on object 0, 7 on
                              line[:1] + far])),                      # object 1, 1 off: 9 of 10
    ]
    owner, matched = match_clusters(clusters, truth, owners, 2)
    assert owner.tolist() == [1, NO_OWNER, 1]
    assert matched.tolist() == [6, 3, 9]
    assert match_clusters(clusters, truth[:0], owners[:0], 2)[0].tolist() == [NO_OWNER] * 3
    assert match_clusters([], truth, owners, 2)[1].tolist() == []

    # capture_features keeps the cluster of its one object with most points on it (7 > 6).
    object_points = cloud(truth[11:])
    assert capture_features.object_cluster(clusters, object_points) is clusters[2]
    assert capture_features.object_cluster(clusters[1:2], object_points) is None


def test_same_seed_same_file_other_seed_other_features(dataset_path, own_models, tmp_path):
    again = tmp_path / "again.npz"
    assert capture_features.main(_capture_args(own_models, again)) == 0
    assert again.read_bytes() == dataset_path.read_bytes()
    other = tmp_path / "other.npz"
    assert capture_features.main(_capture_args(own_models, other, seed=4, per_object=2,
                                               objects="dice")) == 0
    first_dice = read_dataset(dataset_path).features[read_dataset(dataset_path).labels == "dice"]
    assert not np.allclose(read_dataset(other).features, first_dice[:2])


def test_captures_do_not_depend_on_the_number_of_workers(own_models, tmp_path):
    one, two = tmp_path / "one.npz", tmp_path / "two.npz"
    args = _capture_args(own_models, one, per_object=2, objects="dice")
    assert capture_features.main(args) == 0
    args[args.index("--jobs") + 1] = "2"
    args[args.index("--output") + 1] = str(two)
    assert capture_features.main(args) == 0
    assert one.read_bytes() == two.read_bytes()


def test_dataset_with_other_feature_config_is_refused(tmp_path, capsys):
    config = FeatureConfig(colour_bins=16, use_normals=False)
    rng = np.random.default_rng(0)
    dataset = Dataset(rng.random((10, config.length)), ["a"] * 5 + ["b"] * 5, config, seed=0)
    path = write_dataset(tmp_path / "old.npz", dataset)
    model_path = tmp_path / "model.skops"
    assert train_svm.main([str(path), "--model", str(model_path)]) == 2
    err = capsys.readouterr().err
    assert "feature configuration differs from the runtime's" in err
    assert "colour_bins: dataset 16 vs runtime 32" in err
    assert "use_normals: dataset False vs runtime True" in err
    assert "capture_features" in err
    assert not model_path.exists()
    with pytest.raises(DatasetFeatureMismatch, match="colour_bins"):
        read_dataset(path).check_feature_config(FeatureConfig())


def test_bad_requests_are_refused_with_a_clear_message(tmp_path, capsys):
    assert capture_features.main(["--objects", "soap,cake", "--output",
                                  str(tmp_path / "x.npz")]) == 2
    assert "unknown object(s) ['cake']" in capsys.readouterr().err
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    assert train_svm.main([str(tmp_path / "junk.npz")]) == 2
    assert "not a readable .npz dataset" in capsys.readouterr().err
    assert train_svm.main([str(tmp_path / "missing.npz")]) == 2
    assert "capture one with `capture_features`" in capsys.readouterr().err
    assert not (tmp_path / "x.npz").exists()


def test_dataset_metadata_is_json(dataset_path):
    with np.load(dataset_path, allow_pickle=False) as archive:
        assert json.loads(str(archive["counts"])) == {"dice": PER_OBJECT, "soap": PER_OBJECT}
        assert json.loads(str(archive["feature_config"]))["colour_space"] == "hsv"


def test_table_captures_rest_on_the_front_table_inside_the_crop():
    from scipy.spatial.transform import Rotation

    from pr2_sim.capture import TableCaptureStation
    from pr2_sim.objects import load_catalogue

    crop = load_params(defaults.params_file()).filter.crop_limits
    catalogue = {n: m for n, m in load_catalogue().items() if n in ("book", "soda_can")}
    station = TableCaptureStation(catalogue, WIDTH, HEIGHT)
    try:
        for seed, (name, pose) in enumerate([("book", "upright"), ("book", "faces"),
                                             ("soda_can", "faces")]):
            a = station.capture(name, rng=seed, pose=pose)
            b = station.capture(name, rng=seed, pose=pose)
            assert np.array_equal(a.cloud.xyz, b.cloud.xyz)  # pose and noise are seeded
            points = a.object_cloud.xyz
            assert len(points) > 100 and len(a.cloud) > 10 * len(points)  # table + haze too
            # Resting on the table top (z = 0.61) within the runtime crop box: the collision box
            # stands on the top, and the scan (rounded lower edges, partly hidden edge-on) is
            # seen from within 2 cm of it.
            w, x, y, z = a.quaternion
            corners = Rotation.from_quat([x, y, z, w]).apply(catalogue[name].box_corners())
            assert (corners[:, 2] + a.position[2]).min() == pytest.approx(0.61, abs=1e-6)
            assert 0.61 - 0.01 <= points[:, 2].min() <= 0.61 + 0.02
            for axis, column in zip("xyz", points.T):
                low, high = crop[axis]
                assert low <= column.min() and column.max() <= high, (name, pose, axis)
        upright = station.capture("book", rng=7, pose="upright")
        assert upright.object_cloud.xyz[:, 2].max() > 0.61 + 0.15  # the 0.206 m book stands
    finally:
        station.close()


def test_a_camera_mount_captures_from_there_and_the_dataset_says_where(own_models, tmp_path,
                                                                      capsys):
    # Straight down from 1 m over the table: the camera is where the mount says, and the
    # standing book's points are mostly its top, where from the PR2's head (the same pose)
    # they are mostly its front face. The dataset's params carry the mount's position as
    # the classifier's viewpoint.
    from pr2_sim.capture import TableCaptureStation
    from pr2_sim.objects import load_catalogue

    catalogue = {n: m for n, m in load_catalogue().items() if n == "book"}
    at_top = {}
    for mount in ((0.6, 0.0, 1.6, np.pi / 2), None):
        station = TableCaptureStation(catalogue, WIDTH, HEIGHT, camera_mount=mount)
        try:
            capture = station.capture("book", rng=7, pose="upright")
        finally:
            station.close()
        z = capture.object_cloud.xyz[:, 2]
        at_top[mount is None] = np.mean(z > z.max() - 0.01)
        if mount is not None:
            assert np.allclose(capture.frame.pose.position, (0.6, 0.0, 1.6))
            assert np.allclose(capture.frame.pose.rotation[:, 2], (0.0, 0.0, -1.0))  # down
    assert at_top[False] > 0.5 and at_top[True] < 0.2

    output = tmp_path / "overhead.npz"
    args = _capture_args(own_models, output, per_object=2, objects="soap")
    assert capture_features.main(args + ["--camera-mount", "0.6,0,1.6,1.5708"]) == 0
    assert "set the classifier's viewpoint to [0.6, 0, 1.6]" in capsys.readouterr().err
    dataset = read_dataset(output)
    assert dataset.capture["camera_mount"] == [0.6, 0.0, 1.6, 1.5708]
    assert dataset.params["classifier_node"]["ros__parameters"]["viewpoint"] == [0.6, 0.0, 1.6]
    for bad in ("0.6,0,1.6", "0.6,0,1.6,2.0", "up,0,1.6,1"):
        assert capture_features.main(args + ["--camera-mount", bad]) == 2
        assert f"--camera-mount '{bad}': give X,Y,Z (m) and a PITCH" in capsys.readouterr().err


# --------------------------------------------------------------------------- the shipped model

def test_each_shipped_object_left_out_of_training_comes_out_unknown():
    # Each object in turn left out of training and calibration, as train_svm reports it (all
    # the captures: the thresholds depend on how densely the captures cover the views).
    dataset = read_dataset(defaults.dataset_path())
    shares = train_svm.leave_one_object_out(dataset.features, dataset.labels,
                                            light_groups(dataset),
                                            dataset.feature_config)
    assert set(shares) == set(dataset.counts)
    assert min(shares.values()) >= 0.9, shares


def test_the_shipped_model_knows_every_object_of_the_test_scenes():
    from pr2_tools.scene_check import check_scenes

    params = load_params(defaults.params_file())
    model = load_model(defaults.model_path(params), params.classifier.feature_config)
    assert model.open_set is not None
    for result in check_scenes(defaults.TEST_SCENES, model, params):
        assert result.recognised == result.objects, result.scene
        assert result.false_unknowns == 0, result.scene
