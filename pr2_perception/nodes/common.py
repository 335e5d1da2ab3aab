"""What every node shares: parameters with descriptors, timing reports, main()."""
from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import rclpy
import yaml
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from pr2_perception.paths import config_dir

DEFAULTS_FILE = "perception.yaml"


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


def parameter_values(node: Node, specs: Sequence[ParamSpec]) -> dict:
    return {spec.name: node.get_parameter(spec.name).value for spec in specs}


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
        values.update({p.name: p.value for p in parameters if p.name in values})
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


def spin_node(node_factory: Callable[[], Node], args=None) -> int:
    """The body of every node's main(): init, spin until Ctrl-C, shut down."""
    rclpy.init(args=args)
    node = None
    try:
        node = node_factory()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, FileNotFoundError) as error:
        # A configuration mistake (unknown scene, bad parameter): say it in one line.
        print(f"[ERROR] {error}", file=sys.stderr)
        return 1
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


def declare_core_parameters(node: Node, node_name: str):
    """Declare the pipeline parameters of `node_name` (pipeline.py holds their meaning and
    ranges) and return the validated settings built from their current values."""
    from pr2_perception.pipeline import _GROUPS, parameter_specs

    specs = []
    for name, default, description, (low, high) in parameter_specs(node_name):
        spec = ParamSpec(name, description, low, high)
        node.declare_parameter(name, default, spec.descriptor(default))
        specs.append(spec)
    group = _GROUPS[node_name]

    def build(values):
        return group.from_dict(values, f"parameters of {node_name}")

    return specs, build, build(parameter_values(node, specs))


class ThrottledWarning:
    """One clear warning per problem per `period_s`, so bad input cannot flood the log."""

    def __init__(self, node: Node, period_s: float = 5.0):
        self.node, self.period_s = node, period_s
        self.last: dict[str, float] = {}

    def __call__(self, key: str, text: str) -> None:
        now = time.monotonic()
        if now - self.last.get(key, -1e9) >= self.period_s:
            self.last[key] = now
            self.node.get_logger().warning(text)
