"""Each benchmark's headline numbers, gathered into `make bench`'s one table.

A benchmark calls :func:`record` for the numbers a reader compares; when
bench/run_all.py runs it, BENCH_SUMMARY names a JSON-lines file they are
appended to, and run_all prints them side by side after the last benchmark.
Run alone, a benchmark records nothing and prints only its own report.
"""
from __future__ import annotations

import csv
import datetime
import json
import os
import sys
from pathlib import Path

VARIABLE = "BENCH_SUMMARY"
RESULTS = Path(__file__).resolve().parent / "results"


def record(benchmark: str, measure: str, value: str, *, recognition: str = "", goal: str = "",
           met: bool | None = None) -> None:
    """One table row: what was measured, its value (with units, as it should read), for a
    speed figure the recognition that went with it, and the goal it is judged against
    (``met``: whether it was met) when there is one."""
    path = os.environ.get(VARIABLE)
    if not path:
        return
    row = {"benchmark": benchmark, "measure": measure, "value": value, "recognition": recognition,
           "goal": goal, "met": None if met is None else bool(met)}  # bool(): NumPy's too
    with open(path, "a") as out:
        out.write(json.dumps(row) + "\n")


def read(path) -> list[dict]:
    try:
        with open(path) as rows:
            return [json.loads(line) for line in rows if line.strip()]
    except FileNotFoundError:
        return []


def table(rows: list[dict]) -> str:
    """The rows as a Markdown table (what the README's speed table is pasted from)."""
    lines = ["| benchmark | measure | value | recognition | goal |", "|---|---|---|---|---|"]
    lines += [f"| {r['benchmark']} | {r['measure']} | {r['value']} | {r['recognition']} | "
              f"{goal_cell(r.get('goal', ''), r.get('met'))} |" for r in rows]
    return "\n".join(lines)


def goal_cell(goal: str, met: bool | None) -> str:
    if not goal:
        return ""
    return f"{goal}: {'met' if met else 'missed'}"


def append_row(name: str, row: dict) -> Path:
    """Append ``row`` to bench/results/<name> (CSV, its columns in the file's header order;
    missing ones empty) and return the file's path."""
    path = RESULTS / name
    with open(path, newline="") as existing:
        columns = next(csv.reader(existing))
    unknown = set(row) - set(columns)
    if unknown:
        raise ValueError(f"{path} has no column(s) {sorted(unknown)}; its columns: {columns}")
    with open(path, "a", newline="") as out:
        csv.DictWriter(out, columns).writerow(row)
    return path


def next_run(name: str, series: str) -> int:
    """The next run number of ``series`` in bench/results/<name>."""
    with open(RESULTS / name, newline="") as rows:
        runs = [int(r["run"]) for r in csv.DictReader(rows) if r["series"] == series and r["run"]]
    return max(runs, default=0) + 1


def append_run(rows: list[dict], machine: str, results: list[tuple], load_start,
               name: str = "bench_runs.jsonl") -> Path:
    """Append one JSON line for a whole `make bench` run to bench/results/<name>: when, the
    command, the machine report, the load at its start and end, each benchmark's exit code
    and wall time, the headline rows and, per judged row, whether it met its goal."""
    path = RESULTS / name
    line = {
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "command": "python bench/run_all.py " + " ".join(sys.argv[1:]),
        "machine": machine.splitlines(), "load_start": [round(v, 2) for v in load_start],
        "load_end": [round(v, 2) for v in os.getloadavg()],
        "benchmarks": [{"name": n, "exit_code": code, "seconds": round(wall, 1)} for n, code, wall in results],
        "rows": rows,
        "goals": {f"{r['benchmark']}: {r['measure']}": r["met"] for r in rows if r.get("goal")},
    }
    with open(path, "a") as out:
        out.write(json.dumps(line) + "\n")
    return path
