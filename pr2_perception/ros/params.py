"""ROS parameters: declaration with descriptors, run-time validation, start-up errors."""
from __future__ import annotations

import array
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import yaml
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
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
