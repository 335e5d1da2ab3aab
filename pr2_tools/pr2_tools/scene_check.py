"""scene_check: recognise the objects of simulator scenes with a model, against ground truth.

    python -m pr2_tools.scene_check [--model M] [--scenes test1,test2,test3]
        [--random N]

For each scene: one full-resolution noisy frame -> filter_scene -> cluster_objects ->
recognise (the runtime path), then each cluster's true object is read off the
simulator's per-point object ids (the object owning most of its points). An object
counts as recognised when a cluster of its own carries its label.
"""
from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass

from pr2_perception.classifier import ModelError, ModelNotFoundError, load_model
from pr2_perception.paths import resolve_data_path
from pr2_perception.frames import IDENTITY
from pr2_perception.pipeline import cluster_objects, filter_scene, load_params, recognise
from . import defaults
from .ground_truth import NO_OWNER, match_clusters, select_catalogue

NO_OBJECT = "(none)"


@dataclass(frozen=True)
class SceneResult:
    scene: str
    objects: list[str]
    """The scene's objects (ground truth)."""
    detections: list[tuple[str, str, float, int]]
    """Per cluster: (true object, predicted label, confidence, points)."""

    @property
    def recognised(self) -> list[str]:
        return [o for o in self.objects
                if any(t == o and p == o for t, p, _, _ in self.detections)]

    @property
    def score(self) -> str:
        return f"{len(self.recognised)}/{len(self.objects)}"


def cluster_truth(clusters, frame) -> list[str]:
    """The object owning most points of each cluster (NO_OBJECT when under half are any's),
    read off the frame's per-point object ids (furniture and haze points are nobody's)."""
    ids = frame.object_ids[:frame.n_camera_points]
    on_object = ids >= 0
    owner, _ = match_clusters(clusters, frame.cloud.xyz[:frame.n_camera_points][on_object],
                              ids[on_object], len(frame.object_names))
    return [NO_OBJECT if o == NO_OWNER else frame.object_names[o] for o in owner]


def scene_names(text: str) -> list[str]:
    """Scene names (or YAML paths) of a comma-separated option."""
    return [name.strip() for name in text.split(",") if name.strip()]


def check_scene(scene, model, params, catalogue=None, seed: int = defaults.SEED) -> SceneResult:
    from pr2_sim.simulator import Simulator

    sim = Simulator(scene, catalogue=catalogue, noise=True, seed=seed)
    try:
        frame = sim.capture()
    finally:
        sim.close()
    objects, _, _ = filter_scene(frame.cloud, params, to_working=IDENTITY)  # sim: world, z up
    clusters, _ = cluster_objects(objects, params)
    labels, confidences, _ = recognise(clusters, model, params)
    truths = cluster_truth(clusters, frame)
    detections = [(t, p, float(c), len(cl))
                  for t, p, c, cl in zip(truths, labels, confidences, clusters)]
    return SceneResult(sim.scene.name, list(sim.object_names), detections)


def check_scenes(scenes, model, params, catalogue=None,
                 seed: int = defaults.SEED) -> list[SceneResult]:
    """``check_scene`` of each scene (a name, a YAML path or a pr2_sim Scene), in order."""
    return [check_scene(scene, model, params, catalogue, seed) for scene in scenes]


def report(results) -> str:
    lines = []
    for result in results:
        lines.append(f"{result.scene}: {result.score} recognised")
        for truth, label, confidence, points in result.detections:
            mark = "ok" if truth == label else "WRONG"
            lines.append(f"  {truth:14s} -> {label:14s} {confidence:.2f}  {points:5d} points"
                         f"  {mark}")
        missing = [o for o in result.objects if o not in result.recognised]
        clustered = {t for t, _, _, _ in result.detections}
        for name in missing:
            why = ("mislabelled" if name in clustered
                   else "no cluster of its own (hidden, or merged)")
            lines.append(f"  not recognised: {name}: {why}")
    return "\n".join(lines)


def summary(results) -> str:
    found = sum(len(r.recognised) for r in results)
    total = sum(len(r.objects) for r in results)
    clustered = sum(len(set(r.objects) & {t for t, _, _, _ in r.detections}) for r in results)
    return (f"total: {found}/{total} objects recognised in {len(results)} scenes "
            f"({found}/{clustered} of those with a cluster of their own)")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="scene_check", description=__doc__.splitlines()[0])
    parser.add_argument("--model", help="model file (default: the params file's model_path)")
    parser.add_argument("--params", help="perception params file (default: config/perception.yaml)")
    parser.add_argument("--scenes", default=",".join(defaults.TEST_SCENES),
                        help="comma-separated scene names or YAML paths")
    parser.add_argument("--models-dir", action="append", metavar="DIR",
                        help="a folder of your own object models, added to the simulator's "
                             "catalogue (as capture_features --models-dir); repeatable")
    parser.add_argument("--seed", type=int, default=defaults.SEED,
                        help="noise seed of the frames")
    parser.add_argument("--random", type=int, default=0, metavar="N",
                        help="also N random scenes (pr2_sim.scenes.random_scene, seeds 0..N-1)")
    parser.add_argument("--random-objects", type=int, default=6, metavar="K",
                        help="objects per random scene (default 6)")
    args = parser.parse_args(argv)
    try:
        params = load_params(args.params or defaults.params_file())
        model_path = resolve_data_path(args.model) if args.model else defaults.model_path(params)
        model = load_model(model_path, params.classifier.feature_config)
        catalogue = select_catalogue(args.models_dir, None) if args.models_dir else None
        scenes = scene_names(args.scenes)
        if args.random:
            from pr2_sim.scenes import random_scene

            scenes += [random_scene(args.random_objects, seed, catalogue)
                       for seed in range(args.random)]
        results = check_scenes(scenes, model, params, catalogue, args.seed)
    except (OSError, ValueError, ModelError, ModelNotFoundError) as error:
        print(f"scene_check: error: {error}", file=sys.stderr)
        return 2
    print(report(results))
    print(summary(results))
    return 0 if all(len(r.recognised) == len(r.objects) for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())
