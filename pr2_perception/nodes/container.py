"""perception_container: several nodes in one process on one executor.

The Python counterpart of `ros2 component load`: nodes are found by name in
the `pr2_perception.nodes` entry-point group, so a package of one's own can
add nodes to it. Usage:
    perception_container [--nodes filter,cluster,classifier] [--ros-args ...]
"""
from __future__ import annotations

import argparse
import sys
from importlib.metadata import entry_points

import rclpy
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor

GROUP = "pr2_perception.nodes"
DEFAULT_NODES = ("filter", "cluster", "classifier")


def available_nodes() -> dict:
    return {ep.name: ep for ep in entry_points(group=GROUP)}


def load_node_classes(names):
    """The node classes for `names`, or a ValueError listing what can be loaded."""
    available = available_nodes()
    unknown = [name for name in names if name not in available]
    if unknown:
        raise ValueError(
            f"unknown node(s) {', '.join(unknown)}; available: {', '.join(sorted(available))}"
        )
    return [available[name].load() for name in names]


def parse_args(argv):
    ros_args = rclpy.utilities.remove_ros_args(argv)
    parser = argparse.ArgumentParser(prog="perception_container", description=__doc__.split("\n")[0])
    parser.add_argument(
        "--nodes", default=",".join(DEFAULT_NODES),
        help=f"comma-separated nodes to load (default: {','.join(DEFAULT_NODES)}); "
             "see --list",
    )
    parser.add_argument("--list", action="store_true", help="list the loadable nodes and exit")
    return parser.parse_args(ros_args[1:])


def main(argv=None) -> int:
    argv = list(sys.argv if argv is None else argv)
    options = parse_args(argv)
    if options.list:
        for name, ep in sorted(available_nodes().items()):
            print(f"{name}: {ep.value}")
        return 0
    names = [name.strip() for name in options.nodes.split(",") if name.strip()]
    try:
        classes = load_node_classes(names)
    except ValueError as error:
        print(f"perception_container: {error}", file=sys.stderr)
        return 2
    rclpy.init(args=argv)
    executor = MultiThreadedExecutor()
    nodes = []
    try:
        for node_class in classes:
            nodes.append(node_class())
            executor.add_node(nodes[-1])
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        for node in nodes:
            node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
