"""scene_check: recognise the objects of simulator scenes with a model, against ground truth.

    python -m pr2_tools.scene_check [--model M] [--scenes test1,test2,test3]
        [--random N] [--lights [N]] [--turn YAWS] [--leave-out OBJECTS] [--resolution WxH]

For each scene: one full-resolution noisy frame -> filter_scene -> cluster_objects ->
recognise (the runtime path), then each cluster's true object is read off the
simulator's per-point object ids (the object owning most of its points). An object
counts as recognised when a cluster of its own carries its label. A cluster labelled
unknown is listed with why: the SVC's guess, each open-set test's distance over its
threshold, whether another cluster may hide part of it and whether the image's edge cuts
it (from the frame's camera, as the classifier node knows it from CameraInfo and tf); the
summary counts the known objects labelled unknown and those labelled as another object.
``--leave-out`` measures
the other side of the open set in the same scenes: how many clusters of an object the
model never saw come out unknown.

A scene whose pick list turns the robot to look (turn_to_look of
pr2_pick_place/config/pick_list_N.yaml: the challenge turns to each wing) is checked
once per turn, with the robot's world joint at that yaw: each view's objects are
those the camera sees (at least cluster_min_size of their points). ``--turn``
gives the yaws for every scene instead. A scene with a perception file of its own
(pr2_tools.defaults.SCENE_CONFIG) is checked with it unless ``--params`` is given.

``--lights [N]`` renders every scene again under lights and sensors no training capture
had: the course's light, named extremes (dim, bright, warm, cold) and N random lights and
sensors drawn from a seed stream of their own (``--light-seed``), and prints one row per
light: objects recognised of those with a cluster of their own ("visible"), and how many
known objects were labelled unknown.
"""
from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass

from pr2_perception.classifier import ModelError, ModelNotFoundError, load_model
from pr2_perception.paths import resolve_data_path
from pr2_perception.frames import IDENTITY
from pr2_perception.classifier import UNKNOWN_LABEL
from pr2_perception.pipeline import (classify_clusters, cluster_objects, featurise,
                                     filter_scene, load_params)
from . import defaults
from .ground_truth import NO_OWNER, match_clusters, select_catalogue

NO_OBJECT = "(none)"
DEFAULT_HELD_OUT_LIGHTS = 6
DEFAULT_LIGHT_SEED = 1000
# Not capture_features' light stream: held-out lights never coincide with training ones.
_HELD_OUT_STREAM = 0xC4ECC


@dataclass(frozen=True)
class SceneResult:
    scene: str
    objects: list[str]
    """The scene's objects (ground truth)."""
    detections: list[tuple[str, str, float, int]]
    """Per cluster: (true object, predicted label, confidence, points)."""
    notes: tuple[str, ...] = ()
    """Per cluster, why it is unknown ('' when it is not): the SVC's guess, each open-set
    test's distance over its threshold, and whether another cluster may hide part of it."""

    @property
    def recognised(self) -> list[str]:
        return [o for o in self.objects
                if any(t == o and p == o for t, p, _, _ in self.detections)]

    @property
    def score(self) -> str:
        return f"{len(self.recognised)}/{len(self.objects)}"

    @property
    def visible(self) -> list[str]:
        """The objects with a cluster of their own."""
        return [o for o in self.objects if any(t == o for t, _, _, _ in self.detections)]

    @property
    def false_unknowns(self) -> int:
        """Clusters of a known object labelled unknown."""
        return sum(1 for t, p, _, _ in self.detections if t in self.objects and p == UNKNOWN_LABEL)


def owners(clusters, xyz, ids, names) -> list[str]:
    """The object owning most points of each cluster (NO_OBJECT when under half are any's),
    read off true points ``xyz`` and their object ``ids`` (indices into ``names``;
    negative for furniture and haze, which are nobody's)."""
    on_object = ids >= 0
    owner, _ = match_clusters(clusters, xyz[on_object], ids[on_object], len(names))
    return [NO_OBJECT if o == NO_OWNER else names[o] for o in owner]


