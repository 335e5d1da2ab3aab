"""perception_container: several nodes in one process on one executor.

The Python counterpart of `ros2 component load`: nodes are found by name in
the `pr2_perception.nodes` entry-point group, so a package of one's own can
add nodes to it. Usage:
    perception_container [--nodes filter,cluster,classifier] [--executor pipeline]
                         [--intra-process on|off] [--ros-args ...]

Messages between the composed nodes are handed over as objects, without serialising
or DDS (ros/intra_process.py: rclcpp's intra-process communication for rclpy); the
filter's objects and the clusters go with their clouds already decoded, and so does the
camera's cloud when the simulator is composed too (`--nodes sim,filter,...`). Subscribers
in other processes still get every message through DDS. `--intra-process off` sends
everything through DDS, as between processes (for comparison).

Executors: Python callbacks hold the GIL, so threads cannot run two nodes'
work at once. `pipeline` (the default) runs callbacks one at a time in one
thread, always the most downstream node's first (classifier, then cluster,
then filter): a frame is finished before the next one is started, so when
the process cannot keep up, frames are dropped at the input, not after the
filter has spent its work on them. Nodes beside that chain (the collision map,
which takes the filter's outputs but feeds no stage) come after the cluster and
classifier and before the filter, whatever the --nodes order (see
:func:`spin_order`). `single` is rclpy's
SingleThreadedExecutor, whose order among nodes is arbitrary: at 15 Hz it drops
about half the frames between filter and cluster. `multi` is rclpy's
MultiThreadedExecutor, slower here as its threads contend for the GIL.
`bench/bench_latency.py --executor` measures each. rclpy's experimental
EventsExecutor is not offered: in this Jazzy wheel it keeps a core busy while
idle and ignores SIGTERM.
"""
from __future__ import annotations

import argparse
import sys
from importlib.metadata import entry_points

import rclpy
from rclpy.executors import (ExternalShutdownException, MultiThreadedExecutor, ShutdownException,
                             SingleThreadedExecutor, TimeoutException)

from pr2_perception.ros import intra_process
from pr2_perception.ros.process import configure_process, init_ros, report_bad_ros_args, settle_heap

GROUP = "pr2_perception.nodes"
DEFAULT_NODES = ("filter", "cluster", "classifier")
EXECUTORS = ("pipeline", "single", "multi")
# The recognition chain, input first: the pipeline executor runs its later stages first.
PIPELINE = ("filter", "cluster", "classifier")


def spin_order(names) -> list[int]:
    """Indices of ``names`` (the loaded nodes) from the one the pipeline executor runs last
    to the one it runs first: the filter, the nodes beside the chain, the cluster node, the
    classifier.

    A side node polled before the chain's stages takes the executor whenever its input is
    ready. Measured with the filter in another process (5 Hz, scene 3, a loaded 2-core
    machine): the collision map, loaded last and so run first, spent ~90 ms on each table
    cloud while the cluster node's newest-frame-only input was replaced, and the cluster
    node saw 96 of 144 frames; run after the chain, 147 of 147 (its own input drops frames
    instead, which only slows its accumulation). Before the filter, it still runs in a
    container that also has the camera's input, where the filter always has a frame ready.
    """
    def rank(index: int) -> int:
        name = names[index]
        return PIPELINE.index(name) + 1 if name in PIPELINE[1:] else (0 if name == PIPELINE[0] else 1)

    return sorted(range(len(names)), key=rank)  # stable: side nodes keep their --nodes order


def make_executor(kind: str):
    if kind in ("pipeline", "single"):
        return SingleThreadedExecutor()
    if kind == "multi":
        return MultiThreadedExecutor()
    raise ValueError(f"executor must be one of {EXECUTORS}, got {kind!r}")


def spin_downstream_first(executor, nodes) -> None:
    """Spin `executor` running one callback at a time, preferring later `nodes`.

    Each round polls the nodes from the last to the second without waiting and
    runs the first ready callback; when none is ready it waits on all of them, listed
    from the last to the first, and runs the first that is ready (rclpy yields a wait's
    callbacks node by node in the order given), so the first node, the one the input
    wakes, is not polled on its own first. A poll costs well under a millisecond
    (building a wait set walks every entity of its nodes in Python) against tens of
    milliseconds of work per frame.
    """
    order = list(reversed(nodes))
    while executor.context.ok():
        handler = None
        try:
            for node in order[:-1]:
                try:
                    handler = executor.wait_for_ready_callbacks(timeout_sec=0.0, nodes=[node])[0]
                    break
                except TimeoutException:
                    continue
            if handler is None:
                handler = executor.wait_for_ready_callbacks(timeout_sec=1.0, nodes=order)[0]
        except TimeoutException:
            continue
        except ShutdownException:
            return
        handler()
        if handler.exception() is not None:
            raise handler.exception()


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
    parser.add_argument("--executor", choices=EXECUTORS, default="pipeline",
                        help="how callbacks are run (default: pipeline; see the module docstring)")
    parser.add_argument("--intra-process", choices=("on", "off"), default="on",
                        help="hand messages between the nodes over in the process (default: on; "
                             "see the module docstring)")
    parser.add_argument("--list", action="store_true", help="list the loadable nodes and exit")
    return parser.parse_args(ros_args[1:])


def main(argv=None) -> int:
    argv = list(sys.argv if argv is None else argv)
    from rclpy._rclpy_pybind11 import RCLError

    try:
        options = parse_args(argv)
    except RCLError as error:  # e.g. a --params-file that is missing or not YAML
        report_bad_ros_args(error)
        return 1
    if options.list:
        for name, ep in sorted(available_nodes().items()):
            print(f"{name}: {ep.value}")
        return 0
    configure_process()  # before any node module loads Open3D or creates a participant
    names = [name.strip() for name in options.nodes.split(",") if name.strip()]
    try:
        classes = load_node_classes(names)
    except ValueError as error:
        print(f"perception_container: {error}", file=sys.stderr)
        return 2
    if not init_ros(argv):
        return 1
    intra_process.set_enabled(options.intra_process == "on")
    executor = make_executor(options.executor)
    nodes = []
    status = 0
    try:
        for node_class in classes:
            nodes.append(node_class())
            executor.add_node(nodes[-1])
        settle_heap()
        if options.executor == "pipeline":
            spin_downstream_first(executor, [nodes[i] for i in spin_order(names)])
        else:
            executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, FileNotFoundError) as error:  # a configuration mistake, as spin_node
        print(f"[ERROR] {error}", file=sys.stderr)
        status = 1
    except Exception:
        if rclpy.ok():
            raise
        # Ctrl-C or SIGTERM while the nodes were being created: rclpy refuses to create
        # entities on the shut-down context. That is a normal stop, not a crash.
    finally:
        for node in nodes:
            node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown()
    return status


if __name__ == "__main__":
    sys.exit(main())
