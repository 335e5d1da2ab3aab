"""Benchmark of the simulator in-process: camera frames and pick-place (a benchmark, not a test).

    python bench/bench_sim.py [--scenes test1 test2 test3] [--frames 15] [--width 1024 --height 576]

For each scene, one pr2_sim.simulator.Simulator at the real camera's
resolution (1024 x 576, shadows on, as tabletop_sim runs it) makes --frames
frames after a warm-up, in two ways:
  static  nothing moves between frames: the Simulator reuses its last render
          and draws only fresh haze
  moving  the right arm is sent to a new target and physics runs 1/15 s
          before each frame (untimed, as a pick-place's thread would), so
          every frame is rendered
  moving, no cloud subscriber
          as moving, made as tabletop_sim makes a frame nobody takes the cloud
          of: no haze and no PointCloud2 (pose, joints, ground truth only)
  moving, in two stages
          as moving, each frame drawn while the last one is built, on two
          threads, as tabletop_sim makes them (pr2_sim.frame_stages): the rate
          of built frames, the arm's physics included; this is make bench's row
Each frame of the first three ways is timed as tabletop_sim makes it: Simulator.capture (noise on),
Simulator.ground_truth(frame) and the PointCloud2 of the whole cloud, encoded as
the node does (RepeatedHeadEncoder: the camera points once per render, the haze
every frame); frames/s is 1 / the median, and the CPU time a frame takes (every
thread of the process: the renderer's too) is printed beside it, which depends
less on the other work on the machine. A rendered frame is also split by stage:
  snapshot      RGBDCamera.update: mjv_updateScene and the camera pose
  colour pass   RGBDCamera.colour_pass: the lit pass (multisampled, shadows on)
                on the EGL context, resolved, read back and flipped
  segmentation  RGBDCamera.segmentation_pass: geom ids and depth (its own
                single-sample buffer), read back, flipped, depth made linear
  back-project  RGBDCamera.view: range mask, cached pixel rays * depth -> world
                points, per-point object ids
  haze voxels   pr2_sim.camera.voxel_copy: the 2 cm voxel copy of the camera
                cloud (once per render)
  haze draw     the Gaussian displacement (every frame) and the frame's cloud
The physics step of the moving arm (1/15 s simulated, outside the frame) is
timed too. Point counts per frame are printed (camera points, haze points,
total), and the machine and the load average with every table (the machine is
shared).
Then, for the first scene, what the colour pass costs: the model's pass against
variants that change the picture (shadows off, no multisampling, other shadow
map sizes), run in interleaved rounds so each sees the same load, with the
share of pixels that differ from the model's picture (any channel by more than
8 of 255) and the mean absolute difference; and the triangles of the drawn
meshes (robot, objects, furniture).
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
import summary  # noqa: E402

STAGES = ["snapshot", "colour pass", "segmentation", "back-project", "haze voxels", "haze draw"]
FRAME_STAGES = ["capture", "ground truth", "to ROS msg"]
RECORDED = {"static": "nothing moves"}
"""The ways of making frames that go into make bench's table (by print_rates label)."""
# One pick per arm in scene 1 (config/pick_list_1.yaml, config/dropbox.yaml).
PICKS = [("right", "biscuits", (0.0, -0.71, 0.605)), ("left", "soap2", (0.0, 0.71, 0.605))]
ARM_SWING = 0.3
"""rad: how far each arm joint is sent back and forth between moving frames."""
MOVING_GOAL_FPS = 15.0
"""The goal while the arm moves: the camera's own rate, with shadows."""


def milliseconds(values) -> str:
    values = np.asarray(values, float) * 1e3
    return f"{np.median(values):8.1f} {values.min():8.1f} {values.max():8.1f}"


def load() -> str:
    return "load " + ", ".join(f"{v:.2f}" for v in os.getloadavg())


def swing_arm(sim, frame_index: int, home) -> None:
    """Send the right arm to the other side of its swing and let physics move it 1/15 s."""
    sign = 1.0 if frame_index % 2 == 0 else -1.0
    sim.set_arm_target("right", home + sign * ARM_SWING)
    sim.step(1 / 15)


