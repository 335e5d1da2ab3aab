"""The pipeline on rendered scenes, its parameters file, and the detect_cloud tool."""
import warnings
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.spatial import cKDTree

from pr2_perception.classifier import fit_classifier, save_model
from pr2_perception.cloud import Cloud
from pr2_perception.cloud_io import write_cloud
from pr2_perception.filters import voxel_downsample
from pr2_perception.pipeline import (ClusterParams, FilterParams, PerceptionParams, cluster_objects, featurise,
                                     filter_scene, load_params, parameter_specs)
from pr2_sim.analytic import object_box, render, tabletop_scene
from pr2_tools import detect_cloud

CONFIG_FILE = Path(__file__).resolve().parents[1] / "pr2_perception" / "config" / "perception.yaml"
WIDTH, HEIGHT = 512, 288  # half the camera's resolution keeps the tests fast


@pytest.fixture(scope="module")
def scene3():
    return tabletop_scene(3, width=WIDTH, height=HEIGHT, seed=0)


def _match(clusters, scene):
    """Ground-truth object index of each cluster and its count of off-surface (haze) points."""
    clean = ~scene.is_haze
    tree = cKDTree(scene.cloud.xyz[clean])
    labels = scene.object_index[clean]
    result = []
    for cluster in clusters:
        distance, nearest = tree.query(cluster.xyz)
        owners = labels[nearest]
        values, counts = np.unique(owners, return_counts=True)
        result.append((int(values[counts.argmax()]), int((distance > 0.01).sum())))
    return result


@pytest.mark.parametrize("method", ["voxel", "statistical"])
def test_scene3_gives_one_clean_cluster_per_object(scene3, method):
    params = load_params(CONFIG_FILE)
    params = PerceptionParams(FilterParams(**dict(params.filter.to_dict(), outlier_method=method)),
                              params.cluster, params.classifier)
    objects, table, times = filter_scene(scene3.cloud, params)
    clusters, cluster_times = cluster_objects(objects, params)
    assert list(times) == ["crop", "voxel", "outliers", "plane"] and list(cluster_times) == ["cluster"]
    assert len(table) > len(objects)
    assert np.abs(table.xyz[:, 2] - 0.61).max() <= 0.0125  # threshold + refit offset
    matches = _match(clusters, scene3)
    assert sorted(owner for owner, _ in matches) == list(range(len(scene3.names)))
    haze_left = sum(stray for _, stray in matches)
    assert haze_left <= 0.01 * sum(map(len, clusters))


def test_corrupted_far_and_non_finite_points_are_dropped_not_voxelised(scene3):
    # No workspace hint: nothing bounds the coordinates before the voxel grid.
    params = PerceptionParams(FilterParams(auto_level=False))
    clean = filter_scene(scene3.cloud, params)
    bad = np.array([[1e30, 0.0, 0.7], [0.6, -3e9, 0.7], [np.inf, 0.0, 0.0], [0.5, np.nan, 0.7]],
                   np.float32)
    corrupted = Cloud.concatenate([scene3.cloud, Cloud(bad, np.zeros((4, 3), np.uint8))])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no "invalid value encountered in cast"
        result = filter_scene(corrupted, params)
    assert result.points["workspace"] == len(scene3.cloud)
    assert np.array_equal(result.objects.xyz, clean.objects.xyz)


def test_a_cloud_too_spread_for_the_voxel_grid_is_a_clear_error():
    spread = Cloud(np.array([[0.0, 0.0, 0.0], [9000.0, 0.0, 0.0]], np.float32), np.zeros((2, 3), np.uint8))
    with pytest.raises(ValueError, match=r"spans \[9000.0, 0.0, 0.0\] m.*crop it to the workspace"):
        voxel_downsample(spread, 0.005)


def test_an_unknown_outlier_method_is_refused():
    with pytest.raises(ValueError, match="outlier_method must be one of"):
        FilterParams(outlier_method="median")


def test_a_wide_tolerance_merges_neighbouring_objects(scene3):
    params = PerceptionParams()
    objects, _, _ = filter_scene(scene3.cloud, params)
    wide = PerceptionParams(cluster=ClusterParams(cluster_tolerance=0.08))
    assert len(cluster_objects(objects, wide)[0]) < len(cluster_objects(objects, params)[0])


# What config/perception.yaml sets differently from the code's defaults: the simulator's
# world frame is z up, and its front table is a workspace hint that speeds the sim path up.
SIM_FILTER = dict(auto_level=False, crop_x=[0.33, 0.87], crop_y=[-0.457, 0.457], crop_z=[0.605, 0.91])


