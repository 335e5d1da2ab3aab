"""A real sensor scan (PCL's mug on a table, camera frame, no transform) through detect_cloud."""
from pathlib import Path

import numpy as np
import yaml

from pr2_perception.cloud import Cloud
from pr2_perception.cloud_io import read_cloud_arrays, write_cloud
from pr2_tools import detect_cloud

SCAN = Path(__file__).resolve().parent / "data" / "table_scene_mug_stereo_textured.pcd"
MUG_CENTROID = (0.064, 0.064, 0.757)  # camera frame, from the data's README


def test_the_mug_scan_gives_one_object_at_the_mug(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)  # the shipped model must be found from anywhere
    assert detect_cloud.main([str(SCAN)]) == 0
    captured = capsys.readouterr()
    report = yaml.safe_load(captured.out)
    assert report["model"] is not None and "warning" not in captured.err
    frame = report["frame"]
    assert frame["auto_levelled"] is True and frame["tilt_from_axis"] == "-y"
    assert 25 < frame["tilt_deg"] < 40 and len(frame["surface_heights"]) >= 1
    assert frame["points_kept"]["objects"] > 0
    (mug,) = report["detections"]
    centroid = [mug["centroid"][axis] for axis in "xyz"]
    assert np.linalg.norm(np.subtract(centroid, MUG_CENTROID)) <= 0.02
    # The catalogue has no mug: the shipped model's open set calls it unknown, with the
    # label the SVC alone would have given it.
    assert mug["label"] == "unknown" and mug["novelty"] > 1
    assert mug["nearest"] in report["model_knows"] and "unlike every object" in mug["note"]
    assert 0 <= mug["confidence"] <= 1


def test_it_is_the_mug_s_size_that_no_object_of_its_nearest_class_has():
    # Trained on the shipped captures as `train_svm` trains it: no parameter is tuned to
    # the mug.
    from pr2_perception.classifier import novelties, predict
    from pr2_perception.pipeline import (cluster_objects, featurise, filter_scene,
                                         in_working_frame, load_params)
    from pr2_tools import defaults
    from pr2_tools.dataset import read_dataset
    from pr2_perception.classifier import fit_open_set
    from pr2_tools.dataset import light_groups

    dataset = read_dataset(defaults.dataset_path())
    config = load_params(defaults.params_file()).classifier.feature_config
    model = fit_open_set(dataset.features, dataset.labels, config, light_groups(dataset))
    xyz, rgb = read_cloud_arrays(SCAN)
    params = load_params(None)  # detect_cloud's defaults: the scan is auto-levelled
    result = filter_scene(Cloud(xyz, rgb), params)
    (cluster,) = cluster_objects(result.objects, params)[0]
    features = featurise(cluster, config, in_working_frame(params, result).classifier.viewpoint)
    # About 13 x 10 x 8 cm along its principal axes, with its handle.
    assert np.allclose(features[-3:], (0.13, 0.10, 0.08), atol=0.015)
    guess, _ = predict(model, features)
    colour, size = novelties(model, features, guess)[0]
    assert size > 2  # far beyond the largest held-out distance, tolerance included


def test_a_cloud_without_colour_gives_one_warning_and_notes(tmp_path, capsys):
    xyz, _ = read_cloud_arrays(SCAN)
    path = tmp_path / "grey.ply"
    path.write_bytes(b"ply\nformat binary_little_endian 1.0\nelement vertex %d\n"
                     b"property float x\nproperty float y\nproperty float z\nend_header\n" % len(xyz)
                     + xyz.astype("<f4").tobytes())
    assert read_cloud_arrays(path)[1] is None
    assert detect_cloud.main([str(path)]) == 0
    captured = capsys.readouterr()
    assert captured.err.count("recognition needs colour") == 1
    report = yaml.safe_load(captured.out)
    assert len(report["detections"]) == 1
    assert all("no colour" in d["note"] for d in report["detections"])


def test_no_support_surface_is_reported_with_the_parameter(tmp_path, capsys):
    rng = np.random.default_rng(0)
    path = tmp_path / "blob.npz"
    write_cloud(path, Cloud(rng.normal(size=(3000, 3)), rng.integers(0, 256, (3000, 3))))
    assert detect_cloud.main([str(path)]) == 0
    captured = capsys.readouterr()
    assert "no support surface" in captured.err and "surface_min_points" in captured.err
    assert yaml.safe_load(captured.out)["detections"] == []
