"""Benchmark of the simulator in-process: camera frames and pick-place (a benchmark, not a test).

    python bench/bench_sim.py [--scenes test1 test2 test3] [--frames 10] [--width 1024 --height 576]

For each scene, one pr2_sim.simulator.Simulator at the real camera's
resolution (1024 x 576, shadows on, as tabletop_sim runs it) renders
--frames frames after a warm-up. Each frame is timed whole
(Simulator.capture, noise on) and split by stage:
  snapshot      RGBDCamera.update: mjv_updateScene and the camera pose
  render        RGBDCamera.draw: the lit colour pass and the segmentation/depth
                pass on the EGL context, read back and flipped
  back-project  RGBDCamera.make_frame without noise: range mask, depth -> world
                points, per-point object ids
  noise         the reference haze: 2 cm voxel grid of the camera cloud plus
                Gaussian displacement
and, for what tabletop_sim does with a frame on top of capture:
  ground truth  Simulator.ground_truth(frame)
  to ROS msg    pr2_perception.ros.pointcloud2.cloud_to_msg of the whole cloud
Point counts per frame are printed (camera points, haze points, total).
Then scene test1 is reset and each arm does one pick-place as fast as the
physics runs (real_time_factor None), timed on the wall clock against the
simulated time it covers. Numbers only; nothing is asserted.
"""
from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

STAGES = ["snapshot", "render", "back-project", "noise"]
NODE_STAGES = ["ground truth", "to ROS msg"]
# One pick per arm in scene 1 (config/pick_list_1.yaml, config/dropbox.yaml).
PICKS = [("right", "biscuits", (0.0, -0.71, 0.605)), ("left", "soap2", (0.0, 0.71, 0.605))]


def milliseconds(values) -> str:
    values = np.asarray(values, float) * 1e3
    return f"{np.median(values):8.1f} {values.min():8.1f} {values.max():8.1f}"


def staged_frame(sim, rng):
    """One frame built stage by stage, as Simulator.capture does; (frame, haze, seconds per stage)."""
    from pr2_sim.camera import reference_noise

    camera, seconds = sim.camera, {}
    start = time.perf_counter()
    pose, sim_time = camera.update(sim.data)
    seconds["snapshot"] = time.perf_counter() - start
    start = time.perf_counter()
    rgb, depth, geoms = camera.draw()
    seconds["render"] = time.perf_counter() - start
    start = time.perf_counter()
    frame = camera.make_frame(pose, sim_time, rgb, depth, geoms, sim.geom_to_object,
                              sim.object_names, None)
    seconds["back-project"] = time.perf_counter() - start
    start = time.perf_counter()
    haze = reference_noise(frame.camera_cloud, rng)
    seconds["noise"] = time.perf_counter() - start
    return frame, haze, seconds


def bench_scene(scene: str, frames: int, width: int, height: int, shadows: bool = True) -> None:
    from pr2_perception.ros.pointcloud2 import cloud_to_msg
    from pr2_sim.simulator import Simulator

    start = time.perf_counter()
    sim = Simulator(scene, width=width, height=height, noise=True, seed=0, shadows=shadows)
    built = time.perf_counter() - start
    try:
        rng = np.random.default_rng(0)
        sim.capture()  # warm-up: first use of the GL context, numpy buffers
        staged_frame(sim, rng)

        whole, per_stage = [], {stage: [] for stage in STAGES + NODE_STAGES}
        counts = []
        for _ in range(frames):
            start = time.perf_counter()
            frame = sim.capture()
            whole.append(time.perf_counter() - start)
            start = time.perf_counter()
            sim.ground_truth(frame)
            per_stage["ground truth"].append(time.perf_counter() - start)
            start = time.perf_counter()
            cloud_to_msg(frame.cloud, frame_id="world")
            per_stage["to ROS msg"].append(time.perf_counter() - start)
            counts.append((frame.n_camera_points, len(frame.cloud) - frame.n_camera_points,
                           len(frame.cloud)))
        for _ in range(frames):
            _, _, seconds = staged_frame(sim, rng)
            for stage, value in seconds.items():
                per_stage[stage].append(value)

        print(f"\n== {scene}: {width}x{height}, shadows {'on' if shadows else 'off'}, "
              f"{len(sim.object_names)} objects; Simulator built in {built:.1f} s ==")
        camera, haze, total = (np.median([c[i] for c in counts]) for i in range(3))
        print(f"points per frame (median): camera {camera:.0f}, haze {haze:.0f}, "
              f"total {total:.0f} ({total * 16 / 1e6:.1f} MB as XYZRGB PointCloud2)")
        print(f"{'ms per frame':22s} {'median':>8s} {'min':>8s} {'max':>8s}")
        for stage in STAGES:
            print(f"  {stage:20s} {milliseconds(per_stage[stage])}")
        staged = np.sum([per_stage[s] for s in STAGES], axis=0)
        print(f"  {'sum of the stages':20s} {milliseconds(staged)}")
        print(f"  {'Simulator.capture':20s} {milliseconds(whole)}"
              f"   -> {1 / np.median(whole):.1f} frames/s")
        for stage in NODE_STAGES:
            print(f"  {stage:20s} {milliseconds(per_stage[stage])}   (tabletop_sim, per frame)")
        node = np.asarray(whole) + np.sum([per_stage[s] for s in NODE_STAGES], axis=0)
        print(f"  {'capture + the above':20s} {milliseconds(node)}"
              f"   -> {1 / np.median(node):.1f} frames/s at most from tabletop_sim")
    finally:
        sim.close()


def bench_picks(width: int, height: int) -> None:
    from pr2_sim.simulator import Simulator

    # Pick-place does not render; a small camera keeps the set-up short.
    sim = Simulator("test1", width=width, height=height, noise=False, seed=0)
    try:
        print(f"\n== pick-place in test1, physics as fast as it runs "
              f"(timestep {sim.model.opt.timestep * 1e3:g} ms) ==")
        for arm, name, place in PICKS:
            sim_start, start = sim.time, time.perf_counter()
            ok, reason = sim.pick_place(name, arm, sim.object_centre(name), place)
            wall = time.perf_counter() - start
            simulated = sim.time - sim_start
            print(f"  {arm:5s} arm, {name:8s}: wall {wall:5.2f} s for {simulated:5.2f} s simulated "
                  f"({simulated / wall:.1f}x real time); success {ok}: {reason}")
    finally:
        sim.close()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", nargs="+", default=["test1", "test2", "test3"])
    parser.add_argument("--frames", type=int, default=10, help="timed frames per scene")
    parser.add_argument("--width", type=int, default=1024)
    parser.add_argument("--height", type=int, default=576)
    parser.add_argument("--no-shadow-comparison", action="store_true",
                        help="skip the extra test1 run with shadows off")
    args = parser.parse_args(argv)

    import mujoco

    print(f"MuJoCo {mujoco.__version__}, MUJOCO_GL={os.environ.get('MUJOCO_GL')}, "
          f"load average before: {', '.join(f'{v:.2f}' for v in os.getloadavg())}")
    for scene in args.scenes:
        bench_scene(scene, args.frames, args.width, args.height)
    if not args.no_shadow_comparison:
        bench_scene(args.scenes[0], args.frames, args.width, args.height, shadows=False)
    bench_picks(128, 72)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
