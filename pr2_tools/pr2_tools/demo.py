"""demo: the whole task on test scenes 1, 2 and 3 (and the challenge world, 4), end to end,
with a scorecard.

For each scene it starts the graph (simulator, perception, mover; see bringup),
waits for the mover to write outputs/output_N.yaml and finish its picks, and
scores the result against the simulator's ground truth:
recognised / total (a pick-list object counts when its pick pose lies within
RECOGNISED_WITHIN of that object's true centroid), pass/fail against the
course bar, centroid error, picks that ended in the right bin, and the
perception time per frame. Everything a scene writes is that scene's own:
outputs/scorecard_N.md and scorecard_N.yaml (the same numbers, for programs; see
scorecard.py), scene_N_labels.png, scene_N_clusters.png and logs/scene_N.log. After each
scene outputs/scorecard.md is rebuilt from every scene's scorecard in the folder, so runs of
different scenes add up; each row says when and on what machine it ran. On a terminal one
status line shows how the running scene is getting on (kept out of logs and pipes).

Scene 4 is the course's challenge world: the robot turns to each wing and back before it
plans (config/pick_list_4.yaml), so the ground truth of an object is taken from the frame
that showed most of it, of those taken at rest (not turning) before the output was written;
the bar is all eight recognised.

    demo [--scenes 1,2,3,4] [--output-dir outputs] [--timeout 240] [--composed true|false|all]
"""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import time
from datetime import datetime
from pathlib import Path

import numpy as np
import yaml

from pr2_perception.machine import describe as describe_machine
from pr2_perception.ros.process import isolate_graph
from pr2_pick_place.nodes.mover_node import WORLD_JOINT
from .bringup import COMPOSITIONS, DEFAULTS, Graph, graph_commands
from .defaults import OUTPUT_DIR, TEST_SCENE_NUMBERS, scene_name
from .scorecard import COURSE_BAR, SceneScore, local_time, rebuild_index, table, this_machine, write_scene
from .node_reference import NODES

RECOGNISED_WITHIN = 0.05  # m; a mislabel puts the pick pose on another object, further away


def score_output(output: dict, truth: dict[str, np.ndarray]) -> tuple[int, list[float]]:
    """(recognised count, centroid errors in cm) of an output_N.yaml against true centroids."""
    recognised, errors = 0, []
    for entry in output.get("object_list", []):
        position = entry["pick_pose"]["position"]
        true = truth.get(entry["object_name"])
        if true is None:
            continue
        error = float(np.linalg.norm(np.array([position["x"], position["y"], position["z"]]) - true))
        if error <= RECOGNISED_WITHIN:
            recognised += 1
            errors.append(100.0 * error)
    return recognised, errors


# The graph's nodes (alone or composed: the same names; the viewers aside). One already at
# the root namespace of the demo's domain (a `bringup` left running in another terminal)
# would mix its topics with the demo's: two simulators' frames, two movers' picks.
GRAPH_NODES = {executable for package, executable, _ in NODES if package != "pr2_tools"}
# Past one of Fast DDS's 3 s participant announcements: two processes usually find each
# other in a fraction of a second, but one that missed the other's first announcements (a
# busy machine) only hears it at the next.
DISCOVERY_WAIT_S = 3.5


def graph_already_running(node, executor, wait_s: float = DISCOVERY_WAIT_S) -> list[str]:
    """The graph's nodes ``node`` discovers at the root namespace of its domain within
    ``wait_s`` (returning as soon as one shows), sorted."""
    deadline = time.monotonic() + wait_s
    while True:
        found = sorted(f"/{name}" for name, namespace in node.get_node_names_and_namespaces()
                       if namespace == "/" and name in GRAPH_NODES)
        if found or time.monotonic() > deadline:
            return found
        executor.spin_once(timeout_sec=0.1)