def cluster_truth(clusters, frame, cloud=None) -> list[str]:
    """``owners`` of the clusters by a simulator frame's camera points; ``cloud``: the
    frame's cloud as the sensor gave it, when not ``frame.cloud``."""
    n = frame.n_camera_points
    xyz = (frame.cloud if cloud is None else cloud).xyz
    return owners(clusters, xyz[:n], frame.object_ids[:n], frame.object_names)


def objects_in_view(ids, names, min_points: int) -> list[str]:
    """The ``names`` with at least ``min_points`` of the true points' ``ids``."""
    import numpy as np

    seen = np.bincount(ids[ids >= 0], minlength=len(names))
    return [name for name, count in zip(names, seen) if count >= min_points]


def recognise_view(name: str, cloud, truth_xyz, truth_ids, names, objects, model,
                   params, image=None) -> SceneResult:
    """A world-frame (z up) cloud through the runtime path (filter_scene -> cluster_objects
    -> classify_clusters, with the camera's ``image`` in the world when known), each
    cluster's object read off the true points (``owners``): the SceneResult of a view whose
    objects are ``objects``."""
    objects_cloud, _, _ = filter_scene(cloud, params, to_working=IDENTITY)
    clusters, _ = cluster_objects(objects_cloud, params)
    recognition = classify_clusters(clusters, model, params, image)
    detections = [(t, p, float(c), len(cl)) for t, p, c, cl in
                  zip(owners(clusters, truth_xyz, truth_ids, names), recognition.labels,
                      recognition.confidences, clusters)]
    return SceneResult(name, objects, detections,
                       unknown_notes(clusters, recognition, model, params, image))


def scene_names(text: str) -> list[str]:
    """Scene names (or YAML paths) of a comma-separated option."""
    return [name.strip() for name in text.split(",") if name.strip()]


def check_scene(scene, model, params, catalogue=None, seed: int = defaults.SEED,
                turn: float | None = None, resolution: tuple[int, int] | None = None) -> SceneResult:
    return check_scene_lights(scene, model, params, [None], catalogue, seed, turn, resolution)[0]


def scene_turns(scene) -> list[float]:
    """The yaws (rad) the scene's pick list turns the robot to look, without the turn back
    to 0 (none for a scene without a pick list or turns): the views the runtime sees."""
    import yaml

    from pr2_perception.paths import config_dir

    name = getattr(scene, "name", scene)
    number = defaults.SCENE_NUMBERS.get(name)
    pick_list = config_dir("pr2_pick_place") / f"pick_list_{number}.yaml"
    if number is None or not pick_list.is_file():
        return []
    mover = (yaml.safe_load(pick_list.read_text()) or {}).get("mover_node", {})
    turns = (mover.get("ros__parameters") or {}).get("turn_to_look") or []
    return [float(yaw) for yaw in turns if float(yaw) != 0.0]


def check_scene_lights(scene, model, params, lights, catalogue=None,
                       seed: int = defaults.SEED, turn: float | None = None,
                       resolution: tuple[int, int] | None = None) -> list[SceneResult]:
    """``check_scene`` of one scene under each of ``lights`` (pr2_sim.lighting.Conditions;
    None: the world as built, the simulator's own frame), one simulator for all; ``turn``:
    the robot's world-joint yaw (rad), the view's objects then those the camera sees;
    ``resolution``: the camera's (width, height), the simulator's default when None."""
    import numpy as np
    from pr2_sim.lighting import apply_light, apply_sensor
    from pr2_sim.simulator import Simulator

    size = {} if resolution is None else dict(width=resolution[0], height=resolution[1])
    sim = Simulator(scene, catalogue=catalogue, noise=True, seed=seed, **size)
    results = []
    try:
        name, in_view = sim.scene.name, list(sim.object_names)
        if turn is not None:
            sim.command_world_joint(turn)
            while not sim.advance_world_joint(1.0):
                pass
            name = f"{name} (yaw {turn:g})"
        for number, conditions in enumerate(lights):
            cloud = None
            if conditions is None:
                frame = sim.capture()
            else:
                # The camera renders afresh: the simulator's cached view had another light.
                rng = np.random.default_rng([seed, number])
                apply_light(sim.model, sim.data, conditions)
                frame = sim.camera.frame(sim.data, sim.geom_to_object, list(sim.object_names), rng)
                cloud = apply_sensor(frame.cloud, frame.n_camera_points, frame.pose.position,
                                     conditions, rng)
            scene_cloud = frame.cloud if cloud is None else cloud
            n = frame.n_camera_points
            if turn is not None:  # the objects in view
                in_view = objects_in_view(frame.object_ids[:n], sim.object_names,
                                          params.cluster.cluster_min_size)
            results.append(recognise_view(name, scene_cloud, scene_cloud.xyz[:n],
                                          frame.object_ids[:n], frame.object_names, in_view,
                                          model, params, frame.camera_image))
    finally:
        sim.close()
    return results


