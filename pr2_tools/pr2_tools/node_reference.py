"""docs/nodes.md, the nodes-and-parameters reference, written from the nodes themselves.

    python -m pr2_tools.node_reference           # rewrite docs/nodes.md
    python -m pr2_tools.node_reference --check   # exit 1 if docs/nodes.md is out of date

Each node is constructed, with its default parameters, on a private DDS domain; what it
declared (parameters with their descriptors, publishers and subscriptions with their
QoS, services and clients) is read back from the live node and written as tables. So
the page cannot drift from the code: a test regenerates it and compares.
"""
from __future__ import annotations

import argparse
import importlib
import inspect
import sys
from pathlib import Path

from pr2_perception.paths import CHECKOUT

PAGE = CHECKOUT / "docs" / "nodes.md"

# (package, executable, "module:Class"), in the order data flows through the graph.
NODES = [
    ("pr2_sim", "tabletop_sim", "pr2_sim.sim_node:TabletopSimNode"),
    ("pr2_perception", "filter_node", "pr2_perception.nodes.filter_node:FilterNode"),
    ("pr2_perception", "cluster_node", "pr2_perception.nodes.cluster_node:ClusterNode"),
    ("pr2_perception", "classifier_node", "pr2_perception.nodes.classifier_node:ClassifierNode"),
    ("pr2_pick_place", "collision_map_node", "pr2_pick_place.nodes.collision_map_node:CollisionMapNode"),
    ("pr2_pick_place", "mover_node", "pr2_pick_place.nodes.mover_node:MoverNode"),
    ("pr2_tools", "viewer", "pr2_tools.viewer:ViewerNode"),
    ("pr2_tools", "foxglove_bridge", "pr2_tools.foxglove_bridge:FoxgloveBridge"),
]
# Every rclpy node has these; they are ROS's, not ours.
STANDARD_TOPICS = {"/rosout", "/parameter_events"}
STANDARD_SERVICE_SUFFIXES = ("/describe_parameters", "/get_parameter_types", "/get_parameters",
                             "/list_parameters", "/set_parameters", "/set_parameters_atomically",
                             "/get_type_description")
STANDARD_PARAMETERS = {"use_sim_time", "start_type_description_service"}
# Instead of the servers' fixed ports, any free one; the page shows the declared default.
OVERRIDES = {"viewer": {"port": 0}, "foxglove_bridge": {"port": 0}}


def declared_default(module, name: str):
    """The default of parameter ``name`` in a Param list of ``module``."""
    from pr2_perception.ros.params import Param

    for value in vars(module).values():
        if isinstance(value, list):
            for spec in value:
                if isinstance(spec, Param) and spec.name == name:
                    return spec.default
    raise LookupError(f"no Param {name!r} in {module.__name__}")


def type_name(kind) -> str:
    """`sensor_msgs/msg/PointCloud2` from the Python class rclpy holds."""
    package, category = kind.__module__.split(".")[:2]
    return f"{package}/{category}/{kind.__name__}"


def qos_text(profile) -> str:
    reliability = profile.reliability.name.lower().replace("_", " ")
    durability = "latched" if profile.durability.name == "TRANSIENT_LOCAL" else ""
    depth = f"depth {profile.depth}" if profile.history.name == "KEEP_LAST" else "keep all"
    return ", ".join(part for part in (reliability, durability, depth) if part)


def cell(text) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def value_text(value) -> str:
    if isinstance(value, str):
        return f"`{value}`" if value else "''"
    if hasattr(value, "tolist"):
        value = value.tolist()
    if isinstance(value, (list, tuple)):
        return "`[" + ", ".join(str(v) for v in value) + "]`"
    return f"`{str(value).lower() if isinstance(value, bool) else value}`"


