"""detect_cloud: run filter -> cluster -> classify on a cloud file and print YAML.

    detect_cloud FILE [--model M] [--params config/perception.yaml] [--image out.png]

FILE is a ``.pcd``, ``.ply`` or ``.npz`` cloud in any frame: a real camera's
scan in its optical frame, or one captured from /pr2/world/points. Without
a params file the built-in defaults apply: no workspace hint, and the cloud
auto-levelled on its dominant plane. Output (stdout, YAML): the frame
assumptions made (levelled or not, the tilt, the support surfaces' heights,
the points each stage kept), one entry per detection with its label,
confidence, centroid (in the input cloud's frame and in the working frame)
and point count, then each stage's time in ms. A cluster the model's open-set test finds
unlike every object it was trained on is labelled ``unknown``, with the label it would
have had (``nearest``) and its ``novelty`` (the larger of its colour and size distances
over their thresholds; above 1 is unknown). Without a usable model every
cluster is labelled ``unknown`` and the reason goes to stderr; a cloud
without colour gives one warning, since recognition needs colour.
``--image`` writes a top-down PNG (working frame) of the clusters, labelled.
"""
from __future__ import annotations

import argparse
import sys
import time

import numpy as np
import yaml

from pr2_perception.classifier import ModelError, ModelNotFoundError, UNKNOWN_LABEL, load_model
from pr2_perception.cloud import DEFAULT_GREY, Cloud
from pr2_perception.cloud_io import read_cloud_arrays
from pr2_perception.frames import transform_points
from pr2_perception.pipeline import (classify_clusters, cluster_objects, filter_scene,
                                     in_working_frame, load_params, warm_up)
from .defaults import model_path as default_model_path

# Below this confidence the label is reported as a guess: the model knows only the
# objects it was trained on, and a real scan's objects are usually others.
LOW_CONFIDENCE = 0.8


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="detect_cloud", description="Detect and recognise tabletop objects in a cloud file.")
    parser.add_argument("file", help="cloud file in any frame: .pcd, .ply or .npz")
    parser.add_argument("--model", help="classifier model (default: the params file's model_path)")
    parser.add_argument("--params", help="ROS 2 params file, e.g. config/perception.yaml "
                                         "(default: built-in defaults)")
    parser.add_argument("--image", help="write a top-down PNG of the clusters here")
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        params = load_params(args.params)
        start = time.perf_counter()
        xyz, rgb = read_cloud_arrays(args.file)
        read_time = time.perf_counter() - start
    except (OSError, ValueError) as error:
        print(f"detect_cloud: error: {error}", file=sys.stderr)
        return 2
    has_colour = rgb is not None
    if not has_colour:
        print(f"detect_cloud: warning: {args.file} has no colour; recognition needs colour, so "
              f"every label below is unreliable", file=sys.stderr)
        rgb = np.broadcast_to(np.asarray(DEFAULT_GREY, np.uint8), xyz.shape)
    cloud = Cloud(xyz, rgb)

    # The default is found as the classifier node finds it, so it works from any directory.
    model_path = args.model or default_model_path(params)
    model = None
    try:
        model = load_model(model_path, params.classifier.feature_config)
    except (ModelNotFoundError, ModelError) as error:
        print(f"detect_cloud: warning: {error}; clusters are labelled '{UNKNOWN_LABEL}'",
              file=sys.stderr)

    warm_up()
    result = filter_scene(cloud, params)
    times = dict(result.times)
    if result.problem:
        print(f"detect_cloud: warning: {result.problem}", file=sys.stderr)
    clusters, cluster_times = cluster_objects(result.objects, params)
    times.update(cluster_times)
    recognition = classify_clusters(clusters, model, in_working_frame(params, result))
    labels = recognition.labels
    times.update(recognition.times)

    to_input = np.linalg.inv(result.transform)
    detections = []
    for cluster, label, confidence, guess, novelty in zip(
            clusters, labels, recognition.confidences, recognition.guesses, recognition.novelties):
        centroid = cluster.centroid()
        detection = {
            "label": label,
            "confidence": round(float(confidence), 4),
            "centroid": _point(transform_points(centroid, to_input)),
            "centroid_working": _point(centroid),
            "points": len(cluster),
        }
        if model is not None and model.open_set is not None:
            detection["novelty"] = round(float(novelty), 3)
        if label == UNKNOWN_LABEL and model is not None:
            detection["nearest"] = guess
        # Without colour every cluster is grey, unlike every object: say why first.
        if not has_colour:
            detection["note"] = "no colour in the file: the label is unreliable"
        elif label == UNKNOWN_LABEL and model is not None:
            detection["note"] = (f"unlike every object the model was trained on "
                                 f"({', '.join(map(str, model.labels))}): novelty "
                                 f"{novelty:.2f} > 1 for its nearest, {guess}")
        elif model is not None and confidence < LOW_CONFIDENCE:
            detection["note"] = (f"low confidence: the label comes from a model trained on other "
                                 f"objects ({', '.join(map(str, model.labels))})")
        detections.append(detection)
    report = {
        "file": str(args.file),
        "model": str(model_path) if model is not None else None,
        "model_knows": list(model.labels) if model is not None else [],
        "input_points": len(cloud),
        "frame": _frame_report(result),
        "table_points": len(result.surfaces),
        "detections": detections,
        "stage_times_ms": {"read": round(read_time * 1e3, 2),
                           **{k: round(v * 1e3, 2) for k, v in times.items()}},
    }
    sys.stdout.write(yaml.safe_dump(report, sort_keys=False, default_flow_style=None))
    if args.image:
        try:
            write_top_down_image(args.image, result.surfaces, clusters, labels)
        except OSError as error:
            print(f"detect_cloud: error: cannot write {args.image}: {error}", file=sys.stderr)
            return 2
    return 0