class Observer:
    """A node of the demo process that listens to the graph."""

    def __init__(self, context):
        from geometry_msgs.msg import PoseStamped
        from rclpy.node import Node
        from sensor_msgs.msg import CameraInfo, Image, JointState, PointCloud2
        from std_msgs.msg import String

        from pr2_perception.ros import qos
        from pr2_perception_interfaces.msg import DetectedObjectArray, StageTimes

        self.node = Node("demo_observer", context=context)
        self.reset()
        sub = self.node.create_subscription
        # Relative, as the graph's names: the demo's graph runs at the root namespace.
        sub(JointState, "joint_states", self.on_joints, 10)
        sub(DetectedObjectArray, "pr2/sim/ground_truth", self.on_truth, qos.LATCHED)
        sub(DetectedObjectArray, "pr2/detected_objects", self.on_detections, qos.CLOUD)
        sub(PointCloud2, "pr2/clusters/points", lambda m: self.keep("clusters", m), qos.CLOUD)
        sub(Image, "camera/rgb/image_raw", lambda m: self.keep("image", m), qos.CLOUD)
        sub(CameraInfo, "camera/rgb/camera_info", lambda m: setattr(self, "camera_info", m), qos.LATCHED)
        sub(PoseStamped, "camera/pose", lambda m: setattr(self, "camera_pose", m), qos.LATCHED)
        sub(String, "pr2/mover/report", lambda m: setattr(self, "report", yaml.safe_load(m.data)), qos.LATCHED)
        for name in ("filter", "cluster", "classifier"):
            sub(StageTimes, f"pr2/{name}/timing", self.on_timing, qos.DETECTIONS)

    def reset(self):
        self.truth: dict = {}
        """Per label, the ground-truth object of the frame that showed most of it, until frozen."""
        self.truth_seen = False
        self.truth_frozen = False
        self.turning: dict = {}
        """Per frame stamp, whether the robot was turning (its world joint moving) in it."""
        self.detections = []
        self.by_stamp = {"image": {}, "clusters": {}}
        self.camera_info = self.camera_pose = self.report = None
        self.timing: dict[str, list[float]] = {}
        self.latency_ms: list[float] = []
        self.frames_detected = 0

    @staticmethod
    def stamp_key(header):
        return (header.stamp.sec, header.stamp.nanosec)

    def keep(self, kind, msg):
        if self.truth_frozen:  # the output is written: keep the frames the pictures show
            return
        store = self.by_stamp[kind]
        store[self.stamp_key(msg.header)] = msg
        while len(store) > 20:
            store.pop(next(iter(store)))

    def on_joints(self, msg):
        if WORLD_JOINT in msg.name:
            self.turning[self.stamp_key(msg.header)] = abs(msg.velocity[msg.name.index(WORLD_JOINT)]) > 1e-3
            while len(self.turning) > 100:
                self.turning.pop(next(iter(self.turning)))

    def on_truth(self, msg):
        # The scene before any pick (frozen once the output is written); a robot turning to
        # look sees each object in several frames, and the fullest view is the truth. A
        # scene that does not move sends the same counts every frame: the first is kept.
        # Only views at rest count, as only those are the mover's (pr2_pick_place.look_around):
        # a frame caught mid-turn may show more of an object, from where no pick pose came.
        if self.truth_frozen or self.turning.get(self.stamp_key(msg.header), False):
            return
        self.truth_seen = True
        for obj in msg.objects:
            kept = self.truth.get(obj.label)
            if kept is None or obj.cloud.width * obj.cloud.height > kept.cloud.width * kept.cloud.height:
                self.truth[obj.label] = obj

    def on_detections(self, msg):
        now = self.node.get_clock().now().nanoseconds
        self.latency_ms.append((now - (msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec)) / 1e6)
        self.frames_detected += 1
        if not self.truth_frozen:  # as `keep`: the frames up to the output are the pictures'
            self.detections.append((time.time(), msg))
            del self.detections[:-20]

    def progress(self) -> str:
        """How the scene is getting on, for the status line."""
        if self.report and self.report.get("state") in ("done", "error"):
            return f"mover {self.report['state']}"
        if not self.detections:
            return "starting the graph" if not self.truth_seen else "waiting for the first detections"
        labels = sorted(o.label for o in self.detections[-1][1].objects)
        return f"{self.frames_detected} frames detected, latest: {', '.join(labels) or 'nothing'}"


    def on_timing(self, msg):
        self.timing.setdefault(msg.node, []).append(msg.total_milliseconds)

    def ready(self) -> bool:
        """Everything the scorecard and the pictures need has started to arrive."""
        return (self.truth_seen and self.detections and self.by_stamp["image"]
                and self.camera_info is not None and self.camera_pose is not None)

    def snapshot_before(self, wall_time: float):
        """The newest detections received before `wall_time`, with the image and clusters of that frame."""
        earlier = [msg for t, msg in self.detections if t <= wall_time]
        if not earlier:
            return None, None, None
        detections = earlier[-1]
        key = self.stamp_key(detections.header)
        return detections, self.frame_of("image", key), self.frame_of("clusters", key)

    def frame_of(self, kind, key):
        """The message of that frame, or (when it was dropped) the newest one not after it."""
        store = self.by_stamp[kind]
        if key in store:
            return store[key]
        earlier = [k for k in store if k <= key]
        return store[max(earlier)] if earlier else None