def parameter_rows(node, overridden=()) -> list[str]:
    from rclpy.exceptions import ParameterUninitializedException
    from rclpy.parameter import Parameter

    rows = []
    for name in sorted(set(node._parameters) - STANDARD_PARAMETERS):
        descriptor = node.describe_parameter(name)
        kind = Parameter.Type(descriptor.type).name.lower().replace("_array", "[]")
        try:
            value = (declared_default(sys.modules[type(node).__module__], name) if name in overridden
                     else node.get_parameter(name).value)
            default = value_text(value)
        except ParameterUninitializedException:  # a list no params file has given yet
            default = "unset"
        limits = ""
        if descriptor.integer_range:
            limits = f"{descriptor.integer_range[0].from_value} to {descriptor.integer_range[0].to_value}"
        elif descriptor.floating_point_range:
            span = descriptor.floating_point_range[0]
            limits = f"{span.from_value:g} to {span.to_value:g}"
        elif descriptor.additional_constraints:
            limits = descriptor.additional_constraints
        if descriptor.read_only:
            limits = ", ".join(part for part in (limits, "read-only") if part)
        rows.append(f"| `{name}` | {kind} | {default} | {cell(limits)} | "
                    f"{cell(descriptor.description)} |")
    return rows


def endpoint_rows(node) -> dict[str, list[str]]:
    def topic_rows(endpoints):
        return sorted(f"| `{e.topic_name}` | `{type_name(e.msg_type)}` | {qos_text(e.qos_profile)} |"
                      for e in endpoints if e.topic_name not in STANDARD_TOPICS)

    def service_rows(endpoints):
        names = {e: node.resolve_service_name(e.srv_name) for e in list(endpoints)}
        return sorted(f"| `{names[e]}` | `{type_name(e.srv_type)}` |" for e in names
                      if not names[e].endswith(STANDARD_SERVICE_SUFFIXES))

    return {"Subscribes": topic_rows(node.subscriptions), "Publishes": topic_rows(node.publishers),
            "Serves": service_rows(node.services), "Calls": service_rows(node.clients)}


def summary(cls) -> str:
    """The first paragraph of the node module's docstring."""
    text = inspect.getdoc(sys.modules[cls.__module__]) or ""
    return text.split("\n\n")[0].replace("\n", " ")


def node_section(package: str, executable: str, target: str, context) -> list[str]:
    from rclpy.parameter import Parameter

    module, _, class_name = target.partition(":")
    cls = getattr(importlib.import_module(module), class_name)
    overrides = [Parameter(k, value=v) for k, v in OVERRIDES.get(executable, {}).items()]
    node = cls(context=context, parameter_overrides=overrides)
    try:
        lines = [f"## {node.get_name()}", "", summary(cls), "",
                 f"`ros2 run {package} {executable}` (package `{package}`, class `{target}`)", ""]
        for heading, rows in endpoint_rows(node).items():
            if rows:
                service = heading in ("Serves", "Calls")
                lines += [f"**{heading}**", "", "| service | type |" if service else "| topic | type | QoS |",
                          "|---|---|" if service else "|---|---|---|", *rows, ""]
        rows = parameter_rows(node, OVERRIDES.get(executable, {}))
        if rows:
            lines += ["**Parameters**", "", "| name | type | default | range | meaning |",
                      "|---|---|---|---|---|", *rows, ""]
        return lines
    finally:
        close = getattr(node, "close", None)
        if callable(close):
            close()
        node.destroy_node()


def render() -> str:
    import rclpy

    from pr2_perception.ros.process import isolate_graph

    isolate_graph()
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        lines = ["# Nodes and parameters", "",
                 "Generated from the nodes themselves by `python -m pr2_tools.node_reference`: "
                 "do not edit by hand. Topic and service names are shown as they resolve at "
                 "the root namespace; all are relative, so `ns:=` or `-r __ns:=` moves them. "
                 "Every node also has ROS's standard parameter services, `/rosout` and "
                 "`/parameter_events`, and publishes its status on `/diagnostics`.", ""]
        lines += [f"- [{executable}](#{executable})" for _, executable, _ in NODES] + [""]
        for package, executable, target in NODES:
            lines += node_section(package, executable, target, context)
        return "\n".join(lines).rstrip() + "\n"
    finally:
        rclpy.shutdown(context=context)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true", help="exit 1 if the page is out of date")
    parser.add_argument("--output", type=Path, default=PAGE)
    args = parser.parse_args(argv)
    text = render()
    if args.check:
        current = args.output.read_text() if args.output.exists() else ""
        if current != text:
            print(f"{args.output} is out of date: run  python -m pr2_tools.node_reference", file=sys.stderr)
            return 1
        return 0
    from pr2_perception.atomic import write_text_atomic

    write_text_atomic(args.output, text)
    print(args.output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
