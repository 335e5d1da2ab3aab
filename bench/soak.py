"""A soak: the whole graph at 15 Hz for a long run, with a pick run every minute (a benchmark,
not a test, and not part of `make bench`).

    python bench/soak.py [--minutes 20] [--scene test1] [--pick-every 60] [--composed]
                         [--warmup 60] [--results bench/results/soak_runs.jsonl]

bringup starts the scene's graph with execute_picks:=true and the camera at 15 Hz, and by
default with the perception nodes as processes of their own (composed:=false: filter,
cluster, classifier and collision map), so that every node's memory and file descriptors
are its own and a leak names its node. --composed runs them in one perception_container, as
a plain `bringup` does.

Warm-up lasts until the mover's own first run (it picks as soon as its labels are stable)
has ended, and at least --warmup s from the start. Then, every --pick-every s for --minutes:
/tabletop_sim/reset (every object back at its scene pose, the arms home), then
/collision_map_node/reset (the map is rebuilt from the reset scene), a second of frames of
the reset scene, then /mover_node/run. A run's outcome is the mover's report
(/pr2/mover/report, latched YAML) once it is done or stopped, set against the simulator's
/pr2/sim/pick_report messages meanwhile.

Reported, each against its goal:
  - every graph process's memory (RSS) after warm-up and at the end: growth <= 20 MB;
  - frames answered: clouds published (counted by their stamps on camera_info, which the
    simulator stamps like the cloud) that came back on /pr2/detected_objects with the
    same stamp: >= 99 %;
  - every process's open file descriptors, and the /dev/shm/fastrtps_* files the graph's
    processes map, after warm-up and at the end: constant. The count of all such files on
    the machine is shown beside it, unjudged: other users' graphs come and go in it;
  - the picks: every pick the mover reports as a success has a simulator report of
    success, and the reverse.
Besides: every run's picks and the frames answered during it, each process's memory at
the start of every run (the trend behind the two figures), how many of the graph's
/dev/shm files outlive it, and the CPU the graph and the rest of the machine used, since
other work on a shared machine slows the graph. It prints a Markdown table and the machine
line and appends one JSON line to --results (bench/results/README.md describes it). Like
the other benchmarks it asserts nothing: a missed goal is reported, and the exit status is 1
only when the graph could not be run.
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from datetime import datetime, timezone
from pathlib import Path

import psutil
import yaml
from pr2_perception.machine import describe as describe_machine
from pr2_perception.ros.process import SHM_DIR, isolate_graph

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
RESULTS = ROOT / "bench" / "results" / "soak_runs.jsonl"
MEMORY_GROWTH_GOAL_MB = 20.0
ANSWERED_GOAL = 0.99
SIM_RESET, MAP_RESET, MOVER_RUN = "/tabletop_sim/reset", "/collision_map_node/reset", "/mover_node/run"
FINAL_STATES = ("done", "error")
"""The mover's report states that end a run."""
MAP_SETTLE_S = 1.0
"""Frames of the reset scene before a run: the collision map keeps a voxel once it was seen in
min_hits (3) frames, and a run started at once would plan its first pick on a map of three."""
REPORT_SETTLE_S = 2.0
"""The last pick's simulator report may follow the mover's final report, which the mover then
publishes again with that pick's arm contacts."""
RESET_PATIENCE_S = 30.0
"""How long a cycle retries a refused reset (a pick of an overrunning run still going)."""
ANSWER_GRACE_S = 3.0
"""After the end, how long answers to the last frames published may still come."""


def stamp_ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


