"""capture_features: a training dataset from simulated captures (or recorded clouds), through
the runtime path.

    capture_features [--objects a,b] [--per-object N] [--seed S] [--train]
    capture_features --from-clouds DIR [--topic T] [--params P] [--train]

Each capture puts one catalogue object on the front table of the task's world (the robot,
the furniture, the head camera at its real 1024 x 576 resolution, shadows, the reference
noise model) at a random place and yaw (standing upright as in the task's scenes, or, for
a quarter of the captures by default, lying on a random face of its box, so that a
toppled object is still recognised), and runs exactly what the perception nodes run on
the frame: ``filter_scene`` and ``cluster_objects`` with the runtime parameters
(``--params``), then ``featurise`` of the object's cluster with the runtime feature
configuration. What is trained is therefore what is recognised. A capture whose object
yields no cluster of its own is retried at a new pose (and counted).

Lights and sensors vary (``--lights N``, ``pr2_sim.lighting``): N lights are drawn from the
seed (colour from warm to cold, 0.4 to 1.6 times the course's intensity, direction,
ambient), capture i of each object is lit by light i mod N, and each capture draws its own
sensor settings (white balance, exposure, tone response, colour noise, depth noise growing
with the square of the distance). The dataset records every row's light number and settings, so a model can
be cross-validated on lights it was not trained under. ``--lights 0`` is the course's world
as built, with a perfect sensor.

``--camera-mount X,Y,Z,PITCH`` captures through a camera fixed there instead of the PR2's
head (e.g. straight above the table), for a camera mounted so: the normals' histograms
describe an object as its camera sees it. The classifier's viewpoint becomes X, Y, Z, in
the dataset's params and in the features; the model runs with it.

Every capture draws its pose, sensor and noise from generators seeded by (seed, object
name, capture index), so a dataset does not depend on the number of worker processes, and
the same arguments always write a byte-identical file. Workers (``--jobs``, default: one per
core) each own a renderer (EGL contexts are per process).

``--from-clouds DIR`` captures nothing: it takes recorded clouds of real objects instead,
one folder of cloud files or bags per label (``recorded_clouds``), through the same filter,
cluster and feature path (the largest cluster of each cloud), and writes the same dataset
format. Without ``--params`` they get the built-in defaults, as detect_cloud's files do.

``--train`` then trains on the new dataset as ``train_svm`` does (model, report, confusion
matrices; ``train_svm.train_and_check``): adding an object is adding its folder to
models/objects (or a folder of its recorded clouds) and running ``capture_features --train``.
"""
from __future__ import annotations

import argparse
import multiprocessing
import os
import sys
import time
import zlib
from pathlib import Path

import numpy as np
from tqdm import tqdm

from pr2_perception.frames import IDENTITY
from pr2_perception.pipeline import cluster_objects, featurise, filter_scene, load_params
from pr2_sim.camera import HEIGHT, WIDTH
from . import defaults, recorded_clouds, train_svm
from .dataset import Dataset, point_summary, write_dataset
from .ground_truth import NO_OWNER, match_clusters, select_catalogue

DEFAULT_PER_OBJECT = 120
DEFAULT_LYING_SHARE = 0.25
DEFAULT_LIGHTS = 24
MAX_ATTEMPTS = 20
# Streams of the seed besides the captures' own: the lights, and each capture's sensor.
_LIGHT_STREAM, _SENSOR_STREAM = 0x11647, 0x5E4503