def unknown_notes(clusters, recognition, model, params, image=None) -> tuple[str, ...]:
    """Per cluster, why it is unknown (see SceneResult.notes), '' for the others; ``image``:
    the camera's image, as classify_clusters had it."""
    import numpy as np
    from pr2_perception.classifier import novelties
    from pr2_perception.occlusion import cut_by_image_edge, occluded

    notes = [""] * len(clusters)
    rows = [i for i, label in enumerate(recognition.labels) if label == UNKNOWN_LABEL]
    if not rows or model is None:
        return tuple(notes)
    views = [c.xyz for c in clusters]
    hidden = occluded(views, params.classifier.viewpoint)
    cut = np.zeros(len(clusters), bool) if image is None else cut_by_image_edge(views, image)
    features = np.stack([featurise(clusters[i], model.feature_config,
                                   params.classifier.viewpoint) for i in rows])
    terms = novelties(model, features, [recognition.guesses[i] for i in rows], (hidden | cut)[rows])
    for i, (colour, size) in zip(rows, terms):
        notes[i] = (f"guess {recognition.guesses[i]}, colour {colour:.2f}, size {size:.2f}"
                    + (", may be partly hidden" if hidden[i] else "")
                    + (", cut by the image's edge" if cut[i] else ""))
    return tuple(notes)


def held_out_lights(count: int, seed: int = DEFAULT_LIGHT_SEED) -> dict:
    """``{name: Conditions}``: the course's light, the named extremes of the training
    ranges (perfect sensor: the light alone), and ``count`` random lights with random
    sensors from a seed stream no capture uses."""
    import dataclasses

    import numpy as np
    from pr2_sim.lighting import COURSE, sample_light, sample_sensor

    lights = {
        "course": None,  # the world as built: the simulator's own frame
        "dim (0.4x, ambient 0.2)": dataclasses.replace(COURSE, intensity=0.4, ambient=0.2),
        "bright (1.6x, ambient 0.6)": dataclasses.replace(COURSE, intensity=1.6, ambient=0.6),
        "warm sun": dataclasses.replace(COURSE, temperature=-1.0, ambient_temperature=-0.6),
        "cold sun": dataclasses.replace(COURSE, temperature=1.0, ambient_temperature=0.6),
    }
    rng = np.random.default_rng(np.random.SeedSequence([seed, _HELD_OUT_STREAM]))
    for number in range(count):
        light = sample_sensor(sample_light(rng), rng)
        lights[f"random {number} (T {light.temperature:+.2f}, {light.intensity:.2f}x, "
               f"exposure {light.exposure:.2f}, gamma {light.gamma:.2f})"] = light
    return lights


def light_table(names, results_by_light) -> str:
    """A markdown table: per light, each scene's recognised/visible, the total and the
    false unknowns."""
    scenes = [r.scene for r in next(iter(results_by_light.values()))]
    header = ("| light | " + " | ".join(scenes) + " | recognised / visible | "
              "known objects labelled unknown |")
    lines = [header, "|" + "---|" * (len(scenes) + 3)]
    for name in names:
        results = results_by_light[name]
        found = sum(len(r.recognised) for r in results)
        visible = sum(len(r.visible) for r in results)
        unknown = sum(r.false_unknowns for r in results)
        cells = [f"{len(r.recognised)}/{len(r.visible)}" for r in results]
        lines.append(f"| {name} | " + " | ".join(cells)
                     + f" | {found}/{visible} ({100 * found / max(visible, 1):.1f} %) | {unknown} |")
    return "\n".join(lines)


