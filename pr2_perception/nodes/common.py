"""What every node shares: parameters with descriptors, timing reports, main()."""
from __future__ import annotations

import array
import functools
import os
import sys
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import rclpy
import yaml
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from pr2_perception.paths import config_dir

DEFAULTS_FILE = "perception.yaml"
FASTDDS_PROFILE = "fastdds_large_data.xml"
PROFILE_VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")


def configure_process(environ=os.environ) -> list[str]:
    """Process settings for the perception nodes, applied before rclpy and Open3D load;
    each only when the user has not set it. Returns what was set, for the log.

    - The Fast DDS large-data profile (config/fastdds_large_data.xml): a 9 MB
      cloud takes ~20 ms instead of ~50-60 ms between processes.
    - OMP_NUM_THREADS=1 for Open3D, and one BLAS thread: the nodes are a
      pipeline whose stages already run in parallel (one process each, on a
      2-core machine), and OpenMP threads that spin while waiting for a busy
      core made the outlier filter 1.6x slower, not faster, under that load.
    """
    applied = []
    rmw = environ.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    if rmw.startswith("rmw_fastrtps") and not any(environ.get(v) for v in PROFILE_VARIABLES):
        profile = Path(config_dir(), FASTDDS_PROFILE)
        if profile.is_file():
            environ["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(profile)
            applied.append(f"FASTRTPS_DEFAULT_PROFILES_FILE={profile}")
    if "OMP_NUM_THREADS" not in environ:
        environ["OMP_NUM_THREADS"] = "1"
        applied.append("OMP_NUM_THREADS=1")
        # NumPy's OpenBLAS (the RANSAC scoring is a matrix product) has its threads
        # already, and they spin after each call too; limit them at run time.
        try:
            from threadpoolctl import threadpool_limits
        except ImportError:
            pass
        else:
            threadpool_limits(1, user_api="blas")
            applied.append("BLAS threads: 1")
    return applied


@dataclass(frozen=True)
class ParamSpec:
    """One ROS parameter: its meaning and valid range; the default lives in config/*.yaml."""

    name: str
    description: str
    low: float | None = None
    high: float | None = None
    read_only: bool = False

    def descriptor(self, default: Any) -> ParameterDescriptor:
        descriptor = ParameterDescriptor(description=self.description, read_only=self.read_only)
        if self.low is not None and isinstance(default, bool) is False:
            if isinstance(default, int):
                descriptor.integer_range = [IntegerRange(from_value=int(self.low), to_value=int(self.high), step=0)]
            elif isinstance(default, float):
                descriptor.floating_point_range = [
                    FloatingPointRange(from_value=float(self.low), to_value=float(self.high), step=0.0)
                ]
        return descriptor


def file_defaults(node_name: str, file_name: str = DEFAULTS_FILE) -> dict:
    """The `ros__parameters` of `node_name` in config/<file_name> (the shipped defaults)."""
    path = Path(config_dir(), file_name)
    with open(path) as stream:
        document = yaml.safe_load(stream) or {}
    section = document.get(node_name, {}).get("ros__parameters")
    if section is None:
        raise KeyError(f"{path} has no '{node_name}: ros__parameters:' section")
    return section


def declare_parameters(node: Node, specs: Sequence[ParamSpec], defaults: dict) -> None:
    """Declare every spec with its descriptor; values given with --ros-args override `defaults`."""
    for spec in specs:
        if spec.name not in defaults:
            raise KeyError(f"no default for parameter '{spec.name}' of node '{node.get_name()}'")
        node.declare_parameter(spec.name, defaults[spec.name], spec.descriptor(defaults[spec.name]))


def plain_value(value):
    """A parameter value as the core takes it: array parameters set at run time (`ros2 param
    set`) arrive as array.array, which the core's list checks would refuse."""
    return list(value) if isinstance(value, array.array) else value


def parameter_values(node: Node, specs: Sequence[ParamSpec]) -> dict:
    return {spec.name: plain_value(node.get_parameter(spec.name).value) for spec in specs}


def validate_updates_with(node: Node, specs: Sequence[ParamSpec], build: Callable[[dict], Any],
                          apply: Callable[[Any], None]) -> None:
    """Accept a run-time parameter change only if `build` accepts the new values.

    `build` turns a {name: value} dict into the core's validated settings
    (raising ValueError with the reason); `apply` installs them. A rejected
    change is reported to the caller (`ros2 param set` prints the reason) and
    the node keeps its old settings.
    """

    def on_set(parameters) -> SetParametersResult:
        values = parameter_values(node, specs)
        values.update({p.name: plain_value(p.value) for p in parameters if p.name in values})
        try:
            settings = build(values)
        except (ValueError, TypeError) as error:
            return SetParametersResult(successful=False, reason=str(error))
        apply(settings)
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_set)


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


def init_ros(args=None) -> bool:
    """rclpy.init, with a one-line error instead of a traceback for bad --ros-args
    (a params file that is missing or not valid YAML is the usual one)."""
    from rclpy._rclpy_pybind11 import RCLError

    try:
        rclpy.init(args=args)
    except RCLError as error:
        report_bad_ros_args(error)
        return False
    return True


def report_bad_ros_args(error) -> None:
    reason = str(error).split(", at /")[0]  # drop rcl's source locations
    print(f"[ERROR] cannot start: {reason}; check the --ros-args (file path, YAML syntax)",
          file=sys.stderr)


def spin_node(node_factory: Callable[[], Node], args=None) -> int:
    """The body of every node's main(): init, spin until Ctrl-C, shut down.

    Returns 1 (with the reason in one line on stderr) when the node cannot
    start, e.g. a parameter given with --ros-args is out of range.
    """
    configure_process()
    if not init_ros(args):
        return 1
    node = None
    try:
        node = node_factory()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, FileNotFoundError) as error:
        # A configuration mistake (unknown scene, bad parameter -- ParameterError is a
        # ValueError): say it in one line.
        print(f"[ERROR] {error}", file=sys.stderr)
        return 1
    except Exception:
        if rclpy.ok():
            raise
        # Stopped (Ctrl-C, SIGTERM) while the node was being created: a normal stop.
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


class ParameterError(ValueError):
    """A node's start-up parameter values are invalid (the message names which and why)."""


def declare_core_parameters(node: Node, node_name: str):
    """Declare the pipeline parameters of `node_name` (pipeline.py holds their meaning and
    ranges) and return the validated settings built from their current values."""
    from pr2_perception.pipeline import _GROUPS, parameter_specs

    specs = []
    for name, default, description, (low, high) in parameter_specs(node_name):
        spec = ParamSpec(name, description, low, high)
        try:
            node.declare_parameter(name, default, spec.descriptor(default))
        except (InvalidParameterValueException, InvalidParameterTypeException) as error:
            raise ParameterError(f"{node.get_name()}: parameter {name}: {error}") from None
        specs.append(spec)
    group = _GROUPS[node_name]

    def build(values):
        return group.from_dict(values, f"parameters of {node_name}")

    try:
        settings = build(parameter_values(node, specs))
    except ValueError as error:
        raise ParameterError(f"{node.get_name()}: {error}") from None
    return specs, build, settings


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
        logger = self.node.get_logger()
        (logger.error if error else logger.warning)(text)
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