class Observer:
    """This process's node: what the graph publishes, and the services the soak calls."""

    def __init__(self):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from sensor_msgs.msg import CameraInfo
        from std_msgs.msg import String
        from std_srvs.srv import Trigger

        from pr2_perception.ros import qos
        from pr2_perception_interfaces.msg import DetectedObjectArray, PickReport

        self.rclpy, self.Trigger = rclpy, Trigger
        rclpy.init()
        self.node = Node("soak_observer")
        self.lock = threading.Lock()
        self.published: dict[int, float] = {}
        """Stamp (ns) of every frame published -> when it was seen here (monotonic s)."""
        self.answered: set[int] = set()
        self.latest_answer = 0
        """The newest stamp answered, ns."""
        self.reports: list[tuple[float, dict]] = []
        """(arrival, the mover's report as a dict), in order."""
        self.pick_reports: list[tuple[float, dict]] = []
        self.node_frames: dict[str, int] = {}
        """Each node's own frame count, from its /diagnostics status."""
        subscribe = self.node.create_subscription
        subscribe(CameraInfo, "/camera/rgb/camera_info", self.on_frame, qos.LATCHED)
        subscribe(DetectedObjectArray, "/pr2/detected_objects", self.on_detections, qos.DETECTIONS)
        subscribe(String, "/pr2/mover/report", self.on_report, qos.LATCHED)
        subscribe(PickReport, "/pr2/sim/pick_report", self.on_pick_report, qos.DETECTIONS)
        subscribe(DiagnosticArray, "/diagnostics", self.on_diagnostics, 10)
        self.clients = {name: self.node.create_client(Trigger, name)
                        for name in (SIM_RESET, MAP_RESET, MOVER_RUN)}
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.spinner = threading.Thread(target=self._spin, daemon=True)
        self.spinner.start()

    def _spin(self) -> None:
        try:
            self.executor.spin()
        except Exception:  # shutdown while spinning
            pass

    def on_frame(self, msg) -> None:
        with self.lock:
            self.published.setdefault(stamp_ns(msg.header.stamp), time.monotonic())

    def on_detections(self, msg) -> None:
        stamp = stamp_ns(msg.header.stamp)
        with self.lock:
            self.answered.add(stamp)
            self.latest_answer = max(self.latest_answer, stamp)

    def on_report(self, msg) -> None:
        try:
            document = yaml.safe_load(msg.data)
        except yaml.YAMLError:
            document = {"state": "unreadable", "error": msg.data}
        with self.lock:
            self.reports.append((time.monotonic(), document))

    def on_pick_report(self, msg) -> None:
        from pr2_pick_place.results import PickReason

        try:
            reason = PickReason(msg.reason).name
        except ValueError:
            reason = f"unknown reason {msg.reason}"
        with self.lock:
            self.pick_reports.append((time.monotonic(), {
                "object": msg.object_name, "arm": msg.arm_name, "success": bool(msg.success),
                "reason": reason}))

    def on_diagnostics(self, msg) -> None:
        for status in msg.status:
            frames = next((v.value for v in status.values if v.key == "frames"), None)
            if frames is not None and frames.isdigit():
                with self.lock:
                    self.node_frames[status.name.split(":")[0]] = int(frames)

    def call(self, service: str, timeout_s: float = 10.0) -> tuple[bool, str]:
        """(success, message) of a Trigger service; (False, why) when it does not answer."""
        client = self.clients[service]
        if not client.wait_for_service(timeout_sec=timeout_s):
            return False, f"{service} is not available"
        future = client.call_async(self.Trigger.Request())
        if not wait_until(future.done, timeout_s):
            client.remove_pending_request(future)
            return False, f"{service} did not answer within {timeout_s:g} s"
        return bool(future.result().success), future.result().message

    def reports_since(self, since: float) -> list[dict]:
        with self.lock:
            return [report for arrival, report in self.reports if arrival >= since]

    def pick_reports_since(self, since: float) -> list[dict]:
        with self.lock:
            return [report for arrival, report in self.pick_reports if arrival >= since]

    def frames_between(self, start: float, end: float) -> tuple[int, int]:
        """(published, answered) of the frames seen published between two monotonic times."""
        with self.lock:
            stamps = [stamp for stamp, seen in self.published.items() if start <= seen <= end]
            return len(stamps), sum(stamp in self.answered for stamp in stamps)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.try_shutdown()