def _point(xyz) -> dict:
    return {axis: round(float(v), 4) for axis, v in zip("xyz", xyz)}


def _frame_report(result) -> dict:
    """Which frame assumptions were made, for the reader to check."""
    levelling = result.levelling
    if levelling is None:
        frame = {"auto_levelled": False,
                 "assumption": "the cloud's frame is taken as the working frame (z up)"}
    else:
        frame = {"auto_levelled": levelling.levelled,
                 "assumption": levelling.assumption,
                 "up_in_input_frame": [round(float(v), 4) for v in levelling.up],
                 "tilt_deg": round(levelling.tilt_deg, 1),
                 "tilt_from_axis": levelling.nearest_axis}
    frame["working_frame"] = "z up; a rotation about the input frame's origin"
    frame["surface_heights"] = result.surface_heights
    frame["points_kept"] = dict(result.points)
    if result.problem:
        frame["problem"] = result.problem
    return frame


def write_top_down_image(path, table, clusters, labels) -> None:
    """Top-down view of the working frame (x up, y to the left, as seen from above the robot)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(figsize=(6, 7), dpi=120)
    if len(table):
        axes.scatter(-table.xyz[:, 1], table.xyz[:, 0], s=0.3, c="0.8", linewidths=0)
    colours = plt.get_cmap("tab10")
    for i, (cluster, label) in enumerate(zip(clusters, labels)):
        axes.scatter(-cluster.xyz[:, 1], cluster.xyz[:, 0], s=1.0, color=colours(i % 10),
                     linewidths=0)
        cx, cy = cluster.xyz[:, 0].mean(), cluster.xyz[:, 1].mean()
        axes.annotate(f"{i}: {label}", (-cy, cx), ha="center", va="center", fontsize=8,
                      bbox={"boxstyle": "round", "fc": "white", "alpha": 0.8})
    axes.set_aspect("equal")
    axes.set_xlabel("-y (m), robot's right is positive")
    axes.set_ylabel("x (m), forward")
    axes.set_title(f"{len(clusters)} clusters, top-down")
    figure.tight_layout()
    figure.savefig(path)
    plt.close(figure)


if __name__ == "__main__":
    sys.exit(main())
