"""ROS parameters, declared one way by every node.

A node lists its parameters as :class:`Param` specs -- name, default, description,
range, read-only -- so each default is written once, in code, next to its meaning.
:func:`declare_all` declares them with descriptors (what ``ros2 param describe``
shows) and turns a bad start-up value into one :class:`ParameterError` line;
:func:`on_set` validates run-time changes (``ros2 param set``) the same way.
The perception nodes' specs come from the pipeline's settings classes
(:func:`core_parameters`), whose fields hold those defaults.
"""
from __future__ import annotations

import array
from dataclasses import dataclass
from typing import Any, Callable, Sequence

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterUninitializedException)
from rclpy.node import Node
from rclpy.parameter import Parameter

_ARRAYS = {Parameter.Type.STRING_ARRAY: "strings", Parameter.Type.DOUBLE_ARRAY: "numbers with a decimal point",
           Parameter.Type.INTEGER_ARRAY: "integers", Parameter.Type.BOOL_ARRAY: "true/false values"}
_NUMBER_ARRAYS = (Parameter.Type.DOUBLE_ARRAY, Parameter.Type.INTEGER_ARRAY)


class ParameterError(ValueError):
    """A node's start-up parameter values are invalid (the message names which and why)."""


@dataclass(frozen=True)
class Param:
    """One ROS parameter of a node.

    ``low``/``high`` bound a number, or each element of a number list. An array
    that is empty unless a params file gives it (a pick list, the dropboxes, extra
    folders) has ``default=[]`` and its ``type``, since an empty list alone does not
    say what it holds: rclpy would type it as a byte array.
    """

    name: str
    default: Any
    description: str
    low: float | None = None
    high: float | None = None
    read_only: bool = False
    type: Parameter.Type | None = None

    def __post_init__(self):
        if self.type is None:
            if self.unset:
                raise TypeError(f"parameter {self.name}: an empty default needs its type")
            object.__setattr__(self, "type", Parameter.Type.from_parameter_value(self.default))
        if (self.low is None) != (self.high is None):
            raise TypeError(f"parameter {self.name}: give both ends of the range or neither")

    @property
    def unset(self) -> bool:
        """Declared without a value: an empty array until one is given."""
        return isinstance(self.default, (list, tuple)) and not self.default

    def descriptor(self) -> ParameterDescriptor:
        descriptor = ParameterDescriptor(description=self.description, read_only=self.read_only)
        if self.low is None:
            return descriptor
        if self.type == Parameter.Type.INTEGER:
            descriptor.integer_range = [IntegerRange(from_value=int(self.low), to_value=int(self.high), step=0)]
        elif self.type == Parameter.Type.DOUBLE:
            descriptor.floating_point_range = [
                FloatingPointRange(from_value=float(self.low), to_value=float(self.high), step=0.0)]
        else:  # ROS ranges apply to single numbers only; Param.check does the elements
            descriptor.additional_constraints = f"each element from {self.low} to {self.high}"
        return descriptor

    def refusal(self, value) -> str:
        return f"parameter {self.name} = {value!r} is not allowed: it must be {self.allowed()}"

    def check(self, value) -> None:
        """ValueError unless each element of a number list is within the range (ROS checks
        single numbers against the descriptor, but not the elements of arrays)."""
        if self.low is not None and self.type in _NUMBER_ARRAYS and not all(
                self.low <= element <= self.high for element in value):
            raise ValueError(self.refusal(list(value)))

    def allowed(self) -> str:
        """What a value must be, in words, for error messages."""
        bounds = "" if self.low is None else f" from {self.low} to {self.high}"
        if self.type == Parameter.Type.BOOL:
            return "true or false"
        if self.type == Parameter.Type.INTEGER:
            return f"an integer{bounds}"
        if self.type == Parameter.Type.DOUBLE:
            return f"a number with a decimal point{bounds}"
        if self.type == Parameter.Type.STRING:
            return "a string"
        return f"a list of {_ARRAYS[self.type]}" + (f", each{bounds}" if bounds else "")


def plain_value(value):
    """A parameter value as the core takes it: array parameters set at run time (`ros2 param
    set`) arrive as array.array, which the core's list checks would refuse."""
    return list(value) if isinstance(value, array.array) else value


def parameter_values(node: Node, specs: Sequence[Param]) -> dict:
    """``{name: value}`` of every spec; an array not given is ``[]``."""
    values = {}
    for spec in specs:
        try:
            values[spec.name] = plain_value(node.get_parameter(spec.name).value)
        except ParameterUninitializedException:
            values[spec.name] = []
    return values


