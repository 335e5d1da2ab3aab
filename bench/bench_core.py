"""Benchmark of the perception core's stages on a realistic synthetic cloud (not a test).

    python bench/bench_core.py [--scene 3] [--repeats 15] [--frames N] [--no-hint-only [--cpu-time]]

Renders a reference test scene through the 1024 * 576 torso camera (table,
side tables, dropboxes, floor, textured object boxes) plus the task's haze,
then times every stage (median and min over repeats, after one warm-up):
the course order (Open3D: voxel 1 cm -> outliers -> crops -> RANSAC ->
cluster) as the "before" baseline, and this package's pipeline. It also
times the PointCloud2 conversions and checks that both orders find the same
objects.
"""
from __future__ import annotations

import argparse
import os
import time

# One OpenMP and one BLAS thread, as the nodes run (ros/process.py configure_process): on
# the shared 2-core machine, BLAS threads waiting for a busy core made the RANSAC's matrix
# product ~4x slower in median, so stage times without this do not describe the nodes.
for _variable in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

import numpy as np  # noqa: E402 -- after the thread limits, which numpy reads on import
import summary  # noqa: E402
from pr2_perception.machine import describe as describe_machine  # noqa: E402

NO_HINT_GOAL_MS = 40.0
"""The goal of the real robot's default path: a frame filtered without a workspace hint."""


def timed(function, repeats: int):
    function()  # warm-up
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        result = function()
        times.append(time.perf_counter() - start)
    return result, float(np.median(times)) * 1e3, float(np.min(times)) * 1e3


def course_order(cloud, o3d):
    """The course project's order, in Open3D, with its usual parameters."""
    times = {}
    start = time.perf_counter()
    points = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(cloud.xyz.astype(np.float64)))
    points.colors = o3d.utility.Vector3dVector(cloud.rgb / 255.0)
    times["to_open3d"] = time.perf_counter() - start
    start = time.perf_counter()
    points = points.voxel_down_sample(0.01)
    times["voxel_1cm"] = time.perf_counter() - start
    start = time.perf_counter()
    points, _ = points.remove_statistical_outlier(11, 0.5)
    times["outliers"] = time.perf_counter() - start
    start = time.perf_counter()
    box = o3d.geometry.AxisAlignedBoundingBox((0.33, -0.457, 0.605), (0.87, 0.457, 0.91))
    points = points.crop(box)
    times["crops"] = time.perf_counter() - start
    start = time.perf_counter()
    o3d.utility.random.seed(0)
    _, inliers = points.segment_plane(0.01, 3, 200)
    objects = points.select_by_index(inliers, invert=True)
    times["plane"] = time.perf_counter() - start
    start = time.perf_counter()
    labels = np.asarray(objects.cluster_dbscan(0.025, 1))
    sizes = np.bincount(labels) if len(labels) else np.zeros(0, int)
    n_clusters = int((sizes >= 10).sum())
    times["cluster"] = time.perf_counter() - start
    return n_clusters, times


def hops(objects, clusters, repeats: int) -> None:
    """What a hop between two nodes costs on this frame, as DDS carries it: the objects cloud
    (filter -> cluster) and the clusters (cluster -> classifier). perception_container hands
    both over decoded (ros/intra_process.py): none of these run there, but for a subscriber
    in another process (then only the encode and the serialisation, once)."""
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import PointCloud2

    from pr2_perception.ros.pointcloud2 import cloud_to_msg, msg_to_cloud
    from pr2_perception_interfaces.msg import DetectedObject, DetectedObjectArray

    def clusters_msg():
        return DetectedObjectArray(objects=[DetectedObject(cloud=cloud_to_msg(c)) for c in clusters])
    print(f"\nbetween nodes (median / min, ms): what the in-process hand-off skips")
    total = 0.0
    for name, build, kind, decode in (
            (f"objects cloud ({len(objects)} points)", lambda: cloud_to_msg(objects), PointCloud2,
             msg_to_cloud),
            (f"clusters ({len(clusters)})", clusters_msg, DetectedObjectArray,
             lambda m: [msg_to_cloud(o.cloud) for o in m.objects])):
        msg, *t_encode = timed(build, repeats)
        data, *t_serialise = timed(lambda: serialize_message(msg), repeats)
        _, *t_deserialise = timed(lambda: deserialize_message(data, kind), repeats)
        _, *t_decode = timed(lambda: decode(msg), repeats)
        parts = {"encode": t_encode, "serialise": t_serialise, "deserialise": t_deserialise,
                 "decode": t_decode}
        total += sum(t[0] for t in parts.values())
        print(f"  {name:28s} " + ", ".join(f"{k} {v[0]:.2f} / {v[1]:.2f}" for k, v in parts.items())
              + f"  ({len(data) / 1e3:.0f} kB)")
    print(f"  both hops, median sum      {total:.2f}")


