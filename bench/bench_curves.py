"""How the perception core's cost grows: per stage, against the objects on the table and
against the cloud's size (a benchmark, not a test).

    python bench/bench_curves.py [--repeats 3] [--png docs/images/cost_curves.png]

Objects: a synthetic table (pr2_perception.synthetic: a 2 mm grid of the simulator's
front table top) with 1 to 20 boxes on it, each a different size and colour; the shipped
params file's pipeline (its workspace hint) runs filter, cluster, features and
classification (a model fitted on the boxes themselves: the cost, not the accuracy).
Cloud size: the reference scene 3 (pr2_sim.analytic) seen by a camera of twice the
torso camera's resolution along each axis (2048 * 1152, four times the points), and
random subsets of it down to a sixteenth (a quarter of the torso camera's points), through
the real robot's default filter (no workspace hint, the whole view). Each point is the
median of --repeats runs after one warm-up, one thread as the nodes run. Prints two
tables and draws both curves into --png.
"""
from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

for _variable in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS"):  # as the nodes run
    os.environ.setdefault(_variable, "1")

import numpy as np  # noqa: E402 -- after the thread limits
import summary  # noqa: E402
from pr2_perception.machine import describe as describe_machine  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
OBJECT_COUNTS = (1, 2, 4, 8, 12, 16, 20)
SIZE_FACTORS = (0.25, 0.5, 1.0, 2.0, 4.0)
TABLE = ((0.36, 0.84), (-0.43, 0.43), 0.61)  # x range, y range, top z: the front table


