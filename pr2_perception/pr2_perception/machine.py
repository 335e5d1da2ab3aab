"""What machine a number was measured on: printed with every benchmark and the demo."""
from __future__ import annotations

import os
import platform


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as cpuinfo:
            for line in cpuinfo:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def memory() -> str:
    try:
        with open("/proc/meminfo") as meminfo:
            values = dict(line.split(":", 1) for line in meminfo)
        total, available = (int(values[k].split()[0]) / 2**20 for k in ("MemTotal", "MemAvailable"))
        return f"{total:.1f} GiB total, {available:.1f} GiB available"
    except (OSError, KeyError, ValueError):
        return "unknown"


def usable_cores() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()


def describe() -> str:
    """One line: CPU, cores, load (a busy machine explains slow numbers), Python."""
    load = ", ".join(f"{v:.2f}" for v in os.getloadavg())
    return (f"CPU: {cpu_model()}; cores available: {usable_cores()}; load average: {load}; "
            f"Python {platform.python_version()}")