def wait_until(done, timeout_s: float, poll_s: float = 0.05) -> bool:
    deadline = time.monotonic() + timeout_s
    while not done():
        if time.monotonic() > deadline:
            return False
        time.sleep(poll_s)
    return True


# ---------------------------------------------------------------- the graph's processes
def executable_name(process: psutil.Process, names) -> str | None:
    """Which of our executables ``process`` runs (a console script: python, then its path)."""
    try:
        arguments = process.cmdline()[:2]
    except psutil.Error:
        return None
    return next((os.path.basename(a) for a in arguments if os.path.basename(a) in names), None)


def graph_processes(bringup: subprocess.Popen, names: list[str], log: Path,
                    timeout_s: float = 60.0) -> dict[str, psutil.Process]:
    """bringup's children by executable name, once every one of ``names`` runs."""
    deadline = time.monotonic() + timeout_s
    while True:
        found = {}
        for child in psutil.Process(bringup.pid).children():
            name = executable_name(child, names)
            if name:
                found[name] = child
        if len(found) == len(names):
            return {name: found[name] for name in names}
        if bringup.poll() is not None:
            raise RuntimeError(f"bringup exited with code {bringup.returncode}; see {log}")
        if time.monotonic() > deadline:
            raise RuntimeError(f"only {sorted(found)} of {names} started within {timeout_s:g} s; see {log}")
        time.sleep(0.5)


def shm_files() -> set[str]:
    """The Fast DDS files in /dev/shm, every user's and process's (segments, port queues and
    their lock files)."""
    return {path.name for path in Path(SHM_DIR).glob("fastrtps_*")}


def sample(process: psutil.Process) -> dict:
    """A process's memory (MB: RSS, and its anonymous and shared-memory parts), open file
    descriptors, CPU seconds, and the Fast DDS files in /dev/shm it maps."""
    with process.oneshot():
        rss, fds = process.memory_info().rss, process.num_fds()
        times = process.cpu_times()
    status = {}
    with open(f"/proc/{process.pid}/status") as lines:
        for line in lines:
            key, _, value = line.partition(":")
            if key in ("RssAnon", "RssShmem"):
                status[key] = int(value.split()[0]) / 1024
    with open(f"/proc/{process.pid}/maps") as lines:
        mapped = {line.split()[-1] for line in lines if f"{SHM_DIR}/fastrtps_" in line}
    return {"rss_mb": rss / 2**20, "anon_mb": status.get("RssAnon"), "shmem_mb": status.get("RssShmem"),
            "fds": fds, "cpu_s": times.user + times.system, "shm_mapped": mapped}


def sample_all(processes: dict[str, psutil.Process]) -> dict[str, dict]:
    return {name: sample(process) for name, process in processes.items()}


def machine_busy_seconds() -> float:
    """CPU seconds every core of the machine has been busy since boot."""
    times = psutil.cpu_times()
    return sum(times) - times.idle - getattr(times, "iowait", 0.0)


# ---------------------------------------------------------------- a pick run
def pick_run(observer: Observer, number: int, budget_s: float) -> dict:
    """One cycle: reset the scene and the map, start the mover's run and wait for its end
    (at most ``budget_s`` from the cycle's start); its picks against the simulator's."""
    started = time.monotonic()
    run = {"run": number, "reset_refusals": 0, "state": None, "picks": [], "problems": []}
    _pick_run(observer, run, started, budget_s)
    # The cycle's frames are counted apart at the end, once the last ones' answers are in:
    # while the arm moves the simulator renders every frame.
    run["window"] = (started, time.monotonic())
    return run