class StatusLine:
    """One line on a terminal rewritten in place (at most ``period_s`` apart); nothing when
    the stream is not a terminal, so logs and CI output stay clean."""

    def __init__(self, stream=sys.stderr, period_s: float = 0.25):
        self.stream, self.period_s = stream, period_s
        self.enabled = stream.isatty()
        self.last = 0.0

    def show(self, text: str) -> None:
        now = time.monotonic()
        if not self.enabled or now - self.last < self.period_s:
            return
        self.last = now
        width = shutil.get_terminal_size().columns - 1
        self.stream.write("\r" + text[:width].ljust(width))  # ljust: wipe a longer previous line
        self.stream.flush()

    def clear(self) -> None:
        if self.enabled:
            self.stream.write("\r" + " " * (shutil.get_terminal_size().columns - 1) + "\r")
            self.stream.flush()


def run_scene(number: int, context, executor, observer: Observer, output_dir: Path, timeout_s: float,
              log_dir: Path, status: StatusLine | None = None, composed: str = DEFAULTS["composed"]
              ) -> SceneScore:
    observer.reset()
    output = output_dir / f"output_{number}.yaml"
    # The loop waits for this run's output to appear, and an older run's pictures would
    # pass for this run's if this one draws none.
    for stale in (output, *picture_paths(number, output_dir)):
        stale.unlink(missing_ok=True)
    settings = dict(DEFAULTS, scene=scene_name(number), output_dir=str(output_dir), composed=composed)
    *perception, mover = graph_commands(settings)
    log_path = log_dir / f"scene_{number}.log"
    ran_at = local_time(datetime.now())
    started = time.monotonic()
    deadline = started + timeout_s
    status = status or StatusLine()

    def show(what: str) -> None:
        status.show(f"demo: scene {number}: {time.monotonic() - started:.0f} s, {what}"
                    + (", output written" if written_at is not None else ""))

    written_at = None
    with open(log_path, "w") as log:
        graph = Graph.start_commands(perception, stdout=log, stderr=subprocess.STDOUT)
        try:
            # The mover starts once this process sees the whole graph (DDS discovery
            # takes seconds here), so the pictures show the frame the mover used.
            while not observer.ready() and time.monotonic() < deadline and graph.poll_failed() is None:
                executor.spin_once(timeout_sec=0.05)
                show(observer.progress())
            graph.add(mover, stdout=log, stderr=subprocess.STDOUT)
            while time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.05)
                show(observer.progress())
                if written_at is None and output.exists():
                    written_at = time.time()
                    observer.truth_frozen = True
                if observer.report and observer.report.get("state") in ("done", "error"):
                    break
                if graph.poll_failed() is not None:
                    break
        finally:
            status.clear()
            graph.stop()
    from pr2_sim.scenes import load_scene

    score = SceneScore(number, total=len(load_scene(settings["scene"]).objects), ran_at=ran_at,
                       machine=this_machine())
    score.wall_s = time.monotonic() - started
    report = observer.report or {}
    if not output.exists():
        score.problem = report.get("error") or f"no {output} within {timeout_s:.0f} s (log: {log_path})"
        return score
    truth = {label: np.array([o.centroid.x, o.centroid.y, o.centroid.z]) for label, o in observer.truth.items()}
    score.recognised, score.errors_cm = score_output(yaml.safe_load(output.read_text()) or {}, truth)
    picks = report.get("picks", [])
    score.picks, score.picks_ok = len(picks), sum(1 for p in picks if p.get("success"))
    contacts = [p["arm_contacts"] for p in picks if p.get("arm_contacts") is not None]
    score.arm_contacts = sum(contacts) if contacts else None
    if report.get("error"):
        score.problem = report["error"]
    per_node = [np.mean(v) for v in observer.timing.values() if v]
    score.perception_ms = float(np.sum(per_node)) if per_node else float("nan")
    score.latency_ms = float(np.median(observer.latency_ms)) if observer.latency_ms else float("nan")
    detections, image, clusters = observer.snapshot_before(written_at or time.time())
    save_pictures(number, output_dir, detections, image, clusters, observer.camera_info, observer.camera_pose)
    return score