def timed_frames(sim, frames: int, moving: bool, cloud: bool = True):
    """Per frame seconds of what tabletop_sim does with it ({stage: [s]}), and point counts.
    ``cloud`` False: as tabletop_sim makes a frame while nobody subscribes to the cloud
    (no haze, no PointCloud2; the ground truth still)."""
    from pr2_perception.ros.pointcloud2 import RepeatedHeadEncoder

    encoder = RepeatedHeadEncoder()
    seconds = {stage: [] for stage in FRAME_STAGES}
    seconds["cpu"] = []
    counts = []
    home = sim.arm_joints("right")
    for index in range(frames):
        if moving:
            start = time.perf_counter()
            swing_arm(sim, index, home)
            seconds.setdefault("physics 1/15 s", []).append(time.perf_counter() - start)
        start, cpu = time.perf_counter(), time.process_time()
        frame = sim.capture(noise=cloud)
        captured = time.perf_counter()
        sim.ground_truth(frame)
        truth = time.perf_counter()
        if cloud:
            encoder.encode(frame.view.cloud, frame.haze, frame_id="world")
        done = time.perf_counter()
        seconds["cpu"].append(time.process_time() - cpu)
        seconds["capture"].append(captured - start)
        seconds["ground truth"].append(truth - captured)
        seconds["to ROS msg"].append(done - truth)
        counts.append((frame.n_camera_points, len(frame.haze), frame.n_camera_points + len(frame.haze)))
    return seconds, counts


def two_stage_rate(sim, frames: int) -> tuple[float, float, float]:
    """(frames/s, CPU s a frame, points a frame (median)) of moving frames made as
    tabletop_sim makes them: each drawn on one thread while the last is built on another
    (pr2_sim.frame_stages), built as ``timed_frames`` builds one; the arm's physics runs in
    the drawing stage here. The rate is over the frames built after the first, when the
    stages are both busy."""
    import threading

    from pr2_perception.ros.pointcloud2 import RepeatedHeadEncoder
    from pr2_sim.frame_stages import FrameStages

    encoder, home, stop = RepeatedHeadEncoder(), sim.arm_joints("right"), threading.Event()
    drawn, built, points = [], [], []

    def draw():
        swing_arm(sim, len(drawn), home)
        drawn.append(sim.draw())
        if len(drawn) == frames:
            stop.set()
        return drawn[-1]

    def build(item) -> None:
        frame = sim.frame(*item, noise=True)
        sim.ground_truth(frame)
        encoder.encode(frame.view.cloud, frame.haze, frame_id="world")
        built.append(time.perf_counter())
        points.append(frame.n_camera_points + len(frame.haze))

    cpu = time.process_time()
    FrameStages(draw, build, stop, name="bench").start().join()
    cpu = (time.process_time() - cpu) / frames
    return (len(built) - 1) / (built[-1] - built[0]), cpu, float(np.median(points))


def staged_frame(sim, rng) -> dict[str, float]:
    """One rendered frame built stage by stage, as Simulator.capture does when the scene moved."""
    camera, seconds = sim.camera, {}
    start = time.perf_counter()
    pose, sim_time = camera.update(sim.data)
    seconds["snapshot"] = time.perf_counter() - start
    start = time.perf_counter()
    rgb = camera.colour_pass()
    seconds["colour pass"] = time.perf_counter() - start
    start = time.perf_counter()
    depth, geoms = camera.segmentation_pass()
    seconds["segmentation"] = time.perf_counter() - start
    start = time.perf_counter()
    view = camera.view(pose, rgb, depth, geoms, sim.geom_to_object)
    seconds["back-project"] = time.perf_counter() - start
    start = time.perf_counter()
    view.haze_voxels
    seconds["haze voxels"] = time.perf_counter() - start
    start = time.perf_counter()
    view.frame(sim_time, sim.object_names, rng)
    seconds["haze draw"] = time.perf_counter() - start
    return seconds


def print_rates(label: str, seconds: dict, counts, scene: str, shadows: bool) -> None:
    whole = np.sum([seconds[s] for s in FRAME_STAGES], axis=0)
    camera, haze, total = (np.median([c[i] for c in counts]) for i in range(3))
    print(f"-- {label}: points per frame (median) camera {camera:.0f}, haze {haze:.0f}, "
          f"total {total:.0f} ({total * 16 / 1e6:.1f} MB as XYZRGB PointCloud2); {load()}")
    for stage in FRAME_STAGES:
        print(f"  {stage:20s} {milliseconds(seconds[stage])}")
    print(f"  {'frame, all of it':20s} {milliseconds(whole)}   -> {1 / np.median(whole):.1f} frames/s "
          f"{label}; CPU {np.median(seconds['cpu']) * 1e3:.1f} ms a frame")
    if "physics 1/15 s" in seconds:
        print(f"  {'(physics 1/15 s)':20s} {milliseconds(seconds['physics 1/15 s'])}   between frames, "
              "not in the frame")
    if label not in RECORDED:
        return
    what = RECORDED[label]
    summary.record("simulator", f"frames/s, {scene}, {what}{'' if shadows else ', shadows off'}",
                   f"{1 / np.median(whole):.1f} frames/s (camera: 15)",
                   recognition=f"{total / 1000:.0f}k points per frame")