def check_scenes(scenes, model, params, catalogue=None, seed: int = defaults.SEED,
                 resolution: tuple[int, int] | None = None) -> list[SceneResult]:
    """``check_scene`` of each scene (a name, a YAML path or a pr2_sim Scene), in order;
    ``scenes`` may hold (scene, turn) pairs (see ``scene_views``)."""
    views = [scene if isinstance(scene, tuple) else (scene, None) for scene in scenes]
    return [check_scene(scene, model, params, catalogue, seed, turn, resolution)
            for scene, turn in views]


def scene_views(scenes, turns: list[float] | None = None) -> list[tuple[object, float | None]]:
    """(scene, turn) per view: each scene at each of ``turns``, or, when None, at its pick
    list's turns (``scene_turns``) or straight ahead."""
    return [(scene, turn) for scene in scenes
            for turn in ((scene_turns(scene) or [None]) if turns is None else turns)]


def report(results) -> str:
    lines = []
    for result in results:
        lines.append(f"{result.scene}: {result.score} recognised")
        notes = result.notes or ("",) * len(result.detections)
        for (truth, label, confidence, points), note in zip(result.detections, notes):
            mark = "ok" if truth == label else "WRONG"
            lines.append(f"  {truth:14s} -> {label:14s} {confidence:.2f}  {points:5d} points"
                         f"  {mark}" + (f"  ({note})" if note else ""))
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
    known = sum(1 for r in results for t, _, _, _ in r.detections if t in r.objects)
    unknown = sum(r.false_unknowns for r in results)
    wrong = sum(1 for r in results for t, p, _, _ in r.detections
                if t in r.objects and p not in (t, UNKNOWN_LABEL))
    return (f"total: {found}/{total} objects recognised in {len(results)} scenes "
            f"({found}/{clustered} of those with a cluster of their own); of {known} clusters "
            f"of known objects, {unknown} labelled unknown, {wrong} labelled another object")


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
    parser.add_argument("--lights", type=int, nargs="?", const=DEFAULT_HELD_OUT_LIGHTS,
                        metavar="N",
                        help="also under held-out lights: the course's, dim, bright, warm, cold "
                             f"and N random ones with random sensors (default N "
                             f"{DEFAULT_HELD_OUT_LIGHTS}); prints a table per light")
    parser.add_argument("--light-seed", type=int, default=DEFAULT_LIGHT_SEED,
                        help=f"seed of the random held-out lights (default {DEFAULT_LIGHT_SEED})")
    parser.add_argument("--leave-out", metavar="OBJECTS",
                        help="comma-separated objects ('all': every one): per object, a model "
                             "trained on the dataset without it (as train_svm's "
                             "leave-one-object-out) checks the scenes, and the share of that "
                             "object's clusters labelled unknown is printed")
    parser.add_argument("--dataset", help="the dataset --leave-out trains on (default: the "
                                          "shipped training_set.npz)")
    parser.add_argument("--turn", metavar="YAWS",
                        help="comma-separated world-joint yaws (rad) to check every scene at, "
                             "one view each (default: the scene's pick list's turn_to_look, "
                             "e.g. 1.57,-1.57 for the challenge; straight ahead without)")
    parser.add_argument("--resolution", metavar="WxH",
                        help="the simulator camera's width x height in pixels (default: "
                             "1024x576, the course's), as bringup's width:= and height:=")
    args = parser.parse_args(argv)
    try:
        turns = None if args.turn is None else _yaws(args.turn)
        resolution = None if args.resolution is None else _resolution(args.resolution)
        scenes = scene_names(args.scenes)
        catalogue = select_catalogue(args.models_dir, None) if args.models_dir else None
        if args.random:
            from pr2_sim.scenes import random_scene

            scenes += [random_scene(args.random_objects, seed, catalogue)
                       for seed in range(args.random)]
        views = scene_views(scenes, turns)
        by_views = params_groups(views, args.params)
        if args.leave_out:
            print(leave_out_table(args.leave_out, views, args.params, args.dataset, catalogue,
                                  args.seed, resolution))
            return 0
        results, by_scene = [], []
        lights = held_out_lights(args.lights, args.light_seed) if args.lights is not None else {}
        for params_path, group in by_views.items():
            params = load_params(params_path)
            model_path = resolve_data_path(args.model) if args.model else defaults.model_path(params)
            model = load_model(model_path, params.classifier.feature_config)
            if args.lights is not None:
                by_scene += [check_scene_lights(scene, model, params, list(lights.values()),
                                                catalogue, args.seed, turn, resolution)
                             for scene, turn in group]
            else:
                results += check_scenes(group, model, params, catalogue, args.seed, resolution)
        if args.lights is not None:
            by_light = {name: [results[i] for results in by_scene]
                        for i, name in enumerate(lights)}
    except (OSError, ValueError, ModelError, ModelNotFoundError) as error:
        print(f"scene_check: error: {error}", file=sys.stderr)
        return 2
    if args.lights is not None:
        for name, light_results in by_light.items():
            print(f"== {name}")
            print(report(light_results))
        print(light_table(list(by_light), by_light))
        every = [r for light_results in by_light.values() for r in light_results]
        return 0 if all(len(r.recognised) == len(r.visible) for r in every) else 1
    print(report(results))
    print(summary(results))
    return 0 if all(len(r.recognised) == len(r.objects) for r in results) else 1