def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="capture_features",
        description="Capture training features of catalogue objects in the simulator, or take "
                    "them from recorded clouds of real objects (--from-clouds), through the "
                    "runtime filter/cluster/feature path.")
    parser.add_argument("--models-dir", action="append", metavar="DIR",
                        help="a folder of your own object models (one sub-folder with an "
                             "object.yaml per object), added to the simulator's catalogue "
                             "(models/objects, then $PR2_SIM_OBJECTS_DIR) as the sim node's "
                             "objects_dirs adds it; repeat, or separate folders with "
                             f"'{os.pathsep}'. Object names must be unique across folders")
    parser.add_argument("--objects", help="comma-separated object names, with --from-clouds "
                                          "label folders (default: all)")
    parser.add_argument("--per-object", type=int, default=DEFAULT_PER_OBJECT, metavar="N",
                        help=f"captures per object (default {DEFAULT_PER_OBJECT})")
    parser.add_argument("--seed", type=int, default=defaults.SEED,
                        help=f"random seed (default {defaults.SEED})")
    parser.add_argument("--params", help="perception params file (default: config/perception.yaml; "
                                         "with --from-clouds the built-in defaults: no workspace "
                                         "hint, auto-levelling, as detect_cloud)")
    parser.add_argument("--width", type=int, default=WIDTH,
                        help=f"camera width, px (default {WIDTH}, the real camera)")
    parser.add_argument("--height", type=int, default=HEIGHT,
                        help=f"camera height, px (default {HEIGHT}; keep 16:9)")
    parser.add_argument("--lying-share", type=float, default=DEFAULT_LYING_SHARE, metavar="F",
                        help="share of captures with the object lying on a random face of its "
                             f"box instead of standing upright (default {DEFAULT_LYING_SHARE})")
    parser.add_argument("--tilt", type=float, default=0.02, metavar="RAD",
                        help="std of a small random roll and pitch (default 0.02 rad)")
    parser.add_argument("--lights", type=int, default=DEFAULT_LIGHTS, metavar="N",
                        help="N random lights, capture i of each object under light i mod N, "
                             "each capture with its own sensor settings (pr2_sim.lighting); "
                             f"0: the course's light and a perfect sensor (default {DEFAULT_LIGHTS})")
    parser.add_argument("--clusters", metavar="FILE",
                        help="also write every capture's object cluster (points, colours) to "
                             "this .npz, to compare feature variants without capturing again "
                             "(python -m pr2_tools.colour_study FILE)")
    parser.add_argument("--camera-mount", metavar="X,Y,Z,PITCH",
                        help="capture through a camera fixed at X, Y, Z (m, the robot's frame) "
                             "looking ahead PITCH rad down, not the PR2's head: a model for "
                             "a camera mounted there (the classifier's viewpoint becomes X, Y, Z)")
    parser.add_argument("--no-shadows", action="store_true",
                        help="render without shadows (faster; the runtime has them)")
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1,
                        help="worker processes (default: one per core)")
    parser.add_argument("--output", "-o", help="dataset file (default "
                                               "models/classifier/training_set.npz)")
    parser.add_argument("--quiet", action="store_true",
                        help="no progress bars (there are none when stderr is not a terminal)")
    recorded = parser.add_argument_group("real objects: recorded clouds instead of the simulator")
    recorded.add_argument("--from-clouds", metavar="DIR",
                          help="DIR holds one folder per label (the folder's name) of .pcd, "
                               ".ply or .npz clouds and/or rosbag2 bags (ros2 bag record -o "
                               "DIR/<label>), each cloud one object on a support surface; "
                               "the largest cluster of each is a row")
    recorded.add_argument("--topic", help="with --from-clouds: the bags' PointCloud2 topic "
                                          "(default: each bag's only one)")
    training = parser.add_argument_group("one-command retrain")
    training.add_argument("--train", action="store_true",
                          help="train_svm on the new dataset afterwards (model, report, images)")
    training.add_argument("--model", help="with --train: model file (default: the params "
                                          "file's model_path, models/classifier/model.skops)")
    training.add_argument("--report-dir", help="with --train: confusion matrix folder "
                                               "(default docs/images)")
    training.add_argument("--check-scenes", nargs="?", const=",".join(defaults.TEST_SCENES),
                          help="with --train: recognise these simulator scenes with the new "
                               f"model (default {','.join(defaults.TEST_SCENES)})")
    return parser


# --------------------------------------------------------------------------- one capture

