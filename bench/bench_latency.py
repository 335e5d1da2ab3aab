"""Latency of the perception nodes over Fast DDS at full size (a benchmark, not a test).

    python bench/bench_latency.py [--mode separate|container|container-dds|composed|both|hand-off|camera|all]
                                  [--rounds 1] [--frames 150] [--rate 15]
                                  [--source simulator|driver] [--scene test3]
                                  [--model models/classifier/model.skops]
                                  [--transport large-data|default] [--executor single|multi]
                                  [--params config/perception.yaml]
                                  [--watch-stages on|off] [--results latency_runs.csv]

The clouds come from --source:
  simulator  (the default) the simulator node itself, tabletop_sim, on the same
             cores, publishing scene --scene at --rate Hz as `make demo` runs it
             (1024 * 576 camera, ~576k points, 9 MB per cloud, with the camera
             image, tf and joint states); its frames are counted on the camera's
             camera_info, which carries the cloud's stamp;
  driver     this process publishes one rendered simulator frame again and again,
             each time with a fresh stamp (the simulator's own cost left out).
This process subscribes to /pr2/detected_objects and the nodes' StageTimes
topics. The nodes run as three processes (filter_node, cluster_node,
classifier_node: mode `separate`), or in one perception_container, whose nodes hand
messages over in the process (`container`) or, for comparison, through DDS
(`container-dds`, its --intra-process off). In `composed` (--source simulator only) the
simulator runs in the container too, so the camera's cloud is handed over decoded
instead of crossing DDS. `both` runs separate and container, `hand-off` container-dds
and container, `camera` container and composed, `all` separate, container and composed;
--rounds repeats the modes interleaved, so a before/after comparison sees the same load.

Reported per mode:
  - each node's work per frame: StageTimes total (the callback, from decode
    to publish) and its stages, median / 90th percentile / max;
  - each node process's CPU time per published frame (psutil: everything the
    process did, rclpy deserialisation and DDS threads included);
  - end-to-end latency: header stamp (taken just before publication; the
    simulator encodes its cloud after taking it) to the detections' arrival
    here, median / 90th percentile / max, and to the arrival here of the
    filter's and the cluster node's outputs (so the cloud's transfer shows as
    stamp -> objects minus the filter's work);
  - recognition: of the answered frames, those whose detections are exactly the
    scene's visible objects, each labelled right ('unknown' for an object the model
    does not know; a frame that is not answered counts in the frames answered, not here);
  - frames published, and how many reached each node and the end;
  - the goal of the mode (GOALS) and whether it was met.
Each measured case is appended as one row to bench/results/<--results> (series 3; see
bench/results/README.md), unless --results ''.
--transport large-data (the default) gives every process, this one and the
simulator included, config/fastdds_large_data.xml (as the nodes pick by themselves);
default runs all of them on Fast DDS's built-in transports.
The classifier uses --model if it exists, else a small model trained here on
synthetic renders (timing depends on the feature computation, not on how
well the model was trained). A --model the classifier would refuse (one trained
with other features than the params file's, an older file format) stops the run with
the reason before anything starts: the classifier would label every object unknown.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import datetime

import numpy as np
import summary
from pr2_perception.machine import describe as describe_machine
from pr2_perception.ros.process import isolate_graph

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
# Per mode: (median, p90) publication -> detections, ms, with every frame answered. The
# container with the hand-off aims at half a 15 Hz frame, three processes at three quarters
# (one frame with a margin for a slower machine), the container through DDS, a comparison,
# at one frame.
GOALS = {"separate": (50, 60), "container-dds": (66, 80), "container": (33, 40), "composed": (33, 40)}
MODE_SETS = {"both": ["separate", "container"], "hand-off": ["container-dds", "container"],
             "camera": ["container", "composed"], "all": ["separate", "container", "composed"]}
# The composed mode's container: the simulator beside the perception nodes.
COMPOSED_NODES = "sim,filter,cluster,classifier"
SERIES = "3"  # the rows this benchmark appends itself (bench/results/README.md)
NODE_TOPICS = {"filter_node": "/pr2/filter/timing", "cluster_node": "/pr2/cluster/timing",
               "classifier_node": "/pr2/classifier/timing"}


def scene_cloud(scene: str):
    """``(cloud, description, the visible objects' names sorted)``: a full-resolution noisy
    simulator frame (rendered once, republished with new stamps); the synthetic render of
    the same scene when the simulator cannot run."""
    try:
        os.environ.setdefault("MUJOCO_GL", "egl")
        from pr2_sim.simulator import Simulator

        sim = Simulator(scene, seed=0)
        try:
            frame = sim.capture()
            visible = sorted(item.name for item in sim.ground_truth(frame) if item.n_points)
            return frame.cloud, f"simulator scene {scene}", visible
        finally:
            sim.close()
    except Exception as error:  # noqa: BLE001 -- any simulator problem: fall back
        from pr2_sim.analytic import tabletop_scene

        number = int(scene[-1]) if scene[-1:].isdigit() else 3
        synthetic = tabletop_scene(number, seed=0)
        return (synthetic.cloud, f"synthetic scene {number} (the simulator failed: "
                                 f"{type(error).__name__}: {error})", sorted(synthetic.names))


def small_model(path: Path) -> Path:
    """A classifier over every synthetic object, 4 yaws each, with the default features."""
    from pr2_perception.classifier import fit_classifier, save_model
    from pr2_perception.filters import voxel_downsample
    from pr2_perception.pipeline import PerceptionParams, featurise
    from pr2_sim.analytic import object_box, render
    from pr2_sim.objects import load_catalogue

    params = PerceptionParams()
    features, labels = [], []
    for i, name in enumerate(load_catalogue()):
        for yaw in np.linspace(0, 2 * np.pi, 4, endpoint=False):
            cloud, _ = render([object_box(name, (0.55, 0.0, 0.61, yaw), 0)], 512, 288,
                              floor=False, seed=i)
            cloud = voxel_downsample(cloud.select(cloud.xyz[:, 2] > 0.62), params.filter.voxel_leaf)
            features.append(featurise(cloud, params.classifier.feature_config))
            labels.append(name)
    save_model(path, fit_classifier(features, labels, params.classifier.feature_config))
    return path


def model_labels(model: Path, params_file: Path) -> tuple[str, ...]:
    """The labels of ``model`` as classifier_node, started with ``params_file``, loads it; a
    ModelError naming the problem and its fix when the node would refuse it (and so label
    every object unknown)."""
    import yaml

    from pr2_perception.classifier import load_model
    from pr2_perception.ros.params import core_parameters

    specs, build = core_parameters("classifier_node")
    given = ((yaml.safe_load(params_file.read_text()) or {}).get("classifier_node") or {}) \
        .get("ros__parameters") or {}
    values = {spec.name: given.get(spec.name, spec.default) for spec in specs}
    values["model_path"] = str(model)
    return load_model(model, build(values).feature_config).labels


def expected_labels(names, known) -> list[str]:
    """What right recognition labels the objects ``names``: their names, but 'unknown' for
    an object the model was not trained on (its open set's answer), sorted."""
    from pr2_perception.classifier import UNKNOWN_LABEL

    return sorted(name if name in known else UNKNOWN_LABEL for name in names)


def process_cpu_seconds(process) -> float:
    """CPU time of a process and its children (the ROS wheels' bootstrapper may re-execute)."""
    import psutil

    try:
        root = psutil.Process(process.pid)
        total = 0.0
        for p in [root] + root.children(recursive=True):
            times = p.cpu_times()
            total += times.user + times.system
        return total
    except psutil.NoSuchProcess:
        return float("nan")


def stats(values) -> str:
    values = np.asarray(values, float)
    if values.size == 0:
        return "n/a"
    return (f"median {np.median(values):6.1f}  p90 {np.percentile(values, 90):6.1f}  "
            f"max {values.max():6.1f}")


class Driver:
    """Publishes the scene cloud at a fixed rate and records what comes back."""

    def __init__(self, cloud, rate_hz: float, known_labels=(), watch_stages: bool = True):
        """``cloud``: what to publish, or None when the simulator publishes; ``known_labels``:
        the model's (an object of the scene outside them is right as 'unknown'); ``watch_stages``:
        subscribe to the filter's and the cluster node's outputs too (then they go through
        DDS to this process, even from a container)."""
        import rclpy
        from rclpy.node import Node
        from sensor_msgs.msg import CameraInfo, PointCloud2

        from pr2_perception.ros import qos
        from pr2_perception.ros.pointcloud2 import cloud_to_msg
        from pr2_perception_interfaces.msg import DetectedObjectArray, StageTimes

        self.rclpy = rclpy
        rclpy.init()
        self.node = Node("bench_latency_driver")
        self.msg = None if cloud is None else cloud_to_msg(cloud, frame_id="world")
        self.period = 1.0 / rate_hz
        if cloud is None:  # the simulator's frames, counted by their camera_info
            self.node.create_subscription(CameraInfo, "/camera/rgb/camera_info", self.on_frame,
                                          qos.LATCHED)
            self.node.create_subscription(DetectedObjectArray, "/pr2/sim/ground_truth",
                                          self.on_truth, qos.LATCHED)
        else:
            self.publisher = self.node.create_publisher(PointCloud2, "/pr2/world/points", qos.CLOUD)
        self.lock = threading.Lock()
        self.published: list[int] = []  # stamps (ns)
        self.arrived: dict[int, float] = {}  # stamp -> latency ms
        self.objects: dict[int, list[str]] = {}  # stamp -> the labels detected
        self.known_labels = tuple(known_labels)
        self.expected: list[str] | None = None  # the scene's visible objects' right labels, sorted
        self.stage_arrival: dict[str, dict[int, float]] = {"/pr2/objects/points": {},
                                                           "/pr2/clusters": {}}
        self.timing: dict[str, dict[int, object]] = {node: {} for node in NODE_TOPICS}
        self.recording = False
        self.counting = False  # the simulator's frames are counted while set
        self.published_set: set[int] = set()
        self.node.create_subscription(DetectedObjectArray, "/pr2/detected_objects",
                                      self.on_detections, qos.CLOUD)
        if watch_stages:
            self.node.create_subscription(PointCloud2, "/pr2/objects/points",
                                          lambda m: self.on_stage("/pr2/objects/points", m), qos.CLOUD)
            self.node.create_subscription(DetectedObjectArray, "/pr2/clusters",
                                          lambda m: self.on_stage("/pr2/clusters", m), qos.CLOUD)
        for node_name, topic in NODE_TOPICS.items():
            self.node.create_subscription(
                StageTimes, topic, lambda m, n=node_name: self.on_timing(n, m), qos.DETECTIONS)
        from rclpy.executors import SingleThreadedExecutor

        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.spinner = threading.Thread(target=self._spin, daemon=True)
        self.spinner.start()

    def _spin(self):
        try:
            self.executor.spin()
        except Exception:  # shutdown while spinning
            pass

    @staticmethod
    def _ns(stamp) -> int:
        return stamp.sec * 1_000_000_000 + stamp.nanosec

    def on_frame(self, msg) -> None:
        stamp = self._ns(msg.header.stamp)
        with self.lock:
            if self.counting:
                self.published.append(stamp)
                self.published_set.add(stamp)

    def on_truth(self, msg) -> None:
        with self.lock:
            self.expected = expected_labels([o.label for o in msg.objects], self.known_labels)

    def on_detections(self, msg) -> None:
        now = time.time_ns()
        stamp = self._ns(msg.header.stamp)
        with self.lock:
            if self.recording and stamp in self.published_set:
                self.arrived[stamp] = (now - stamp) / 1e6
                self.objects[stamp] = sorted(o.label for o in msg.objects)

    def on_stage(self, topic: str, msg) -> None:
        now = time.time_ns()
        stamp = self._ns(msg.header.stamp)
        with self.lock:
            if self.recording and stamp in self.published_set:
                self.stage_arrival[topic][stamp] = (now - stamp) / 1e6

    def on_timing(self, node_name: str, msg) -> None:
        stamp = self._ns(msg.header.stamp)
        with self.lock:
            if self.recording and stamp in self.published_set:
                self.timing[node_name][stamp] = msg

    def wait_for_graph(self, timeout_s: float = 60.0) -> None:
        """Until the whole chain is matched (volatile topics drop frames sent before that)."""
        deadline = time.monotonic() + timeout_s
        chain = ["/pr2/world/points", "/pr2/objects/points", "/pr2/clusters"]
        while time.monotonic() < deadline:
            if all(self.node.count_subscribers(t) > 0 for t in chain) and \
                    self.node.count_publishers("/pr2/detected_objects") > 0 and \
                    self.node.count_publishers("/pr2/world/points") > 0:
                return
            time.sleep(0.1)
        raise RuntimeError("the perception nodes did not come up (see their logs)")

    def publish_frames(self, n: int, record: bool) -> None:
        """Publish n frames (or, from the simulator, wait for n frames' time), recording
        what comes back when ``record``."""
        with self.lock:
            self.published_set = set()
            self.recording = record
        if self.msg is None:
            with self.lock:
                self.counting = record
            time.sleep(n * self.period)
            with self.lock:  # later frames are not counted, nor answers to them recorded
                self.counting = False
        start = time.monotonic()
        for i in range(n if self.msg is not None else 0):
            target = start + i * self.period
            delay = target - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            stamp = time.time_ns()
            self.msg.header.stamp.sec, self.msg.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
            with self.lock:
                if record:
                    self.published.append(stamp)
                    self.published_set.add(stamp)
            self.publisher.publish(self.msg)
        time.sleep(1.0)  # let the last frames through
        with self.lock:
            self.recording = False

    def close(self) -> None:
        self.executor.shutdown()
        self.spinner.join(timeout=10.0)
        self.node.destroy_node()
        self.rclpy.try_shutdown()


def start_nodes(mode: str, params_files: list[Path], log_dir: Path, executor: str | None):
    # Later files override earlier ones (rcl merges --params-file in order).
    ros_args = ["--ros-args"] + [arg for path in params_files for arg in ("--params-file", str(path))]
    if mode == "separate":
        commands = {name: [str(BIN / name)] + ros_args for name in NODE_TOPICS}
    else:
        extra = ["--executor", executor] if executor else []
        extra += ["--intra-process", "off" if mode == "container-dds" else "on"]
        if mode == "composed":
            extra += ["--nodes", COMPOSED_NODES]
        commands = {"perception_container": [str(BIN / "perception_container")] + extra + ros_args}
    processes = {}
    for name, command in commands.items():
        log = open(log_dir / f"{mode}_{name}.log", "w")
        processes[name] = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT)
    return processes


def stop_nodes(processes) -> None:
    for process in processes.values():
        process.terminate()
    for process in processes.values():
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()


def start_simulator(args, log_dir: Path) -> subprocess.Popen:
    """tabletop_sim publishing --scene at --rate Hz, as bringup starts it."""
    log = open(log_dir / "tabletop_sim.log", "w")
    return subprocess.Popen([str(BIN / "tabletop_sim"), "--ros-args", "--params-file",
                             str(simulator_params(args, log_dir))], stdout=log, stderr=subprocess.STDOUT)


def simulator_params(args, log_dir: Path) -> Path:
    """The simulator's parameters (--scene, --rate) as a params file: in the composed mode's
    container they must reach tabletop_sim alone."""
    path = log_dir / "tabletop_sim.yaml"
    path.write_text(f"tabletop_sim:\n  ros__parameters:\n    scene: {args.scene}\n"
                    f"    rate: {float(args.rate)}\n")
    return path


def run_mode(mode: str, driver: Driver, args, params_files: list[Path], log_dir: Path,
             others: dict, log: dict) -> None:
    """One layout's run; ``others``: processes that keep running (the simulator, in every
    mode but the composed one, which has its own), whose CPU time is reported too."""
    if mode == "composed":
        if "tabletop_sim" in others:  # one simulator at a time on the topic
            stop_nodes({"tabletop_sim": others.pop("tabletop_sim")})
        params_files = params_files + [simulator_params(args, log_dir)]
    elif args.source == "simulator" and "tabletop_sim" not in others:
        others["tabletop_sim"] = start_simulator(args, log_dir)
    processes = start_nodes(mode, params_files, log_dir, args.executor)
    measured = {**processes, **others}
    try:
        driver.wait_for_graph()
        driver.publish_frames(args.warmup, record=False)
        with driver.lock:
            driver.published.clear()
            driver.arrived.clear()
            driver.objects.clear()
            for table in driver.stage_arrival.values():
                table.clear()
            for table in driver.timing.values():
                table.clear()
        cpu_before = {name: process_cpu_seconds(p) for name, p in measured.items()}
        wall = time.monotonic()
        driver.publish_frames(args.frames, record=True)
        wall = time.monotonic() - wall
        cpu = {name: process_cpu_seconds(p) - cpu_before[name] for name, p in measured.items()}
    finally:
        stop_nodes(processes)
    report(mode, driver, cpu, wall, args, log)


def report(mode: str, driver: Driver, cpu: dict, wall: float, args, log: dict) -> None:
    published = len(driver.published)
    title = ("three processes (filter_node, cluster_node, classifier_node)" if mode == "separate"
             else f"one perception_container{' with the simulator in it' if mode == 'composed' else ''} "
                  f"(executor: {args.executor or 'default'}, hand-off "
                  f"in the process {'off' if mode == 'container-dds' else 'on'})")
    title += f", transport: {args.transport}"
    seconds = args.frames / args.rate
    print(f"\n== {title}: {published} frames published in {seconds:.0f} s "
          f"({published / seconds:.1f} Hz, source: {args.source}) ==")
    for node_name, table in driver.timing.items():
        messages = list(table.values())
        totals = [m.total_milliseconds for m in messages]
        print(f"{node_name:16s} frames {len(messages):4d}/{published}  work ms: {stats(totals)}")
        if messages:
            stage_names = list(messages[0].stages)
            parts = []
            for stage in stage_names:
                values = [m.milliseconds[list(m.stages).index(stage)] for m in messages
                          if stage in m.stages]
                parts.append(f"{stage} {np.median(values):.1f}")
            print(f"{'':16s} stages (median ms): {', '.join(parts)}")
    answered = len(driver.arrived)
    for name, seconds in cpu.items():
        print(f"CPU {name:22s} {seconds / max(published, 1) * 1e3:6.1f} ms per published frame, "
              f"{seconds / max(answered, 1) * 1e3:6.1f} per answered one "
              f"({seconds / wall * 100:.0f} % of one core)")
    for topic, table in driver.stage_arrival.items():
        print(f"stamp -> {topic:20s} here   frames {len(table):4d}/{published}  "
              f"ms: {stats(list(table.values()))}")
    latencies = list(driver.arrived.values())
    print(f"end to end (stamp -> detections here) frames {len(latencies)}/{published}  "
          f"ms: {stats(latencies)}")
    if driver.objects:
        counts = np.bincount([len(labels) for labels in driver.objects.values()])
        print("objects per frame: " + ", ".join(f"{n}: {c}" for n, c in enumerate(counts) if c))
    recognition = ""
    if driver.expected is not None:
        right = sum(labels == driver.expected for labels in driver.objects.values())
        print(f"recognition: {right}/{answered} answered frames with exactly the scene's "
              f"{len(driver.expected)} visible objects, each labelled right ({', '.join(driver.expected)})")
        recognition = f"{right}/{answered} answered frames with all {len(driver.expected)} objects right"
    layout = {"separate": "three processes", "container": "one container",
              "container-dds": "one container, hand-off off",
              "composed": "one container with the simulator in it"}[mode]
    values = np.asarray(latencies, float)
    if values.size:
        median, p90 = float(np.median(values)), float(np.percentile(values, 90))
        goal_median, goal_p90 = GOALS[mode]
        met = median <= goal_median and p90 <= goal_p90 and len(latencies) == published
        goal = f"median <= {goal_median} ms, p90 <= {goal_p90} ms, every frame answered"
        print(f"goal ({mode}): {goal}: {'met' if met else 'missed'}")
        summary.record("latency", f"publication -> detections, {layout}, {args.source} at {args.rate:g} Hz",
                       f"median {median:.0f} ms, p90 {p90:.0f} ms; "
                       f"{len(latencies)}/{published} frames answered", recognition=recognition,
                       goal=goal, met=met)
        if args.results:
            watched = "" if args.watch_stages == "on" else "; --watch-stages off"
            cpu_text = "; ".join(f"{name} {seconds / max(published, 1) * 1e3:.1f}"
                                 for name, seconds in cpu.items())
            path = summary.append_row(args.results, {
                "series": SERIES, "run": log["run"], "date": log["date"], "machine": log["machine"],
                "mode": mode, "source": args.source, "frames": published,
                "median_ms": f"{median:.0f}", "p90_ms": f"{p90:.0f}",
                "notes": f"answered {len(latencies)}/{published}; {recognition or 'recognition n/a'}; "
                         f"CPU ms per frame: {cpu_text}; load after "
                         f"{', '.join(f'{v:.2f}' for v in os.getloadavg())}; goal "
                         f"{'met' if met else 'missed'}{watched}; {log['command']}"})
            print(f"appended to {path}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--mode", choices=[*GOALS, *MODE_SETS], default="both",
                        help="the layout(s) to measure (default: %(default)s; see above)")
    parser.add_argument("--rounds", type=int, default=1,
                        help="run the modes this many times, interleaved (default: 1)")
    parser.add_argument("--frames", type=int, default=150, help="measured frames per mode")
    parser.add_argument("--warmup", type=int, default=15, help="frames sent before measuring")
    parser.add_argument("--rate", type=float, default=15.0, help="publication rate, Hz")
    parser.add_argument("--source", choices=["simulator", "driver"], default="simulator",
                        help="who publishes the clouds (see above)")
    parser.add_argument("--scene", default="test3", help="simulator scene (test1..test3)")
    parser.add_argument("--model", default=str(ROOT / "pr2_perception/models/classifier/model.skops"))
    parser.add_argument("--executor", default=None, choices=["pipeline", "single", "multi"],
                        help="perception_container --executor (default: the container's)")
    parser.add_argument("--transport", default="large-data", choices=["large-data", "default"])
    parser.add_argument("--params", default=str(ROOT / "pr2_perception/config/perception.yaml"),
                        help="the nodes' params file (default: the shipped one, whose workspace "
                             "hint is the simulator's front table); --model overrides its model_path")
    parser.add_argument("--watch-stages", choices=("on", "off"), default="on",
                        help="also time the arrival of the filter's and the cluster node's outputs "
                             "here (default: on); off leaves a container's intermediate topics "
                             "without a subscriber in another process, as in the demo")
    parser.add_argument("--results", default="latency_runs.csv",
                        help="bench/results file each case is appended to ('' for none)")
    args = parser.parse_args(argv)
    if args.rounds < 1:
        parser.error(f"--rounds must be at least 1, got {args.rounds}")
    if args.source != "simulator" and "composed" in MODE_SETS.get(args.mode, [args.mode]):
        parser.error(f"--mode {args.mode}: the composed mode's clouds come from the simulator in the "
                     f"container; use --source simulator")
    if args.results and not (summary.RESULTS / args.results).is_file():
        parser.error(f"--results {args.results}: no such file in {summary.RESULTS}; name one of its "
                     f"CSV files (latency_runs.csv) or give '' to record nothing")
    isolate_graph(private=True)
    os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    machine = describe_machine()
    print(f"{machine}; RMW {os.environ.get('RMW_IMPLEMENTATION')}")
    log = {"run": summary.next_run(args.results, SERIES) if args.results else 0,
           "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
           "machine": machine, "command": "python bench/bench_latency.py " + " ".join(
               argv if argv is not None else sys.argv[1:])}
    print(f"ROS_DOMAIN_ID {os.environ['ROS_DOMAIN_ID']}; OMP_NUM_THREADS in the nodes: "
          f"{os.environ.get('OMP_NUM_THREADS', '1 (set by the nodes)')}")

    work = Path(tempfile.mkdtemp(prefix="bench_latency_"))
    if args.transport == "large-data":
        profile = ROOT / "pr2_perception" / "config" / "fastdds_large_data.xml"
    else:  # a profile file without profiles: every process on the built-in transports
        profile = work / "builtin_transports.xml"
        profile.write_text('<?xml version="1.0"?>\n<profiles xmlns="http://www.eprosima.com/'
                           'XMLSchemas/fastRTPS_Profiles">\n  <participant profile_name="unused"/>\n'
                           '</profiles>\n')
    os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(profile)
    try:
        model = Path(args.model)
        if not model.is_file():
            model = small_model(work / "model.skops")
            print(f"no model at {args.model}; trained a small one on synthetic renders")
        from pr2_perception.classifier import ModelError

        try:
            known = model_labels(model, Path(args.params))
        except ModelError as error:  # its message names the fix
            print(f"bench_latency: the classifier would refuse --model: {error}", file=sys.stderr)
            return 2
        model_file = work / "model_path.yaml"
        model_file.write_text(f"classifier_node:\n  ros__parameters:\n    model_path: {model}\n")
        params_files = [Path(args.params), model_file]
        print(f"params: {args.params} (model_path: {model})")
        others = {}  # the simulator, started by the first mode that has it outside the container
        if args.source == "simulator":
            cloud = None
            print(f"input: tabletop_sim, scene {args.scene} at {args.rate:g} Hz (1024 x 576 camera, "
                  f"~576k points, 9 MB per cloud)")
        else:
            cloud, source, expected = scene_cloud(args.scene)
            print(f"input: this process republishing {source}, {len(cloud)} points "
                  f"({len(cloud) * 16 / 1e6:.1f} MB as PointCloud2)")
        driver = Driver(cloud, args.rate, known, watch_stages=args.watch_stages == "on")
        if cloud is not None:
            driver.expected = expected_labels(expected, known)
        try:
            modes = MODE_SETS.get(args.mode, [args.mode]) * args.rounds
            for mode in modes:
                run_mode(mode, driver, args, params_files, work, others, log)
                time.sleep(1.0)
        finally:
            driver.close()
            stop_nodes(others)
        print(f"\nload average after: {', '.join(f'{v:.2f}' for v in os.getloadavg())}; "
              f"node logs: {work}")
    except BaseException:
        print(f"node logs: {work}", file=sys.stderr)
        raise
    return 0


if __name__ == "__main__":
    sys.exit(main())