def picture_paths(number, output_dir: Path) -> tuple[Path, Path]:
    """outputs/scene_N_labels.png (camera view + labels) and scene_N_clusters.png."""
    return output_dir / f"scene_{number}_labels.png", output_dir / f"scene_{number}_clusters.png"


def save_pictures(number, output_dir: Path, detections, image, clusters, info, pose) -> None:
    """The scene's pictures (see picture_paths) of the frame the output was written from."""
    missing = [name for name, msg in (("camera image", image), ("camera_info", info), ("camera pose", pose),
                                      ("detections", detections), ("cluster points", clusters)) if msg is None]
    if missing:
        print(f"demo: scene {number}: no {', '.join(missing)} received; pictures incomplete", flush=True)
    if image is None or info is None or pose is None:
        return
    from pr2_perception.ros.pointcloud2 import msg_to_cloud
    from .pictures import draw_clusters, draw_labels, image_array, save_png_atomic

    rgb = image_array(image)
    labels, clusters_png = picture_paths(number, output_dir)
    if detections is not None:
        save_png_atomic(draw_labels(rgb, detections, info, pose), labels)
    if clusters is not None:
        save_png_atomic(draw_clusters(rgb, msg_to_cloud(clusters), info, pose), clusters_png)


def main(argv=None) -> int:
    isolate_graph()  # localhost-only, off domain 0, unless the user chose
    parser = argparse.ArgumentParser(prog="demo", description=__doc__.split("\n")[0])
    parser.add_argument("--scenes", default=",".join(map(str, TEST_SCENE_NUMBERS)),
                        help="comma-separated test scene numbers (4: the challenge world)")
    parser.add_argument("--output-dir", default=OUTPUT_DIR, type=Path)
    parser.add_argument("--timeout", default=240.0, type=float, help="seconds allowed per scene")
    parser.add_argument("--composed", default=DEFAULTS["composed"], choices=COMPOSITIONS,
                        help="bringup's composed:= (default: %(default)s): the perception nodes in one "
                             "container, a process each, or the simulator in the container too")
    options = parser.parse_args(argv)
    try:
        numbers = [int(n) for n in options.scenes.split(",")]
    except ValueError:
        parser.error(f"--scenes takes numbers like 1,2,3, got {options.scenes!r}")
    if bad := [n for n in numbers if n not in COURSE_BAR]:
        parser.error(f"no test scene {bad}; the test scenes are 1, 2 and 3, the challenge world 4")

    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    output_dir = options.output_dir.resolve()
    log_dir = output_dir / "logs"
    log_dir.mkdir(parents=True, exist_ok=True)
    context = rclpy.Context()
    rclpy.init(context=context)
    executor = SingleThreadedExecutor(context=context)
    observer = Observer(context)
    executor.add_node(observer.node)
    scores = []
    started = time.monotonic()
    try:
        if running := graph_already_running(observer.node, executor):
            domain = os.environ.get("ROS_DOMAIN_ID", "0")
            print(f"demo: error: a graph is already running on ROS_DOMAIN_ID={domain} "
                  f"({', '.join(running)}) and would mix its topics with the demo's; stop it "
                  f"(a bringup in another terminal?) or run the demo with another ROS_DOMAIN_ID",
                  file=sys.stderr)
            return 2
        for number in numbers:
            print(f"demo: scene {number} ...", flush=True)
            scores.append(run_scene(number, context, executor, observer, output_dir, options.timeout, log_dir,
                                    composed=options.composed))
            s = scores[-1]
            # Each scene as it ends: an interrupted or crashed run still keeps the scenes it scored.
            write_scene(output_dir, s)
            rebuild_index(output_dir)
            print(f"demo: scene {number}: {s.recognised}/{s.total} recognised, {s.picks_ok}/{s.picks} picks "
                  f"in the right bin ({s.wall_s:.0f} s)", flush=True)
    except KeyboardInterrupt:
        print("demo: interrupted", file=sys.stderr)
    finally:
        observer.node.destroy_node()
        executor.shutdown()
        rclpy.shutdown(context=context)
    total = time.monotonic() - started
    print("\n" + table(scores) + f"\n\ndemo took {total:.0f} s on {describe_machine()}; outputs in {output_dir}")
    return 0 if scores and all(s.passed for s in scores) else 1


if __name__ == "__main__":
    sys.exit(main())