def _pick_run(observer: Observer, run: dict, started: float, budget_s: float) -> None:
    """pick_run's steps, filling in ``run``; a step that fails ends it with the problem."""
    while True:
        ok, message = observer.call(SIM_RESET)
        if ok:
            break
        run["reset_refusals"] += 1
        if time.monotonic() - started > RESET_PATIENCE_S:
            run["problems"].append(f"the simulator refused every reset for {RESET_PATIENCE_S:g} s: {message}")
            return
        time.sleep(1.0)
    ok, message = observer.call(MAP_RESET)
    if not ok:
        run["problems"].append(f"the collision map was not reset: {message}")
    settled = time.time_ns() + int(MAP_SETTLE_S * 1e9)
    if not wait_until(lambda: observer.latest_answer >= settled, 30.0):
        run["problems"].append("no detections of the reset scene within 30 s")
        return

    called = time.monotonic()
    ok, message = observer.call(MOVER_RUN)
    if not ok:
        run["problems"].append(f"{MOVER_RUN} refused: {message}")
        return
    finished = wait_until(lambda: any(r.get("state") in FINAL_STATES for r in observer.reports_since(called)),
                          max(1.0, budget_s - (time.monotonic() - started)))
    run["seconds"] = round(time.monotonic() - called, 1)
    if finished:
        time.sleep(REPORT_SETTLE_S)
    reports = observer.reports_since(called)
    report = reports[-1] if reports else {}
    run["state"] = report.get("state") if finished else f"unfinished ({report.get('state', 'no report')})"
    if report.get("error"):
        run["problems"].append(f"the mover stopped: {report['error']}")
    run["picks"], disagreements = compare(report.get("picks") or [], observer.pick_reports_since(called))
    run["problems"] += disagreements


def compare(mover_picks: list[dict], sim_reports: list[dict]) -> tuple[list[dict], list[str]]:
    """Each pick with what the mover and the simulator said of it, and where they disagree: a
    success on one side must be a success on the other (an unanswered pick counts as none)."""
    by_object: dict[str, list[dict]] = {}
    for report in sim_reports:
        by_object.setdefault(report["object"], []).append(report)
    picks, disagreements = [], []
    for pick in mover_picks:
        reports = by_object.pop(pick["object"], [])
        mover_success, sim_success = pick.get("success") is True, any(r["success"] for r in reports)
        reasons = [r["reason"] for r in reports] or ["no report"]
        picks.append({"object": pick["object"], "mover": pick.get("success"), "simulator": reasons,
                      "agree": mover_success == sim_success})
        if mover_success != sim_success:
            disagreements.append(f"{pick['object']}: the mover reports "
                                 f"{'success' if mover_success else pick.get('success')}, the simulator "
                                 f"{', '.join(reasons)}")
    for name, reports in by_object.items():
        if any(r["success"] for r in reports):  # placed, and the mover does not know
            picks.append({"object": name, "mover": "not reported", "simulator": [r["reason"] for r in reports],
                          "agree": False})
            disagreements.append(f"{name}: the simulator placed it; the mover's report has no such pick")
    return picks, disagreements


# ---------------------------------------------------------------- the figures
def figures(warm: dict, end: dict, shm: dict, published: int, answered: int, runs: list[dict]) -> list[tuple]:
    """The table's rows: (figure, value, goal, met), met None where there is no goal."""
    rows = []
    for name in warm:
        before, after = warm[name]["rss_mb"], end[name]["rss_mb"]
        rows.append((f"memory (RSS), {name}", f"{before:.1f} -> {after:.1f} MB ({after - before:+.1f})",
                     f"growth <= {MEMORY_GROWTH_GOAL_MB:g} MB", after - before <= MEMORY_GROWTH_GOAL_MB))
    share = answered / published if published else 0.0
    rows.append(("frames answered", f"{answered} of {published} ({100 * share:.2f} %)",
                 f">= {100 * ANSWERED_GOAL:g} %", share >= ANSWERED_GOAL))
    during = [sum(run["frames"][i] for run in runs) for i in (0, 1)]
    rows.append(("frames answered during the pick runs", f"{during[1]} of {during[0]}", "", None))
    for name in warm:
        before, after = warm[name]["fds"], end[name]["fds"]
        rows.append((f"open file descriptors, {name}", f"{before} -> {after}", "constant", before == after))
    rows.append(("/dev/shm/fastrtps_* files the graph maps", f"{shm['graph_start']} -> {shm['graph_end']}",
                 "constant", shm["graph_start"] == shm["graph_end"]))
    rows.append(("/dev/shm/fastrtps_* files, whole machine (other users' too)",
                 f"{shm['start']} -> {shm['end']}", "", None))
    picks = [pick for run in runs for pick in run["picks"]]
    agreeing = sum(pick["agree"] for pick in picks)
    rows.append(("picks: the mover's outcome against the simulator's", f"{agreeing} of {len(picks)} agree",
                 "all agree", bool(picks) and agreeing == len(picks)))
    placed = sum("PLACED" in pick["simulator"] for pick in picks)
    rows.append(("picks placed (simulator)", f"{placed} of {len(picks)}", "", None))
    finished = sum(run["state"] == "done" for run in runs)
    refusals = sum(run["reset_refusals"] for run in runs)
    rows.append(("pick runs done", f"{finished} of {len(runs)} ({refusals} resets refused)", "", None))
    return rows


