"""Run every benchmark in turn (`make bench`): the machine first, then each one's own report.

    python bench/run_all.py [--only bench_sim ...] [--timeout 240]

Each benchmark runs as a subprocess of its own, with its output passed
straight through; one that fails or overruns --timeout is reported and the
rest still run (the exit status is then 1). DDS traffic stays on this
machine and off the default domain: a ROS_DOMAIN_ID claimed for this run alone
(isolate_graph) and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST. Benchmarks print numbers;
none of them asserts a time.
"""
from __future__ import annotations

import argparse
import os
import platform
import signal
import subprocess
import sys
import tempfile
import time
from importlib import metadata
from pathlib import Path

import summary
from pr2_perception.machine import cpu_model, memory, usable_cores
from pr2_perception.ros.process import isolate_graph

HERE = Path(__file__).resolve().parent
# In order; each with the arguments that keep `make bench` at a few minutes.
BENCHMARKS = [
    ("bench_core", []),
    ("bench_curves", []),  # cost against objects on the table and against cloud size
    ("bench_sim", []),  # before the latency runs: the renderer is the most sensitive to load
    # The simulator node publishing, as the goals are stated: three processes, the container
    # beside the simulator, and the simulator in the container.
    ("bench_latency", ["--mode", "all"]),
    ("bench_latency", ["--source", "driver"]),  # the same without the simulator's own cost
    ("bench_transport", []),  # the floor under those: one cloud between two processes
]
# Distribution names to try for each library (open3d ships a CPU-only variant).
LIBRARIES = {"numpy": ["numpy"], "open3d": ["open3d", "open3d-cpu"], "mujoco": ["mujoco"],
             "scikit-learn": ["scikit-learn"], "scipy": ["scipy"], "numba": ["numba"]}


def version(names: list[str]) -> str:
    for name in names:
        try:
            return f"{metadata.version(name)}" + ("" if name == names[0] else f" ({name})")
        except metadata.PackageNotFoundError:
            continue
    return "not installed"


def machine_report() -> str:
    usable = usable_cores()
    lines = [
        f"CPU:      {cpu_model()}",
        f"cores:    {os.cpu_count()} ({usable} usable by this process)",
        f"memory:   {memory()}",
        f"load:     {', '.join(f'{v:.2f}' for v in os.getloadavg())} (1, 5, 15 min)",
        f"system:   {platform.platform()}",
        f"Python:   {platform.python_version()} ({sys.executable})",
    ]
    lines += [f"{name + ':':9s} {version(names)}" for name, names in LIBRARIES.items()]
    lines += [f"DDS:      {os.environ.get('RMW_IMPLEMENTATION')}, "
              f"ROS_DOMAIN_ID {os.environ.get('ROS_DOMAIN_ID')}, "
              f"discovery {os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE')}",
              f"MUJOCO_GL: {os.environ.get('MUJOCO_GL')}"]
    return "\n".join(lines)


def run(name: str, args: list[str], timeout: float) -> tuple[int | None, float]:
    """Run bench/<name>.py; (exit code or None after a timeout, wall seconds)."""
    command = [sys.executable, str(HERE / f"{name}.py"), *args]
    start = time.monotonic()
    # A session of its own, so an overrun stops the benchmark's own children too.
    process = subprocess.Popen(command, cwd=HERE.parent, start_new_session=True)
    try:
        code = process.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGINT)
        try:
            process.wait(timeout=15)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()
        code = None
    except KeyboardInterrupt:
        os.killpg(process.pid, signal.SIGINT)
        process.wait()
        raise
    return code, time.monotonic() - start


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="+", choices=sorted({name for name, _ in BENCHMARKS}),
                        help="run only these benchmarks")
    parser.add_argument("--timeout", type=float, default=240.0,
                        help="longest run of one benchmark, s (default: %(default)s)")
    args = parser.parse_args(argv)

    isolate_graph(private=True)
    os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ["PYTHONUNBUFFERED"] = "1"

    rows_file = Path(tempfile.mkdtemp(prefix="bench_")) / "summary.jsonl"
    os.environ[summary.VARIABLE] = str(rows_file)
    load_start = os.getloadavg()
    print("== machine ==")
    machine = machine_report()
    print(machine, flush=True)
    results = []
    for name, extra in BENCHMARKS:
        if args.only and name not in args.only:
            continue
        print(f"\n\n######## {name}.py {' '.join(extra)}\n", flush=True)
        code, wall = run(name, extra, args.timeout)
        results.append((name, code, wall))
        sys.stdout.flush()

    print("\n\n== headline numbers, side by side (one run; machine above) ==")
    print(summary.table(summary.read(rows_file)))
    print("\n" + "\n".join(f"    {line}" for line in machine.splitlines()[:5]))
    print(f"    load now: {', '.join(f'{v:.2f}' for v in os.getloadavg())} (1, 5, 15 min)")
    # One line per run in bench/results/bench_runs.jsonl (bench/results/README.md).
    print(f"    appended to {summary.append_run(summary.read(rows_file), machine, results, load_start)}")
    print("\n== summary ==")
    for name, code, wall in results:
        status = "ok" if code == 0 else (f"overran {args.timeout:g} s, stopped" if code is None
                                         else f"FAILED (exit code {code})")
        print(f"{name:14s} {status}; ran {wall:.0f} s")
    return 0 if all(code == 0 for _, code, _ in results) else 1


if __name__ == "__main__":
    sys.exit(main())
