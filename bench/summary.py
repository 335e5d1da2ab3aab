"""Each benchmark's headline numbers, gathered into `make bench`'s one table.

A benchmark calls :func:`record` for the numbers a reader compares; when
bench/run_all.py runs it, BENCH_SUMMARY names a JSON-lines file they are
appended to, and run_all prints them side by side after the last benchmark.
Run alone, a benchmark records nothing and prints only its own report.
"""
from __future__ import annotations

import json
import os

VARIABLE = "BENCH_SUMMARY"


def record(benchmark: str, measure: str, value: str, *, recognition: str = "") -> None:
    """One table row: what was measured, its value (with units, as it should read) and,
    for a speed figure, the recognition that went with it."""
    path = os.environ.get(VARIABLE)
    if not path:
        return
    row = {"benchmark": benchmark, "measure": measure, "value": value, "recognition": recognition}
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
    lines = ["| benchmark | measure | value | recognition |", "|---|---|---|---|"]
    lines += [f"| {r['benchmark']} | {r['measure']} | {r['value']} | {r['recognition']} |"
              for r in rows]
    return "\n".join(lines)