def capture_seed(seed: int, name: str, index: int) -> np.random.SeedSequence:
    """The seed of capture ``index`` of ``name``: independent of the other objects and of
    how captures are spread over workers."""
    return np.random.SeedSequence([seed, zlib.crc32(name.encode("utf-8")), index])


def object_cluster(clusters, object_cloud):
    """The cluster made of the object's points (at least half of its points match the
    object's true camera points, and most of them of all such clusters), or None."""
    owner, matched = match_clusters(clusters, object_cloud.xyz,
                                    np.zeros(len(object_cloud), dtype=np.int64), 1)
    matched = np.where(owner != NO_OWNER, matched, 0)
    if not matched.any():
        return None
    return clusters[int(matched.argmax())]  # of equals, the first


def capture_lights(seed: int, count: int) -> list:
    """The ``count`` lights of a dataset of ``seed`` (pr2_sim.lighting.sample_light)."""
    from pr2_sim.lighting import sample_light

    rng = np.random.default_rng(np.random.SeedSequence([seed, _LIGHT_STREAM]))
    return [sample_light(rng) for _ in range(count)]


def capture_conditions(seed: int, name: str, index: int, lights: list):
    """The light (``lights[index % len(lights)]``) and sensor of capture ``index`` of
    ``name``; None without lights (the world as built)."""
    from pr2_sim.lighting import sample_sensor

    if not lights:
        return None
    rng = np.random.default_rng(np.random.SeedSequence(
        [seed, zlib.crc32(name.encode("utf-8")), index, _SENSOR_STREAM]))
    return sample_sensor(lights[index % len(lights)], rng)


def capture_cluster(station, name: str, index: int, seed: int, params, lying_share: float,
                    conditions=None):
    """``(cluster or None, attempts)``: the object's cluster in capture ``index`` of ``name``
    under ``conditions`` (see ``capture_conditions``)."""
    rng = np.random.default_rng(capture_seed(seed, name, index))
    for attempt in range(1, MAX_ATTEMPTS + 1):
        pose = "faces" if rng.random() < lying_share else "upright"
        capture = station.capture(name, rng, noise=True, pose=pose, conditions=conditions)
        objects, _, _ = filter_scene(capture.cloud, params, to_working=IDENTITY)  # sim: world, z up
        clusters, _ = cluster_objects(objects, params)
        cluster = object_cluster(clusters, capture.object_cloud)
        if cluster is not None:
            return cluster, attempt
    return None, MAX_ATTEMPTS


def capture_sample(station, name: str, index: int, seed: int, params, lying_share: float,
                   conditions=None):
    """``(features or None, points, attempts)`` of capture ``index`` of ``name``."""
    cluster, attempts = capture_cluster(station, name, index, seed, params, lying_share,
                                        conditions)
    if cluster is None:
        return None, 0, attempts
    features = featurise(cluster, params.classifier.feature_config, params.classifier.viewpoint)
    return features, len(cluster), attempts


# --------------------------------------------------------------------------- workers

_WORKER: dict = {}


def _start_worker(catalogue, width, height, shadows, tilt, mount, params, seed, lying_share,
                  lights, keep_clusters):
    from pr2_sim.capture import TableCaptureStation

    _WORKER.update(station=TableCaptureStation(catalogue, width, height, shadows=shadows,
                                               tilt=tilt, camera_mount=mount),
                   params=params, seed=seed, lying_share=lying_share, lights=lights,
                   keep_clusters=keep_clusters)


def _work(task):
    """``(name, index, features, points, attempts, cluster arrays or None)``."""
    name, index = task
    w = _WORKER
    params = w["params"]
    conditions = capture_conditions(w["seed"], name, index, w["lights"])
    cluster, attempts = capture_cluster(w["station"], name, index, w["seed"], params,
                                        w["lying_share"], conditions)
    if cluster is None:
        return name, index, None, 0, attempts, None
    features = featurise(cluster, params.classifier.feature_config, params.classifier.viewpoint)
    kept = (cluster.xyz, cluster.rgb) if w["keep_clusters"] else None
    return name, index, features, len(cluster), attempts, kept