def table(rows: list[tuple]) -> str:
    lines = ["| figure | value | goal | |", "|---|---|---|---|"]
    lines += [f"| {figure} | {value} | {goal} | {'' if met is None else 'met' if met else 'MISSED'} |"
              for figure, value, goal, met in rows]
    return "\n".join(lines)


# ---------------------------------------------------------------- the soak
def soak(args, observer: Observer, processes: dict, bringup: subprocess.Popen) -> dict:
    """Warm-up, then the measured cycles; everything the report and the results line need."""
    started = time.monotonic()
    if not wait_until(lambda: any(r.get("state") in FINAL_STATES for r in observer.reports_since(0.0)), 600.0):
        raise RuntimeError("the mover's first run did not end within 600 s of the start")
    warm_up_run = observer.reports_since(0.0)[-1]
    time.sleep(max(0.0, args.warmup - (time.monotonic() - started)))
    warm = sample_all(processes)
    shm = {"start": len(shm_files()), "graph_start": len(set().union(*(s["shm_mapped"] for s in warm.values())))}
    busy, load_start = machine_busy_seconds(), os.getloadavg()
    own = psutil.Process()
    own_cpu = sum(own.cpu_times()[:2])
    measured_from = time.monotonic()
    end_at = measured_from + args.minutes * 60
    count = max(1, int(args.minutes * 60 // args.pick_every))
    runs, trend = [], {name: [] for name in processes}
    print(f"warm-up: {measured_from - started:.0f} s (the mover's first run: {warm_up_run.get('state')}); "
          f"then {count} pick runs, one every {args.pick_every:g} s, for {args.minutes:g} min", flush=True)
    for number in range(count):
        time.sleep(max(0.0, measured_from + number * args.pick_every - time.monotonic()))
        begun = time.monotonic() - measured_from
        if bringup.poll() is not None:
            raise RuntimeError(f"the graph stopped (bringup exited with code {bringup.returncode})")
        for name, process in processes.items():
            trend[name].append(round(process.memory_info().rss / 2**20, 1))
        run = pick_run(observer, number + 1, args.pick_every)
        runs.append(run)
        outcome = ", ".join(f"{p['object']} {'/'.join(p['simulator'])}" for p in run["picks"]) or "no picks"
        print(f"run {number + 1}/{count} from {begun:.0f} s: {run['state']} after {run.get('seconds', '-')} s; "
              f"{outcome}"
              + (f"; PROBLEMS: {'; '.join(run['problems'])}" if run["problems"] else ""), flush=True)
    time.sleep(max(0.0, end_at - time.monotonic()))
    measured_to = time.monotonic()
    end = sample_all(processes)
    mapped = set().union(*(s["shm_mapped"] for s in end.values()))
    shm.update(end=len(shm_files()), graph_end=len(mapped))
    wall = measured_to - measured_from
    graph_cpu = sum(end[n]["cpu_s"] - warm[n]["cpu_s"] for n in processes)
    own_cpu = sum(own.cpu_times()[:2]) - own_cpu
    others_cpu = machine_busy_seconds() - busy - graph_cpu - own_cpu
    time.sleep(ANSWER_GRACE_S)
    published, answered = observer.frames_between(measured_from, measured_to)
    for run in runs:
        run["frames"] = list(observer.frames_between(*run.pop("window")))
    return {"warm": warm, "end": end, "shm": shm, "runs": runs, "trend": trend, "published": published,
            "answered": answered, "wall": wall, "graph_cores": graph_cpu / wall, "own_cores": own_cpu / wall,
            "others_cores": others_cpu / wall, "load_start": load_start, "load_end": os.getloadavg(),
            "warm_up_s": measured_from - started, "warm_up_run": warm_up_run.get("state"),
            "node_frames": dict(observer.node_frames), "graph_files": mapped}


def stop(bringup: subprocess.Popen, processes: dict) -> None:
    """SIGINT to bringup, which stops its graph; whatever of it is left after 30 s is killed."""
    if bringup.poll() is None:
        bringup.send_signal(signal.SIGINT)
    try:
        bringup.wait(timeout=30)
    except subprocess.TimeoutExpired:
        bringup.kill()
        bringup.wait()
    for process in processes.values():
        try:
            process.wait(timeout=5)
        except psutil.TimeoutExpired:
            process.kill()
        except psutil.NoSuchProcess:
            pass


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--minutes", type=float, default=20.0, help="measured time after warm-up")
    parser.add_argument("--scene", default="test1", help="a scene with a pick list: test1, test2, test3")
    parser.add_argument("--pick-every", type=float, default=60.0, help="seconds from one pick run to the next")
    parser.add_argument("--composed", action="store_true",
                        help="the perception nodes in one perception_container (default: one process each)")
    parser.add_argument("--warmup", type=float, default=60.0,
                        help="shortest warm-up, s (it also lasts until the mover's first run has ended)")
    parser.add_argument("--results", default=str(RESULTS),
                        help="JSON-lines file the soak's line is appended to ('' writes none)")
    args = parser.parse_args(argv)
    if args.pick_every < 20 or args.minutes * 60 < args.pick_every:
        parser.error("--pick-every must be at least 20 s and at most --minutes")
    isolate_graph(private=True)
    os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ["PYTHONUNBUFFERED"] = "1"
    command = " ".join(["python bench/soak.py", *(sys.argv[1:] if argv is None else argv)])
    machine = describe_machine()
    print(f"{machine}; RMW {os.environ['RMW_IMPLEMENTATION']}; ROS_DOMAIN_ID {os.environ['ROS_DOMAIN_ID']}",
          flush=True)

    from pr2_tools.bringup import graph_commands, parse_launch_args

    work = Path(tempfile.mkdtemp(prefix="soak_"))
    launch = [f"scene:={args.scene}", "execute_picks:=true", "rate:=15.0",
              f"composed:={'true' if args.composed else 'false'}", f"output_dir:={work / 'outputs'}"]
    names = [os.path.basename(line[0]) for line in graph_commands(parse_launch_args(launch))]
    if "mover_node" not in names:
        parser.error(f"scene {args.scene} has no pick list, so no mover to run")
    shm_before = len(shm_files())
    log = work / "bringup.log"
    print(f"graph: bringup {' '.join(launch)} ({', '.join(names)}); logs: {log}", flush=True)
    observer = Observer()
    with open(log, "w") as out:
        bringup = subprocess.Popen([str(BIN / "bringup"), *launch], stdout=out, stderr=subprocess.STDOUT)
    processes = {}
    try:
        processes = graph_processes(bringup, names, log)
        result = soak(args, observer, processes, bringup)
    except (RuntimeError, psutil.Error) as error:
        print(f"soak: {error}", file=sys.stderr)
        return 1
    finally:
        stop(bringup, processes)
        observer.close()
    time.sleep(1.0)  # the last participants' files go as their processes end
    left = {path for path in result.pop("graph_files") if os.path.exists(path)}
    result["shm"].update(before=shm_before, after_stop=len(shm_files()), graph_left=len(left))
    report(args, command, machine, names, result)
    return 0


def report(args, command: str, machine: str, names: list[str], result: dict) -> None:
    rows = figures(result["warm"], result["end"], result["shm"], result["published"], result["answered"],
                   result["runs"])
    layout = "one perception_container" if args.composed else "one process per perception node"
    print(f"\n== soak: scene {args.scene}, {layout}, {args.minutes:g} min after a "
          f"{result['warm_up_s']:.0f} s warm-up, a pick run every {args.pick_every:g} s ==")
    print(table(rows))
    shm, frames = result["shm"], result["node_frames"]
    print(f"\nframes: {result['published']} published in {result['wall']:.0f} s "
          f"({result['published'] / result['wall']:.1f} Hz; camera rate 15); each node's own count since "
          f"its start: {', '.join(f'{n} {c}' for n, c in frames.items()) or 'none received'}")
    for name in names:
        warm, end = result["warm"][name], result["end"][name]
        print(f"memory of {name}: anonymous {warm['anon_mb']:.1f} -> {end['anon_mb']:.1f} MB, shared memory "
              f"{warm['shmem_mb']:.1f} -> {end['shmem_mb']:.1f} MB; RSS at each run's start: "
              f"{', '.join(f'{v:g}' for v in result['trend'][name])}")
    print(f"/dev/shm/fastrtps_* files: on the machine {shm['before']} before the graph started and "
          f"{shm['after_stop']} after it stopped (other users' count too); of the {shm['graph_end']} the graph "
          f"mapped at the end, {shm['graph_left']} were left 1 s after it stopped")
    for run in result["runs"]:
        if run["problems"]:
            print(f"run {run['run']}: {'; '.join(run['problems'])}")
    print(f"CPU over the measured time, in cores: the graph {result['graph_cores']:.2f}, this process "
          f"{result['own_cores']:.2f}, everything else on the machine {result['others_cores']:.2f}")
    load = lambda values: ", ".join(f"{v:.2f}" for v in values)  # noqa: E731
    print(f"{machine}\nload average at the measured start {load(result['load_start'])}, at its end "
          f"{load(result['load_end'])}\ncommand: {command}")
    if not args.results:
        return
    line = {
        "date": datetime.now(timezone.utc).astimezone().isoformat(timespec="seconds"), "command": command,
        "machine": machine, "scene": args.scene, "layout": "container" if args.composed else "separate",
        "minutes": args.minutes, "pick_every_s": args.pick_every, "warm_up_s": round(result["warm_up_s"]),
        "load_start": [round(v, 2) for v in result["load_start"]],
        "load_end": [round(v, 2) for v in result["load_end"]],
        "cpu_cores": {"graph": round(result["graph_cores"], 2), "others": round(result["others_cores"], 2)},
        "frames": {"published": result["published"], "answered": result["answered"]},
        "memory_mb": {n: {"warm": round(result["warm"][n]["rss_mb"], 1), "end": round(result["end"][n]["rss_mb"], 1),
                          "trend": result["trend"][n]} for n in names},
        "fds": {n: [result["warm"][n]["fds"], result["end"][n]["fds"]] for n in names},
        "shm_files": {key: shm[key] for key in ("before", "start", "end", "after_stop", "graph_start", "graph_end",
                                                 "graph_left")},
        "runs": [{key: run[key] for key in ("run", "state", "reset_refusals", "frames", "problems")}
                 | {"picks": [[p["object"], p["mover"], "/".join(p["simulator"])] for p in run["picks"]]}
                 for run in result["runs"]],
        "goals": {figure: met for figure, _, _, met in rows if met is not None},
    }
    with open(args.results, "a") as out:
        out.write(json.dumps(line) + "\n")
    print(f"appended to {args.results}")


if __name__ == "__main__":
    sys.exit(main())