def leave_out_table(names: str, views, params_path, dataset_path, catalogue, seed,
                    resolution: tuple[int, int] | None = None) -> str:
    """Per object of ``names`` ('all': every dataset label): the share of its clusters in
    ``views`` labelled unknown by a model trained and calibrated without it."""
    import numpy as np

    from pr2_perception.classifier import fit_open_set

    from .dataset import light_groups, read_dataset

    params = load_params(params_path)
    dataset = read_dataset(resolve_data_path(dataset_path) if dataset_path
                           else defaults.dataset_path())
    labels, groups = np.asarray(dataset.labels), light_groups(dataset)
    chosen = sorted(set(labels)) if names.strip() == "all" else scene_names(names)
    missing = [n for n in chosen if n not in set(labels)]
    if missing:
        raise ValueError(f"--leave-out {missing}: not in the dataset, which has "
                         f"{', '.join(sorted(set(labels)))}")
    lines = ["| left out | its clusters | labelled unknown |", "|---|---|---|"]
    for name in chosen:
        others = labels != name
        model = fit_open_set(dataset.features[others], labels[others],
                             params.classifier.feature_config,
                             None if groups is None else groups[others])
        results = check_scenes(views, model, params, catalogue, seed, resolution)
        mine = [p for r in results for t, p, _, _ in r.detections if t == name]
        share = np.mean([p == UNKNOWN_LABEL for p in mine]) if mine else float("nan")
        lines.append(f"| {name} | {len(mine)} | {100 * share:.1f} % |")
    return "\n".join(lines)


def _resolution(text: str) -> tuple[int, int]:
    width, sep, height = text.lower().partition("x")
    if not (sep and width.strip().isdigit() and height.strip().isdigit()):
        raise ValueError(f"--resolution {text!r}: give WIDTHxHEIGHT in pixels, e.g. 640x360")
    return int(width), int(height)


def _yaws(text: str) -> list[float]:
    try:
        return [float(yaw) for yaw in scene_names(text)]
    except ValueError:
        raise ValueError(f"--turn {text!r}: give comma-separated yaws in rad, e.g. 1.57,-1.57") from None


def params_groups(views, params: str | None) -> dict:
    """The views by the perception params file they are checked with: ``params`` for all,
    else each scene's own (pr2_tools.defaults.SCENE_CONFIG) or config/perception.yaml."""
    from pr2_perception.paths import config_dir

    groups: dict = {}
    for scene, turn in views:
        own = defaults.SCENE_CONFIG.get(getattr(scene, "name", scene), {}).get("perception")
        path = params or (config_dir() / own if own else defaults.params_file())
        groups.setdefault(path, []).append((scene, turn))
    return groups


if __name__ == "__main__":
    sys.exit(main())