def bench_scene(scene: str, frames: int, width: int, height: int, shadows: bool = True) -> None:
    from pr2_sim.simulator import Simulator

    start = time.perf_counter()
    sim = Simulator(scene, width=width, height=height, noise=True, seed=0, shadows=shadows)
    built = time.perf_counter() - start
    try:
        print(f"\n== {scene}: {width}x{height}, shadows {'on' if shadows else 'off'}, "
              f"{len(sim.object_names)} objects; Simulator built in {built:.1f} s ==")
        rng = np.random.default_rng(0)
        sim.capture()  # warm-up: first use of the GL context, numpy buffers
        staged_frame(sim, rng)
        print(f"{'ms per frame':22s} {'median':>8s} {'min':>8s} {'max':>8s}")
        print_rates("static", *timed_frames(sim, frames, moving=False), scene, shadows)
        print_rates("moving", *timed_frames(sim, frames, moving=True), scene, shadows)
        print_rates("moving, no cloud subscriber",
                    *timed_frames(sim, frames, moving=True, cloud=False), scene, shadows)
        rate, cpu, points = two_stage_rate(sim, frames)
        print(f"-- moving, in two stages as tabletop_sim makes them (physics included); {load()}\n"
              f"  {rate:.1f} frames/s; CPU {cpu * 1e3:.1f} ms a frame; {points:.0f} points a frame")
        summary.record("simulator", f"frames/s, {scene}, the right arm moves"
                                    f"{'' if shadows else ', shadows off'} (two stages, as tabletop_sim)",
                       f"{rate:.1f} frames/s (camera: 15)",
                       recognition=f"{points / 1000:.0f}k points per frame",
                       **({"goal": f">= {MOVING_GOAL_FPS:g} frames/s, shadows on",
                           "met": rate >= MOVING_GOAL_FPS} if shadows else {}))
        per_stage = {stage: [] for stage in STAGES}
        for _ in range(frames):
            for stage, value in staged_frame(sim, rng).items():
                per_stage[stage].append(value)
        print(f"-- a rendered frame by stage; {load()}")
        for stage in STAGES:
            print(f"  {stage:20s} {milliseconds(per_stage[stage])}")
        staged = np.sum([per_stage[s] for s in STAGES], axis=0)
        print(f"  {'sum of the stages':20s} {milliseconds(staged)}")
    finally:
        sim.close()


# Colour-pass settings compared with the model's own (shadows on, 4 samples, 2048 map):
# name -> (offsamples, shadowsize); a shadow size of 0 makes no shadow map, so no shadows.
COLOUR_VARIANTS = {
    "no multisampling": (0, 2048),
    "shadow map 1024": (4, 1024),
    "shadow map 4096": (4, 4096),
    "shadows off": (4, 0),
    "shadows off, no multisampling": (0, 0),
}
CHANGED = 8
"""Of 255: a pixel whose channels differ by more than this counts as changed."""