def _stop_worker():
    station = _WORKER.pop("station", None)
    if station is not None:
        station.close()


def _run(tasks, catalogue, args, params, progress) -> dict:
    results = {}
    init = (catalogue, args.width, args.height, not args.no_shadows, args.tilt, args.camera_mount,
            params,
            args.seed, args.lying_share, capture_lights(args.seed, args.lights),
            args.clusters is not None)
    jobs = max(1, min(args.jobs, len(tasks)))
    if jobs == 1:
        _start_worker(*init)
        try:
            for task in tasks:
                result = _work(task)
                results[task] = result
                progress.set_postfix_str(task[0], refresh=False)
                progress.update()
        finally:
            _stop_worker()
        return results
    # spawn: a fresh interpreter per worker, so no GL or Open3D state crosses a fork.
    context = multiprocessing.get_context("spawn")
    with context.Pool(jobs, initializer=_start_worker, initargs=init) as pool:
        for result in pool.imap_unordered(_work, tasks):
            results[result[:2]] = result
            progress.set_postfix_str(result[0], refresh=False)
            progress.update()
    return results


# --------------------------------------------------------------------------- main

# Options that shape simulated captures: with --from-clouds the clouds are given.
SIMULATOR_ONLY = ("per_object", "seed", "width", "height", "lying_share", "tilt", "no_shadows",
                  "jobs", "lights", "clusters", "camera_mount")


def _check_args(args, parser) -> None:
    if args.from_clouds is not None:
        given = [f"--{dest.replace('_', '-')}" for dest in SIMULATOR_ONLY
                 if getattr(args, dest) != parser.get_default(dest)]
        if given:
            raise ValueError(f"{', '.join(given)} shape(s) simulated captures; --from-clouds "
                             f"takes the clouds as they are")
        return
    if args.topic is not None:
        raise ValueError("--topic names the PointCloud2 topic of bags given with --from-clouds")
    if args.per_object < 1:
        raise ValueError(f"--per-object must be at least 1, got {args.per_object}")
    if args.jobs < 1:
        raise ValueError(f"--jobs must be at least 1, got {args.jobs}")
    if not 0.0 <= args.lying_share <= 1.0:
        raise ValueError(f"--lying-share must be within [0, 1], got {args.lying_share}")
    if args.tilt < 0:
        raise ValueError(f"--tilt must be >= 0, got {args.tilt}")
    if args.lights < 0:
        raise ValueError(f"--lights must be >= 0, got {args.lights}")
    if not (16 <= args.width <= 4096 and 9 <= args.height <= 4096):
        raise ValueError(f"camera size {args.width}x{args.height} is out of range")
    if args.camera_mount is not None:
        args.camera_mount = camera_mount(args.camera_mount)
        if args.check_scenes is not None:
            raise ValueError("--check-scenes sees the test scenes from the PR2's head, not from "
                             "--camera-mount; check the model from its mount with render_check")


def camera_mount(text: str) -> tuple[float, float, float, float]:
    """``(x, y, z, pitch)`` of a --camera-mount value; ValueError naming the problem."""
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 4 or not all(np.isfinite(values)) or not 0.0 <= values[3] <= 1.5708:
        raise ValueError(f"--camera-mount {text!r}: give X,Y,Z (m) and a PITCH from 0 (level) "
                         f"to 1.5708 (straight down), e.g. 0.6,0,1.6,1.5708")
    return values


def _progress(total: int, unit: str, quiet: bool):
    # disable=None: tqdm shows the bar on a terminal only, so logs and CI stay clean.
    return tqdm(total=total, desc="capture_features", unit=unit, file=sys.stderr,
                disable=True if quiet else None)