def table_scene(n_objects: int, seed: int = 0):
    """``(cloud, n_objects)``: the table top and ``n_objects`` boxes on a grid over it."""
    from pr2_perception.cloud import Cloud
    from pr2_perception.synthetic import box_surface, plane_grid

    rng = np.random.default_rng(seed)
    (x0, x1), (y0, y1), top = TABLE
    parts = [plane_grid((x0, x1), (y0, y1), top, 0.002)]
    columns = 5
    rows = -(-20 // columns)  # room for 20: the grid does not change with n
    for i in range(n_objects):
        cx = x0 + (x1 - x0) * ((i // columns) + 0.5) / rows
        cy = y0 + (y1 - y0) * ((i % columns) + 0.5) / columns
        size = rng.uniform((0.03, 0.03, 0.04), (0.07, 0.07, 0.12))
        colours = [tuple(int(v) for v in rng.integers(30, 230, 3))] * 6
        parts.append(box_surface((cx, cy, top + size[2] / 2), size, 0.002, colours,
                                 yaw=float(rng.uniform(0, np.pi))))
    return Cloud(np.concatenate([p.xyz for p in parts]), np.concatenate([p.rgb for p in parts]))


def subset(cloud, share: float, seed: int = 0):
    """A seeded random ``share`` of the cloud's points: the same view, sampled more coarsely
    (copies of points instead would stack them in the same voxels)."""
    if share >= 1:
        return cloud
    index = np.random.default_rng(seed).choice(len(cloud), int(len(cloud) * share), replace=False)
    return cloud.select(np.sort(index))


def median_times(run, repeats: int) -> tuple[dict[str, float], object]:
    """Median ms per stage of ``run() -> (times {stage: s}, result)`` over repeats."""
    run()
    samples, result = [], None
    for _ in range(repeats):
        times, result = run()
        samples.append(times)
    return {stage: float(np.median([s[stage] for s in samples])) * 1e3 for stage in samples[0]}, result


def core_stages(cloud, params, model):
    """Every stage of one frame: filter_scene's, cluster, features, classify (seconds)."""
    from pr2_perception.pipeline import cluster_objects, filter_scene, recognise

    result = filter_scene(cloud, params, to_working=np.eye(4))
    clusters, cluster_times = cluster_objects(result.objects, params)
    _, _, recognition_times = recognise(clusters, model, params)
    return {**result.times, **cluster_times, **recognition_times}, len(clusters)


def fitted_model(params):
    """An SVC over the 20 boxes' own features (4 labels): a model of the real size's cost."""
    from pr2_perception.classifier import fit_classifier
    from pr2_perception.pipeline import cluster_objects, featurise, filter_scene

    clusters, _ = cluster_objects(filter_scene(table_scene(20), params, to_working=np.eye(4)).objects,
                                  params)
    config = params.classifier.feature_config
    features = [featurise(c, config) for c in clusters]
    return fit_classifier(features, [f"box{i % 4}" for i in range(len(features))], config)


def print_table(title: str, column: str, rows: list[tuple[str, dict, str]]) -> None:
    stages = list(rows[0][1])
    print(f"\n{title}")
    print(f"  {column:>10s} " + " ".join(f"{s:>9s}" for s in stages) + f" {'total':>9s}  found")
    for label, times, found in rows:
        print(f"  {label:>10s} " + " ".join(f"{times.get(s, 0.0):9.2f}" for s in stages)
              + f" {sum(times.values()):9.2f}  {found}")


def plot(path: Path, objects_rows, size_rows, machine: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for ax, rows, xlabel, title in (
            (axes[0], objects_rows, "objects on the table", "shipped params (workspace hint)"),
            (axes[1], size_rows, "input points (thousands)", "no workspace hint (the real robot)")):
        x = [float(label) for label, _, _ in rows]
        stages = list(rows[0][1])
        ax.stackplot(x, [[times.get(s, 0.0) for _, times, _ in rows] for s in stages], labels=stages)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("ms per frame (median)")
        ax.set_title(title)
        ax.legend(loc="upper left", fontsize=8)
        ax.grid(alpha=0.3)
    figure.suptitle(f"perception core cost per stage, one thread; {machine}", fontsize=8)
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=90)
    plt.close(figure)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--png", default=str(ROOT / "docs" / "images" / "cost_curves.png"),
                        help="where to draw the curves ('' for no drawing)")
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error(f"--repeats must be at least 1, got {args.repeats}")

    from pr2_perception.paths import config_dir
    from pr2_perception.pipeline import PerceptionParams, filter_scene, load_params, warm_up
    from pr2_perception.ros.process import keep_freed_memory
    from pr2_sim.analytic import tabletop_scene

    keep_freed_memory()  # the nodes' allocator setting (ros/process.py)
    warm_up()
    machine = describe_machine()
    print(machine)
    start = time.perf_counter()
    params = load_params(config_dir() / "perception.yaml")
    model = fitted_model(params)
    objects_rows = []
    for n in OBJECT_COUNTS:
        cloud = table_scene(n)
        times, found = median_times(lambda: core_stages(cloud, params, model), args.repeats)
        objects_rows.append((str(n), times, f"{found} clusters of {n}, {len(cloud) // 1000}k points"))
    print_table("cost against the objects on the table (ms, median; shipped params)", "objects",
                objects_rows)

    no_hint = PerceptionParams()
    fine = tabletop_scene(3, width=2048, height=1152).cloud  # 4x the torso camera's points
    size_rows = []
    for factor in SIZE_FACTORS:
        cloud = subset(fine, factor / SIZE_FACTORS[-1])

        def run():
            result = filter_scene(cloud, no_hint, to_working=np.eye(4))
            return result.times, result.points["objects"]
        times, objects = median_times(run, args.repeats)
        size_rows.append((f"{len(cloud) / 1000:.0f}", times, f"x{factor:g}: {objects} object points"))
    print_table("filter cost against the cloud's size (ms, median; no workspace hint, scene 3)",
                "k points", size_rows)
    print(f"\nran in {time.perf_counter() - start:.0f} s")
    if args.png:
        plot(Path(args.png), objects_rows, size_rows, machine)
        print(f"drew {args.png}")
    per_object = (sum(objects_rows[-1][1].values()) - sum(objects_rows[0][1].values())) / \
        (OBJECT_COUNTS[-1] - OBJECT_COUNTS[0])
    ms_per_100k = (sum(size_rows[-1][1].values()) - sum(size_rows[0][1].values())) / \
        ((float(size_rows[-1][0]) - float(size_rows[0][0])) / 100)
    summary.record("curves", "core cost per extra object on the table (1 -> 20 objects)",
                   f"{per_object:.1f} ms per object")
    summary.record("curves", "filter cost per 100k input points, no workspace hint "
                             f"({size_rows[0][0]}k -> {size_rows[-1][0]}k)", f"{ms_per_100k:.1f} ms")


if __name__ == "__main__":
    main()
