"""What a node tells its user about each frame: stage times, throttled warnings, the node's
status on /diagnostics, and the safety net that keeps an unexpected exception from killing
the node."""
from __future__ import annotations

import functools
import threading
import time
import traceback
from typing import Callable

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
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

    Every call, logged or not, also goes to ``report`` (a NodeDiagnostics' ``problem``), so
    the node's /diagnostics status names the problem for as long as it lasts.
    """

    def __init__(self, node: Node, period_s: float = 5.0, report: Callable | None = None):
        self.node, self.period_s, self.report = node, period_s, report
        self.last: dict[str, float] = {}
        self.suppressed: dict[str, int] = {}

    def reset(self, key: str) -> None:
        """Forget `key`, so its next warning (a new problem of that kind) is logged at once."""
        self.last.pop(key, None)
        self.suppressed.pop(key, None)

    def __call__(self, key: str, text: str, *, error: bool = False, dropped: bool = False) -> bool:
        """Log `text` unless `key` was logged within the period; True when logged.

        ``dropped``: the problem cost a message (counted on /diagnostics)."""
        if self.report is not None:
            self.report(key, text, error=error, dropped=dropped)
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
                          error=True, dropped=True)
                self.get_logger().debug(traceback.format_exc())
                return None

        return wrapper

    return decorate


# diagnostic_updater's conventions, so the standard monitors (diagnostic_aggregator,
# rqt_robot_monitor, `ros2 topic echo /diagnostics`) understand us: the absolute topic
# /diagnostics (one topic for every node of every robot: it is NOT put under the node's
# namespace; the status name carries the namespace instead), about once a second, one
# DiagnosticStatus per task named "<node>: <task>", hardware_id "none" for pure software.
DIAGNOSTICS_TOPIC = "/diagnostics"
OK, WARN, ERROR, STALE = (DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR,
                          DiagnosticStatus.STALE)
# Worst first when several apply: STALE ("no news") ranks below a WARN or ERROR that says why.
SEVERITY = {OK: 0, STALE: 1, WARN: 2, ERROR: 3}


class NodeDiagnostics:
    """A node's status on /diagnostics, published every ``period_s``.

    The node reports each finished frame (:meth:`frame`, with its StageClock) and each
    problem (:meth:`problem`, which a ThrottledWarning built with ``report=`` calls for
    every warning). The level is the worst of:

    - ERROR while an error was reported within ``hold_s`` (or ``state`` says so),
    - WARN while a warning was, with that warning as the message,
    - STALE when no frame came for ``stale_after_s`` (no input: nothing upstream runs),
    - else OK with the frame rate.

    Values: frame rate over the period, the mean time of each stage per frame (ms),
    frames, dropped messages and warnings since the start. ``state()`` (optional) returns
    ``(level, message)`` (or None) and ``values()`` extra ``(key, value)`` pairs of the
    node's own. Frames and problems may be reported from any thread.
    """

    def __init__(self, node: Node, task: str, *, input_topic: str, hardware_id: str = "none",
                 period_s: float = 1.0, hold_s: float = 5.0, stale_after_s: float = 5.0,
                 state: Callable | None = None, values: Callable | None = None):
        # The fully qualified name, not diagnostic_updater's bare node name: two robots'
        # filter_node would otherwise be one line in a monitor (same at the root namespace).
        self.name = f"{node.get_fully_qualified_name().lstrip('/')}: {task}"
        self.hardware_id = hardware_id
        self.input_topic = node.resolve_topic_name(input_topic)
        self.hold_s, self.stale_after_s = hold_s, stale_after_s
        self.state, self.values = state, values
        self._lock = threading.Lock()
        self.started = self.period_start = time.monotonic()
        self.last_frame: float | None = None
        self.frames = self.dropped = self.warnings = 0   # since the start
        self.period_frames = 0
        self.period_ms: dict[str, float] = {}
        self.last_problem: dict[int, tuple[float, str]] = {}  # level -> (when, text)
        self.clock = node.get_clock()
        self.publisher = node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 1)
        self.timer = node.create_timer(period_s, self.publish)

    def frame(self, clock: StageClock | None = None) -> None:
        """One input message handled (its stage times from ``clock``)."""
        with self._lock:
            self.last_frame = time.monotonic()
            self.frames += 1
            self.period_frames += 1
            if clock is not None:
                for name, ms in clock.stages.items():
                    self.period_ms[name] = self.period_ms.get(name, 0.0) + ms
                self.period_ms["total"] = self.period_ms.get("total", 0.0) + clock.total_ms()

    def problem(self, key: str, text: str, *, error: bool = False, dropped: bool = False) -> None:
        """A warning (or an error) the status shows for ``hold_s``; ``key`` is the warning's."""
        with self._lock:
            self.last_problem[ERROR if error else WARN] = (time.monotonic(), text)
            self.warnings += 1
            self.dropped += int(dropped)

    def status(self, reset: bool = False) -> DiagnosticStatus:
        """The status now; ``reset`` starts a new rate period (what publishing does)."""
        now = time.monotonic()
        with self._lock:
            elapsed = max(now - self.period_start, 1e-9)
            rate = self.period_frames / elapsed
            stage_ms = {name: ms / self.period_frames for name, ms in self.period_ms.items()} \
                if self.period_frames else {}
            problems = {level: text for level, (when, text) in self.last_problem.items()
                        if now - when <= self.hold_s}
            last_frame, counts = self.last_frame, (self.frames, self.dropped, self.warnings)
            if reset:
                self.period_start, self.period_frames, self.period_ms = now, 0, {}
        # In order of precedence at equal level (max keeps the first): the problems, the node's
        # own state, no input, the rate.
        candidates = [(level, text) for level, text in problems.items()]
        if self.state is not None and (own := self.state()) is not None:
            candidates.append(own)
        if last_frame is None:
            candidates.append((STALE, f"no message on {self.input_topic} yet"))
        elif now - last_frame > self.stale_after_s:
            candidates.append((STALE, f"no message on {self.input_topic} for {now - last_frame:.0f} s"))
        candidates.append((OK, f"{rate:.1f} frames/s"))
        level, message = max(candidates, key=lambda c: SEVERITY[c[0]])
        values = [("frame rate (Hz)", f"{rate:.2f}"), ("frames", str(counts[0])),
                  ("dropped messages", str(counts[1])), ("warnings", str(counts[2])),
                  ("input", self.input_topic)]
        values += [(f"{name} (ms)", f"{ms:.1f}") for name, ms in stage_ms.items()]
        if self.values is not None:
            values += [(key, str(value)) for key, value in self.values()]
        return DiagnosticStatus(level=level, name=self.name, message=message,
                                hardware_id=self.hardware_id,
                                values=[KeyValue(key=k, value=v) for k, v in values])

    def publish(self) -> None:
        array = DiagnosticArray(status=[self.status(reset=True)])
        array.header.stamp = self.clock.now().to_msg()
        self.publisher.publish(array)