def _simulated_dataset(args, catalogue, params, params_file):
    """``(dataset or None, report lines)`` of simulated captures of the catalogue; None when
    no capture gave its object's cluster."""
    names = list(catalogue)
    tasks = [(name, index) for index in range(args.per_object) for name in names]
    print(f"capture_features: {len(names)} objects x {args.per_object} captures at "
          f"{args.width}x{args.height}, seed {args.seed}, {min(args.jobs, len(tasks))} "
          f"worker(s)", file=sys.stderr)
    with _progress(len(tasks), "capture", args.quiet) as progress:
        results = _run(tasks, catalogue, args, params, progress)

    lights = capture_lights(args.seed, args.lights)
    rows, labels, failed, retried, points = [], [], {}, {}, {}
    light_of_row, conditions_of_row, clusters = [], [], []
    for name, index in sorted(tasks, key=lambda t: (names.index(t[0]), t[1])):
        _, _, features, n_points, attempts, cluster = results[(name, index)]
        retried[name] = retried.get(name, 0) + attempts - 1
        if features is None:
            failed[name] = failed.get(name, 0) + 1
            continue
        rows.append(features)
        labels.append(name)
        points.setdefault(name, []).append(n_points)
        conditions = capture_conditions(args.seed, name, index, lights)
        light_of_row.append(index % len(lights) if lights else 0)
        conditions_of_row.append(None if conditions is None else conditions.to_dict())
        clusters.append(cluster)
    if not rows:
        print("capture_features: error: no capture produced a cluster of its object",
              file=sys.stderr)
        return None, []
    capture_info = {
        "source": "simulator",
        "width": args.width, "height": args.height, "shadows": not args.no_shadows,
        "noise": "reference", "per_object": args.per_object, "objects": names,
        "models_dirs": list(dict.fromkeys(str(m.folder.parent) for m in catalogue.values())),
        "lying_share": args.lying_share, "tilt": args.tilt,
        "camera_mount": None if args.camera_mount is None else list(args.camera_mount),
        "params_file": str(params_file) if params_file else None,
        "retried": retried, "failed": failed,
        "cluster_points": {n: point_summary(v) for n, v in points.items()},
        # Per row: the light's number (a cross-validation group) and the full settings.
        "lights": len(lights), "light": light_of_row, "conditions": conditions_of_row,
        "condition_ranges": _ranges() if lights else None,
    }
    if args.clusters is not None:
        write_clusters(args.clusters, clusters, labels, light_of_row, params)
    dataset = Dataset(np.stack(rows), labels, params.classifier.feature_config, args.seed,
                      params.to_yaml_dict(), capture_info)
    lines = []
    for name in names:
        summary = capture_info["cluster_points"].get(name)
        size = f"cluster points median {summary['median']:.0f}" if summary else "no clusters"
        lines.append(f"  {name:14s} {dataset.counts.get(name, 0):4d} rows, {retried[name]} "
                     f"retried, {failed.get(name, 0)} failed, {size}")
    if failed:
        lines.append(f"capture_features: warning: no cluster of its own for {failed} capture(s)")
    return dataset, lines


def _ranges() -> dict:
    from pr2_sim.lighting import ConditionRanges

    return ConditionRanges().to_dict()


def write_clusters(path, clusters, labels, lights, params) -> None:
    """Every row's cluster as flat arrays (points, colours, each row's first point), with
    its label and light, in one .npz: features of another FeatureConfig can be computed
    from it without capturing again (pr2_tools.colour_study)."""
    import io

    from pr2_perception.atomic import write_bytes_atomic

    sizes = np.array([len(xyz) for xyz, _ in clusters], np.int64)
    buffer = io.BytesIO()
    np.savez_compressed(
        buffer, xyz=np.concatenate([xyz for xyz, _ in clusters]),
        rgb=np.concatenate([rgb for _, rgb in clusters]),
        offsets=np.concatenate([[0], np.cumsum(sizes)]), labels=np.asarray(labels, str),
        light=np.asarray(lights, np.int64),
        viewpoint=np.asarray(params.classifier.viewpoint, np.float64))
    write_bytes_atomic(path, buffer.getvalue())