def declare_all(node: Node, specs: Sequence[Param], build: Callable[[dict], Any] = dict):
    """Declare every spec with its descriptor and return ``build(values)``.

    Values given with --ros-args (``-p``, ``--params-file``) override the defaults.
    ``build`` turns the values into the node's validated settings, raising
    ValueError with the reason. Any bad value raises one ParameterError naming the
    parameter, the value and what is allowed (or, for a combination, the reason).
    """
    for spec in specs:
        try:
            node.declare_parameter(spec.name, spec.type if spec.unset else spec.default, spec.descriptor())
        except (InvalidParameterValueException, InvalidParameterTypeException):
            # rclpy's exception does not carry the refused value: declare the name again
            # without constraints, which reads what was given (the node is not used further).
            given = node.declare_parameter(spec.name, None, ParameterDescriptor(dynamic_typing=True)).value
            raise ParameterError(f"{node.get_name()}: {spec.refusal(given)}") from None
    warn_unknown(node)
    values = parameter_values(node, specs)
    try:
        for spec in specs:
            spec.check(values[spec.name])
        return build(values)
    except ValueError as error:
        raise ParameterError(f"{node.get_name()}: {error}") from None


def warn_unknown(node: Node) -> None:
    """One warning listing the values given for this node (params files, -p) that it does not
    declare: rclpy ignores them silently, so a typo would otherwise leave a default in force."""
    # rclpy keeps every override meant for this node; it offers no public accessor.
    unknown = sorted(set(node._parameter_overrides) - set(node._parameters))
    if unknown:
        node.get_logger().warning(
            f"ignoring unknown parameter(s) {', '.join(unknown)}: {node.get_name()} has no such "
            f"parameter (a typo in a params file or -p?); `ros2 param list` shows its parameters")


def on_set(node: Node, specs: Sequence[Param], build: Callable[[dict], Any],
           apply: Callable[[Any], None]) -> None:
    """Accept a run-time parameter change only if `build` accepts the new values.

    rclpy has already checked each value's type, range and read-only flag against its
    descriptor; the elements of number lists are checked here. `build` turns the full
    {name: value} dict into the node's settings (raising ValueError with the reason);
    `apply` installs them, and may still refuse with a ValueError before it changes
    anything (a check only the running node can make). A rejected change is reported
    to the caller (`ros2 param set` prints the reason) and the node keeps its old
    settings.
    """
    by_name = {spec.name: spec for spec in specs}

    def callback(parameters) -> SetParametersResult:
        values = parameter_values(node, specs)
        changed = {p.name: plain_value(p.value) for p in parameters if p.name in by_name}
        values.update(changed)
        try:
            for name, value in changed.items():
                by_name[name].check(value)
            apply(build(values))
        except (ValueError, TypeError) as error:
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(callback)


def core_parameters(node_name: str) -> tuple[list[Param], Callable[[dict], Any]]:
    """The specs of a perception node's pipeline parameters, and the `build` that turns
    their values into the pipeline's validated settings (FilterParams, ...).

    Defaults, meanings and ranges are the fields of those settings classes in pipeline.py.
    """
    # Imported here: the simulator uses this module, and should not load the pipeline.
    from pr2_perception.pipeline import parameter_group, parameter_specs

    specs = [Param(name, default, description, low, high)
             for name, default, description, (low, high) in parameter_specs(node_name)]
    group = parameter_group(node_name)

    def build(values: dict):
        return group.from_dict(values, f"parameters of {node_name}")

    return specs, build


def declare_pipeline_parameters(node: Node, group: str, apply: Callable[[Any], None], *,
                                own: Sequence[Param] = (),
                                settings: Callable[[Any, dict], Any] | None = None):
    """Declare a perception node's pipeline parameters (``core_parameters(group)``) and its
    ``own`` ones, keep them live, and return the node's first settings.

    The settings are the pipeline's validated group (FilterParams, ...), or, with
    ``settings``, ``settings(core, values)``: the group and every value, own ones included.
    ``apply`` receives new settings on each accepted ``ros2 param set`` (see :func:`on_set`).
    ``group`` is the node's default name, which stays its parameters' group when the node
    is renamed (``__node:=``).
    """
    core_specs, core_build = core_parameters(group)
    core_names = {spec.name for spec in core_specs}

    def build(values: dict):
        core = core_build({k: v for k, v in values.items() if k in core_names})
        return core if settings is None else settings(core, values)

    specs = core_specs + list(own)
    first = declare_all(node, specs, build)
    on_set(node, specs, build, apply)
    return first