def no_hint_lines(cloud, frames: int, filter_scene, PerceptionParams) -> tuple[float, object]:
    """filter_scene without a workspace hint (the code's defaults): the whole room, given the
    transform and auto-levelled; median ms per stage and of the total over ``frames``.
    Returns the median total (ms) and a result of the first way (the transform given)."""
    no_hint = PerceptionParams()
    given = None
    for label, to_working in (("given transform", np.eye(4)), ("auto-levelled", None)):
        filter_scene(cloud, no_hint, to_working=to_working)  # warm-up
        runs = [filter_scene(cloud, no_hint, to_working=to_working) for _ in range(frames)]
        stages = ", ".join(f"{k} {np.median([run.times[k] for run in runs]) * 1e3:.1f}"
                           for k in runs[0].times)
        total = np.median([sum(run.times.values()) for run in runs]) * 1e3
        print(f"  filter_scene, no workspace hint, {label} ({frames} frames): {total:8.2f}   "
              f"({stages}) -> {runs[0].points['objects']} object points, surfaces at "
              f"{runs[0].surface_heights}")
        given = given or (total, runs[0])
    return given


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", type=int, default=3, choices=(1, 2, 3))
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--frames", type=int, default=None,
                        help="frames of each 'no workspace hint' line (default: repeats / 5, at least 3)")
    parser.add_argument("--no-hint-only", action="store_true",
                        help="only the two 'no workspace hint' lines (filter_scene with the code's "
                             "defaults on the whole view)")
    parser.add_argument("--cpu-time", action="store_true",
                        help="with --no-hint-only: each stage's CPU time (time.thread_time) "
                             "instead of wall clock, which a shared machine's load inflates more")
    args = parser.parse_args(argv)

    import open3d as o3d

    from pr2_perception.features import FeatureConfig, compute_features
    from pr2_perception.filters import (crop_box, remove_statistical_outliers, remove_voxel_outliers,
                                        voxel_downsample)
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import PointCloud2

    from pr2_perception.classifier import load_model
    from pr2_perception.paths import config_dir, resolve_data_path
    from pr2_perception.pipeline import PerceptionParams, cluster_objects, filter_scene, load_params
    from pr2_perception.ros.pointcloud2 import cloud_to_msg, msg_to_cloud
    from pr2_perception.ros.serialized_cloud import read_cloud
    from pr2_perception.segmentation import euclidean_clusters, fit_plane
    from pr2_perception.support import find_surfaces, points_above
    from pr2_sim.analytic import tabletop_scene

    from pr2_perception.ros.process import keep_freed_memory

    # The nodes' allocator setting (ros/process.py): without it every large temporary
    # array is mapped afresh, which costs both orders page faults.
    reuse = keep_freed_memory()
    print(describe_machine())
    print(f"numpy {np.__version__}, open3d {o3d.__version__}; OMP_NUM_THREADS "
          f"{os.environ['OMP_NUM_THREADS']}, OPENBLAS_NUM_THREADS {os.environ['OPENBLAS_NUM_THREADS']}, "
          f"malloc reuse of freed blocks {'on' if reuse else 'unavailable'}")
    start = time.perf_counter()
    scene = tabletop_scene(args.scene)
    cloud = scene.cloud
    print(f"scene {args.scene}: {len(cloud)} points ({int(scene.is_haze.sum())} haze), "
          f"rendered in {time.perf_counter() - start:.1f} s; objects: "
          + ", ".join(f"{n} {int((scene.object_index == i).sum())}"
                      for i, n in enumerate(scene.names)))
    r = args.repeats
    frames = max(3, r // 5) if args.frames is None else max(1, args.frames)
    if args.no_hint_only:
        if args.cpu_time:
            # filter_scene times its stages with time.perf_counter: this run's with the
            # thread's CPU clock instead.
            import types

            import pr2_perception.pipeline as pipeline
            pipeline.time = types.SimpleNamespace(perf_counter=time.thread_time)
            print("stage times: CPU time of this thread (ms)")
        no_hint_lines(cloud, frames, filter_scene, PerceptionParams)
        print(describe_machine())
        return

    print("\nbefore: course order in Open3D (median of stage times over repeats, ms)")
    course_runs = [course_order(cloud, o3d) for _ in range(max(3, r // 3))]
    for stage in course_runs[0][1]:
        print(f"  {stage:12s} {np.median([t[stage] for _, t in course_runs]) * 1e3:8.2f}")
    course_ms = np.median([sum(t.values()) for _, t in course_runs]) * 1e3
    print(f"  {'total':12s} {course_ms:8.2f}   clusters: {course_runs[0][0]}")

    params = load_params(config_dir() / "perception.yaml")  # the sim path: its workspace hint
    p = params.filter
    print("\nafter: this package's stages (median / min, ms)")
    cropped, *t = timed(lambda: crop_box(cloud, p.crop_limits), r)
    print(f"  crop         {t[0]:8.2f} {t[1]:8.2f}   -> {len(cropped)} points")
    voxels, *t = timed(lambda: voxel_downsample(cropped, p.voxel_leaf), r)
    print(f"  voxel        {t[0]:8.2f} {t[1]:8.2f}   -> {len(voxels)} points")
    clean, *t = timed(lambda: remove_voxel_outliers(voxels, p.voxel_leaf, p.outlier_min_neighbours), r)
    print(f"  outliers     {t[0]:8.2f} {t[1]:8.2f}   -> {len(clean)} points")
    (_, on_plane), *t = timed(lambda: fit_plane(clean, p.plane_distance_threshold,
                                                p.plane_iterations, seed=p.plane_seed), r)
    print(f"  plane (one RANSAC, the crop-box era)  {t[0]:8.2f} {t[1]:8.2f}   -> "
          f"{int((~on_plane).sum())} object points")

    def support():
        surfaces, _, _ = find_surfaces(clean, p.plane_distance_threshold, p.plane_iterations,
                                       max_angle_deg=p.surface_max_angle_deg,
                                       min_points=p.surface_min_points, patch_gap=2 * p.voxel_leaf,
                                       seed=p.plane_seed)
        return clean.select(points_above(clean, surfaces, min_height=p.min_height,
                                         max_height=p.max_height, edge_margin=p.surface_edge_margin))
    objects, *t = timed(support, r)
    print(f"  support surfaces + prism     {t[0]:8.2f} {t[1]:8.2f}   -> {len(objects)} object points")
    c = params.cluster
    clusters, *t = timed(lambda: euclidean_clusters(objects, c.cluster_tolerance,
                                                    c.cluster_min_size, c.cluster_max_size), r)
    print(f"  cluster      {t[0]:8.2f} {t[1]:8.2f}   -> {len(clusters)} clusters "
          f"{[len(i) for i in clusters]}")
    config = FeatureConfig()
    cluster_clouds = [objects.select(i) for i in clusters]
    _, *t = timed(lambda: [compute_features(k, config, params.classifier.viewpoint)
                           for k in cluster_clouds], r)
    print(f"  features     {t[0]:8.2f} {t[1]:8.2f}   (all clusters)")
    model = load_model(resolve_data_path(params.classifier.model_path), params.classifier.feature_config)
    rows = model.standardise(np.stack([compute_features(k, model.feature_config, params.classifier.viewpoint)
                                       for k in cluster_clouds]))
    _, *t_libsvm = timed(lambda: model.classifier.decision_function(rows), r)
    _, *t_arrays = timed(lambda: model.decision(rows), r)
    print(f"  SVC decision, {len(rows)} clusters, the shipped model: scikit-learn's decision_function "
          f"{t_libsvm[0]:8.2f} {t_libsvm[1]:8.2f}; whole-array (SVCDecision) {t_arrays[0]:8.2f} {t_arrays[1]:8.2f}")

    print("\nper node (median / min, ms; conversions included where the node does them)")
    msg, *t_out = timed(lambda: cloud_to_msg(cloud), r)
    print(f"  cloud_to_msg ({len(cloud)} points)   {t_out[0]:8.2f} {t_out[1]:8.2f}")
    _, *t_in = timed(lambda: msg_to_cloud(msg), r)
    print(f"  msg_to_cloud ({len(cloud)} points)   {t_in[0]:8.2f} {t_in[1]:8.2f}")
    (objects2, _, _), *t_filter = timed(lambda: filter_scene(cloud, params, to_working=np.eye(4)), r)
    print(f"  filter_scene                  {t_filter[0]:8.2f} {t_filter[1]:8.2f}")
    # filter_node's own path for a world-frame cloud from another process: the message read
    # from its serialised bytes, cropped while decoding, then the rest.
    box = p.crop_limits
    serialized = serialize_message(msg)
    _, *t_rclpy = timed(lambda: msg_to_cloud(deserialize_message(serialized, PointCloud2), box=box), r)
    _, *t_read = timed(lambda: msg_to_cloud(read_cloud(serialized), box=box), r)
    print(f"  {len(serialized) / 1e6:.1f} MB serialised -> cropped cloud: rclpy's deserialize_message + "
          f"msg_to_cloud(box) {t_rclpy[0]:8.2f} {t_rclpy[1]:8.2f}; read_cloud + msg_to_cloud(box) "
          f"{t_read[0]:8.2f} {t_read[1]:8.2f}")
    result, *t = timed(lambda: filter_scene(msg_to_cloud(read_cloud(serialized), box=box), params,
                                            crop=False), r)
    print(f"  filter_node: read_cloud + msg_to_cloud(box) + filter_scene(crop=False)  {t[0]:8.2f} {t[1]:8.2f}"
          f"   -> {result.points['objects']} object points (budget: 66 ms, one 15 Hz frame)")
    no_hint_ms, no_hint = no_hint_lines(cloud, frames, filter_scene, PerceptionParams)
    no_hint_clusters, _ = cluster_objects(no_hint.objects, params)
    summary.record("core", f"filter, no workspace hint (the real robot's default), one "
                           f"{len(cloud) // 1000}k-point scene {args.scene} cloud",
                   f"{no_hint_ms:.0f} ms", recognition=f"clusters of its objects: "
                   f"{len(no_hint_clusters)}, scene has {len(scene.names)} objects",
                   goal=f"<= {NO_HINT_GOAL_MS:g} ms", met=no_hint_ms <= NO_HINT_GOAL_MS)
    (found, _), *t_cluster = timed(lambda: cluster_objects(objects2, params), r)
    print(f"  cluster_objects               {t_cluster[0]:8.2f} {t_cluster[1]:8.2f}   -> "
          f"{len(found)} clusters")
    ours_ms = t_filter[0] + t_cluster[0]
    summary.record("core", f"filter + cluster, one {len(cloud) // 1000}k-point scene {args.scene} cloud: "
                           f"this pipeline vs the course's order (Open3D)",
                   f"{ours_ms:.0f} ms vs {course_ms:.0f} ms ({course_ms / ours_ms:.1f}x faster)",
                   recognition=f"clusters: {len(found)} vs {course_runs[0][0]}, scene has "
                               f"{len(scene.names)} objects")

    hops(objects2, found, r)

    print("\nalternatives measured for each stage (median ms)")
    points = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(cropped.xyz.astype(np.float64)))
    points.colors = o3d.utility.Vector3dVector(cropped.rgb / 255.0)
    _, *t = timed(lambda: points.voxel_down_sample(p.voxel_leaf), r)
    print(f"  voxel, Open3D (conversion excluded)     {t[0]:8.2f}")
    from scipy.spatial import cKDTree

    # The statistical filter (k 10, std_dev_mul 0.5) the voxel-count filter replaced.
    statistical, *t = timed(lambda: remove_statistical_outliers(voxels, 10, 0.5), r)
    print(f"  outliers, statistical (Open3D)          {t[0]:8.2f}   -> {len(statistical)} points")

    def scipy_outliers():
        d, _ = cKDTree(voxels.xyz).query(voxels.xyz, k=11, workers=-1)
        m = d[:, 1:].mean(axis=1)
        return m <= m.mean() + 0.5 * m.std()
    _, *t = timed(scipy_outliers, r)
    print(f"  outliers, statistical (scipy cKDTree)   {t[0]:8.2f}")
    vox_points = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(clean.xyz.astype(np.float64)))
    _, *t = timed(lambda: vox_points.segment_plane(p.plane_distance_threshold, 3,
                                                   p.plane_iterations), r)
    print(f"  plane, Open3D segment_plane             {t[0]:8.2f}")
    obj_points = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(objects.xyz.astype(np.float64)))
    _, *t = timed(lambda: obj_points.cluster_dbscan(c.cluster_tolerance, 1), r)
    print(f"  cluster, Open3D DBSCAN(min_points=1)    {t[0]:8.2f}")


if __name__ == "__main__":
    main()
