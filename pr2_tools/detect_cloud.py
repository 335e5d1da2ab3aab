"""detect_cloud: run filter -> cluster -> classify on a cloud file and print YAML.

    detect_cloud FILE [--model M] [--params config/perception.yaml] [--image out.png]

FILE is a world-frame ``.pcd`` or ``.npz`` cloud (e.g. one captured from
/pr2/world/points). Output (stdout, YAML): one entry per detection with its
label, confidence, centroid and point count, then each stage's time in ms.
Without a usable model every cluster is labelled ``unknown`` and the reason
goes to stderr. ``--image`` writes a top-down PNG of the clusters, one
colour per cluster, labelled.
"""
from __future__ import annotations

import argparse
import sys
import time

import yaml

from pr2_perception.classifier import ModelError, ModelNotFoundError, UNKNOWN_LABEL, load_model
from pr2_perception.cloud_io import read_cloud
from pr2_perception.pipeline import cluster_objects, filter_scene, load_params, recognise, warm_up
from .defaults import model_path as default_model_path


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="detect_cloud", description="Detect and recognise tabletop objects in a cloud file.")
    parser.add_argument("file", help="world-frame cloud, .pcd or .npz")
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
        cloud = read_cloud(args.file)
        read_time = time.perf_counter() - start
    except (OSError, ValueError) as error:
        print(f"detect_cloud: error: {error}", file=sys.stderr)
        return 2

    # The default is found as the classifier node finds it, so it works from any directory.
    model_path = args.model or default_model_path(params)
    model = None
    try:
        model = load_model(model_path, params.classifier.feature_config)
    except (ModelNotFoundError, ModelError) as error:
        print(f"detect_cloud: warning: {error}; clusters are labelled '{UNKNOWN_LABEL}'",
              file=sys.stderr)

    warm_up()
    objects, table, times = filter_scene(cloud, params)
    clusters, cluster_times = cluster_objects(objects, params)
    times.update(cluster_times)
    labels, confidences, recognise_times = recognise(clusters, model, params)
    times.update(recognise_times)

    detections = []
    for cluster, label, confidence in zip(clusters, labels, confidences):
        centroid = cluster.centroid()
        detections.append({
            "label": label,
            "confidence": round(float(confidence), 4),
            "centroid": {axis: round(float(v), 4) for axis, v in zip("xyz", centroid)},
            "points": len(cluster),
        })
    report = {
        "file": str(args.file),
        "model": str(model_path) if model is not None else None,
        "input_points": len(cloud),
        "table_points": len(table),
        "detections": detections,
        "stage_times_ms": {"read": round(read_time * 1e3, 2),
                           **{k: round(v * 1e3, 2) for k, v in times.items()}},
    }
    sys.stdout.write(yaml.safe_dump(report, sort_keys=False, default_flow_style=None))
    if args.image:
        try:
            write_top_down_image(args.image, table, clusters, labels)
        except OSError as error:
            print(f"detect_cloud: error: cannot write {args.image}: {error}", file=sys.stderr)
            return 2
    return 0


def write_top_down_image(path, table, clusters, labels) -> None:
    """Top-down view (x up, y to the left, as seen from above the robot)."""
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