def _recorded_dataset(args, sources, params, params_file):
    """``(dataset, report lines)`` of the recorded clouds ``sources`` (recorded_clouds.plan)."""
    total = sum(source.clouds for source in sources)
    print(f"capture_features: {total} recorded cloud(s) of "
          f"{len({s.label for s in sources})} objects in {args.from_clouds}, params "
          f"{params_file or 'built-in defaults (no workspace hint, auto-levelled)'}",
          file=sys.stderr)
    with _progress(total, "cloud", args.quiet) as progress:
        dataset = recorded_clouds.build_dataset(
            args.from_clouds, sources, params, params_file=params_file,
            warn=lambda line: progress.write(f"capture_features: warning: {line}",
                                             file=sys.stderr),
            progress=progress.update)
    capture = dataset.capture
    lines = []
    for label in capture["objects"]:
        skipped = sum(entry["label"] == label for entry in capture["skipped"])
        lines.append(f"  {label:14s} {dataset.counts[label]:4d} rows of "
                     f"{capture['clouds'][label]} clouds, {skipped} skipped, cluster points "
                     f"median {capture['cluster_points'][label]['median']:.0f}")
    return dataset, lines


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    recorded = args.from_clouds is not None
    # A recorded cloud arrives in its camera's frame without tf, while the shipped file's
    # workspace hint and auto_level: false describe the simulator's world frame: it would
    # crop every point away. So recorded clouds default to the built-in defaults, as
    # detect_cloud's files do: the shipped values but for those four keys (no hint,
    # auto-levelling), so features and clusters are the runtime's.
    params_file = args.params or (None if recorded else defaults.params_file())
    try:
        _check_args(args, parser)
        params = load_params(params_file)
        if recorded:
            sources = recorded_clouds.plan(args.from_clouds, args.topic, args.objects)
        else:
            catalogue = select_catalogue(args.models_dir, args.objects)
    except (OSError, ValueError) as error:
        print(f"capture_features: error: {error}", file=sys.stderr)
        return 2
    output = Path(args.output) if args.output else defaults.dataset_path()
    start = time.monotonic()
    if recorded:
        try:
            dataset, lines = _recorded_dataset(args, sources, params, params_file)
        except recorded_clouds.RecordedCloudError as error:
            print(f"capture_features: error: {error}", file=sys.stderr)
            return 2
    else:
        if args.camera_mount is not None:  # normals face that camera, in training and at run time
            params = params.with_viewpoint(args.camera_mount[:3])
            print(f"capture_features: camera at {', '.join(f'{v:g}' for v in args.camera_mount[:3])} "
                  f"m, {args.camera_mount[3]:g} rad down: set the classifier's viewpoint to "
                  f"[{', '.join(f'{v:g}' for v in args.camera_mount[:3])}] where the model runs",
                  file=sys.stderr)
        dataset, lines = _simulated_dataset(args, catalogue, params, params_file)
        if dataset is None:
            return 1
    elapsed = time.monotonic() - start
    try:
        write_dataset(output, dataset)
    except OSError as error:
        print(f"capture_features: error: cannot write {output}: {error}", file=sys.stderr)
        return 2
    print(f"capture_features: {len(dataset.labels)} feature vectors of {len(dataset.counts)} "
          f"objects in {elapsed:.1f} s -> {output}", file=sys.stderr)
    for line in lines:
        print(line, file=sys.stderr)
    if args.train:
        # The scene check gets the --models-dir folders, not the --objects selection: a
        # scene holds objects of the whole catalogue.
        return train_svm.train_and_check(
            output, params, model_path=args.model, report_dir=args.report_dir,
            scenes=args.check_scenes, models_dir=args.models_dir, quiet=args.quiet)
    return 0


if __name__ == "__main__":
    sys.exit(main())