def colour_variants(scene: str, rounds: int, width: int, height: int) -> None:
    """The colour pass's cost under other settings, with how much the picture changes."""
    from pr2_sim.simulator import Simulator

    sim = Simulator(scene, width=width, height=height, noise=False, seed=0)
    camera = sim.camera
    contexts = {name: camera.context(*settings) for name, settings in COLOUR_VARIANTS.items()}
    seconds = {name: [] for name in ["the model's", *contexts]}
    changed = {name: [] for name in contexts}
    mean_difference = {name: [] for name in contexts}
    home = sim.arm_joints("right")
    try:
        camera.update(sim.data)
        camera.colour_pass()  # warm-up
        for context in contexts.values():
            camera.colour_pass(context)
        for index in range(rounds):  # interleaved: every setting sees the same arm and load
            swing_arm(sim, index, home)
            camera.update(sim.data)
            start = time.perf_counter()
            reference = camera.colour_pass().astype(np.int16)
            seconds["the model's"].append(time.perf_counter() - start)
            for name, context in contexts.items():
                start = time.perf_counter()
                rgb = camera.colour_pass(context)
                seconds[name].append(time.perf_counter() - start)
                difference = np.abs(rgb.astype(np.int16) - reference)
                changed[name].append(np.mean(difference.max(axis=2) > CHANGED))
                mean_difference[name].append(difference.mean())
        print(f"\n== colour pass of {scene} by setting ({rounds} interleaved rounds, the arm "
              f"moving); {load()} ==")
        print(f"{'ms per colour pass':34s} {'median':>8s} {'min':>8s} {'max':>8s}  pixels changed, "
              f"mean |difference|")
        for name, values in seconds.items():
            picture = ("  (the picture)" if name not in changed else
                       f"  {100 * np.mean(changed[name]):5.2f} %, {np.mean(mean_difference[name]):.2f}")
            print(f"  {name:32s} {milliseconds(values)}{picture}")
        print(f"  triangles drawn: {drawn_triangles(sim.model)}")
    finally:
        for context in contexts.values():
            camera.free(context)
        sim.close()


def renderer() -> str:
    """The OpenGL renderer MuJoCo's offscreen contexts get (llvmpipe: Mesa's software one)."""
    import mujoco
    from OpenGL import GL

    context = mujoco.GLContext(64, 64)
    try:
        with context.as_current():
            return GL.glGetString(GL.GL_RENDERER).decode()
    finally:
        context.free()


def drawn_triangles(model) -> str:
    """Triangles of the visible mesh geoms (groups 0-2), by owner: robot, objects, the rest."""
    import mujoco

    from pr2_sim import world

    counts = {"robot": 0, "objects": 0, "furniture": 0}
    for geom in range(model.ngeom):
        if model.geom_type[geom] != mujoco.mjtGeom.mjGEOM_MESH or model.geom_group[geom] > 2:
            continue
        body = model.body(model.geom_bodyid[geom]).name
        owner = "objects" if body.startswith(world.body_name("")) else (
            "furniture" if model.geom_bodyid[geom] == 0 else "robot")
        counts[owner] += int(model.mesh_facenum[model.geom_dataid[geom]])
    return ", ".join(f"{owner} {n}" for owner, n in counts.items())


def bench_picks(width: int, height: int) -> None:
    from pr2_sim.simulator import Simulator

    # Pick-place does not render; a small camera keeps the set-up short.
    sim = Simulator("test1", width=width, height=height, noise=False, seed=0)
    try:
        print(f"\n== pick-place in test1, physics as fast as it runs "
              f"(timestep {sim.model.opt.timestep * 1e3:g} ms) ==")
        for arm, name, place in PICKS:
            sim_start, start = sim.time, time.perf_counter()
            result = sim.pick_place(name, arm, sim.object_centre(name), place)
            wall = time.perf_counter() - start
            simulated = sim.time - sim_start
            print(f"  {arm:5s} arm, {name:8s}: wall {wall:5.2f} s for {simulated:5.2f} s simulated "
                  f"({simulated / wall:.1f}x real time); success {result.success}: {result}")
    finally:
        sim.close()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", nargs="+", default=["test1", "test2", "test3"])
    parser.add_argument("--frames", type=int, default=15, help="timed frames per scene and way")
    parser.add_argument("--width", type=int, default=1024)
    parser.add_argument("--height", type=int, default=576)
    parser.add_argument("--no-shadow-comparison", action="store_true",
                        help="skip the extra test1 run with shadows off")
    parser.add_argument("--no-variants", action="store_true",
                        help="skip the colour pass's comparison of settings")
    args = parser.parse_args(argv)

    import mujoco

    from pr2_perception.machine import describe

    from pr2_perception.ros.process import keep_freed_memory

    keep_freed_memory()  # as the simulator node runs (its main() configures the process)
    print(describe())
    print(f"MuJoCo {mujoco.__version__}, MUJOCO_GL={os.environ.get('MUJOCO_GL')} "
          f"(context: {mujoco.GLContext.__module__}), OpenGL renderer: {renderer()}")
    for scene in args.scenes:
        bench_scene(scene, args.frames, args.width, args.height)
    if not args.no_variants:
        colour_variants(args.scenes[0], args.frames, args.width, args.height)
    if not args.no_shadow_comparison:
        bench_scene(args.scenes[0], args.frames, args.width, args.height, shadows=False)
    bench_picks(128, 72)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