def test_params_file_matches_defaults_and_rejects_mistakes(tmp_path):
    shipped = PerceptionParams(filter=FilterParams(**SIM_FILTER))
    assert load_params(CONFIG_FILE) == shipped
    assert yaml.safe_load(CONFIG_FILE.read_text()) == shipped.to_yaml_dict()
    assert FilterParams().crop_limits is None  # no workspace hint by default
    typo = tmp_path / "typo.yaml"
    typo.write_text("filter_node:\n  ros__parameters:\n    voxel_lef: 0.01\n")
    with pytest.raises(ValueError, match="voxel_lef"):
        load_params(typo)
    bad = tmp_path / "bad.yaml"
    bad.write_text("/**:\n  ros__parameters:\n    cluster_min_size: 0\n")
    with pytest.raises(ValueError, match="cluster_min_size"):
        load_params(bad)
    reversed_crop = tmp_path / "crop.yaml"
    reversed_crop.write_text("/pr2/filter_node:\n  ros__parameters:\n    crop_z: [1.0, 0.6]\n")
    with pytest.raises(ValueError, match="crop_z"):
        load_params(reversed_crop)
    names = [name for name, *_ in parameter_specs("classifier_node")]
    assert "model_path" in names and "feature_colour_bins" in names


def _train(tmp_path, names=("biscuits", "soap", "soap2")):
    """A small model from single rendered objects at several yaws (features as the pipeline)."""
    params = PerceptionParams()
    features, labels = [], []
    for i, name in enumerate(names):
        for yaw in np.linspace(0, 2 * np.pi, 6, endpoint=False):
            cloud, _ = render([object_box(name, (0.55, 0.0, 0.61, yaw), 0)], WIDTH, HEIGHT,
                              floor=False, seed=i)
            cloud = cloud.select(cloud.xyz[:, 2] > 0.62)
            cluster = voxel_downsample(cloud, params.filter.voxel_leaf)
            features.append(featurise(cluster, params.classifier.feature_config))
            labels.append(name)
    path = tmp_path / "model.skops"
    save_model(path, fit_classifier(features, labels, params.classifier.feature_config))
    return path


def test_detect_cloud_recognises_scene1(tmp_path, capsys):
    scene = tabletop_scene(1, width=WIDTH, height=HEIGHT, seed=2)
    cloud_path = tmp_path / "scene1.pcd"
    write_cloud(cloud_path, scene.cloud)
    model = _train(tmp_path)
    image = tmp_path / "top.png"
    assert detect_cloud.main([str(cloud_path), "--model", str(model), "--params",
                              str(CONFIG_FILE), "--image", str(image)]) == 0
    report = yaml.safe_load(capsys.readouterr().out)
    found = {d["label"]: d for d in report["detections"]}
    assert set(found) == {"biscuits", "soap", "soap2"}
    for name, (x, y, _, _) in [(n, p) for n, p in [("biscuits", (0.54, -0.24, 0, 0)),
                                                   ("soap", (0.56, 0.0, 0, 0)),
                                                   ("soap2", (0.46, 0.22, 0, 0))]]:
        centroid = found[name]["centroid"]
        assert abs(centroid["x"] - x) < 0.06 and abs(centroid["y"] - y) < 0.06
    assert {"crop", "voxel", "outliers", "plane", "cluster", "features", "classify"} <= set(
        report["stage_times_ms"])
    assert image.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_detect_cloud_without_model_labels_unknown_and_warns(tmp_path, capsys):
    scene = tabletop_scene(1, width=WIDTH, height=HEIGHT, seed=3)
    cloud_path = tmp_path / "scene1.npz"
    write_cloud(cloud_path, scene.cloud)
    assert detect_cloud.main([str(cloud_path), "--model", str(tmp_path / "none.skops")]) == 0
    captured = capsys.readouterr()
    report = yaml.safe_load(captured.out)
    assert len(report["detections"]) == 3
    assert {d["label"] for d in report["detections"]} == {"unknown"}
    assert "none.skops" in captured.err and "train_svm" in captured.err


def test_detect_cloud_reports_a_bad_file(tmp_path, capsys):
    (tmp_path / "bad.pcd").write_text("garbage\n")
    assert detect_cloud.main([str(tmp_path / "bad.pcd")]) == 2
    assert "bad.pcd" in capsys.readouterr().err


def test_detect_cloud_finds_the_default_model_from_any_directory(tmp_path, capsys, monkeypatch):
    scene = tabletop_scene(1, width=WIDTH, height=HEIGHT, seed=4)
    cloud_path = tmp_path / "scene1.npz"
    write_cloud(cloud_path, scene.cloud)
    monkeypatch.chdir(tmp_path)  # where models/classifier/model.skops is no relative path
    assert detect_cloud.main([str(cloud_path), "--params", str(CONFIG_FILE)]) == 0
    captured = capsys.readouterr()
    report = yaml.safe_load(captured.out)
    assert report["model"] == str(CONFIG_FILE.parents[1] / "models" / "classifier" / "model.skops")
    assert "warning" not in captured.err
    assert len(report["detections"]) == 3
