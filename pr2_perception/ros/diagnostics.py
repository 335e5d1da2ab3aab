"""What a node tells its user about each frame: stage times, throttled warnings, and the
safety net that keeps an unexpected exception from killing the node."""
from __future__ import annotations

import functools
import time
import traceback

from rclpy.node import Node

class StageClock:
    """Times named stages of one frame: `with clock('voxel'): ...`."""

    def __init__(self):
        self.start = time.perf_counter()
        self.stages: dict[str, float] = {}

    def __call__(self, stage: str):
        return _Stage(self, stage)

    def add(self, stage_times: dict[str, float]) -> None:
        """Merge stage times (ms) measured by the core."""
        for name, ms in stage_times.items():
            self.stages[name] = self.stages.get(name, 0.0) + ms

    def total_ms(self) -> float:
        return (time.perf_counter() - self.start) * 1000.0

    def message(self, header, node_name: str, input_points: int, output_points: int):
        from pr2_perception_interfaces.msg import StageTimes

        return StageTimes(
            header=header,
            node=node_name,
            stages=list(self.stages),
            milliseconds=[float(v) for v in self.stages.values()],
            total_milliseconds=self.total_ms(),
            input_points=int(input_points),
            output_points=int(output_points),
        )

    def summary(self) -> str:
        parts = ", ".join(f"{name} {ms:.1f}" for name, ms in self.stages.items())
        return f"{self.total_ms():.1f} ms ({parts})"


class _Stage:
    def __init__(self, clock: StageClock, name: str):
        self.clock, self.name = clock, name

    def __enter__(self):
        self.t0 = time.perf_counter()

    def __exit__(self, *exc):
        elapsed = (time.perf_counter() - self.t0) * 1000.0
        self.clock.stages[self.name] = self.clock.stages.get(self.name, 0.0) + elapsed
        return False


class ThrottledWarning:
    """One clear warning per problem per `period_s`, so bad input cannot flood the log.

    A repeat within the period is counted, and the next warning of that
    problem says how many were suppressed.
    """

    def __init__(self, node: Node, period_s: float = 5.0):
        self.node, self.period_s = node, period_s
        self.last: dict[str, float] = {}
        self.suppressed: dict[str, int] = {}

    def reset(self, key: str) -> None:
        """Forget `key`, so its next warning (a new problem of that kind) is logged at once."""
        self.last.pop(key, None)
        self.suppressed.pop(key, None)

    def __call__(self, key: str, text: str, *, error: bool = False) -> bool:
        """Log `text` unless `key` was logged within the period; True when logged."""
        now = time.monotonic()
        if now - self.last.get(key, -1e9) < self.period_s:
            self.suppressed[key] = self.suppressed.get(key, 0) + 1
            return False
        self.last[key] = now
        repeats = self.suppressed.pop(key, 0)
        if repeats:
            text += f" ({repeats} more since the last such message)"
        # rclpy ties a severity to each logging call site and raises ValueError when one site
        # logs at another severity (it would take the node down from inside the safety net):
        # hence one call per severity.
        if error:
            self.node.get_logger().error(text)
        else:
            self.node.get_logger().warning(text)
        return True


def guarded(topic: str):
    """Decorate a node's callback so that no exception escapes it into the executor.

    An exception raised from a callback stops `rclpy.spin` and so kills the
    node (and, in a container, every node). Expected bad input is handled in
    the callbacks themselves with a specific warning; this is the net for
    the unexpected: a throttled error naming the exception, the traceback at
    debug level, and the node goes on with the next message. The node needs
    a `warn` (ThrottledWarning).
    """

    def decorate(callback):
        @functools.wraps(callback)
        def wrapper(self, msg):
            try:
                return callback(self, msg)
            except Exception as error:  # noqa: BLE001 -- see the docstring
                self.warn(f"exception:{type(error).__name__}",
                          f"dropped a message on {topic}: {type(error).__name__}: {error}",
                          error=True)
                self.get_logger().debug(traceback.format_exc())
                return None

        return wrapper

    return decorate
