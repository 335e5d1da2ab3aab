"""Helpers for node tests: a private rclpy context with an executor."""
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter


class RosHarness:
    def __init__(self):
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.nodes = []

    def add(self, node):
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def spin_until(self, done, timeout_s=10.0):
        deadline = time.monotonic() + timeout_s
        while not done() and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.02)
        return done()

    def spin_for(self, seconds):
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.02)

    def close(self):
        for node in self.nodes:
            node.destroy_node()
        self.executor.shutdown()
        rclpy.shutdown(context=self.context)


def overrides(**values):
    """parameter_overrides for a node constructor; dots in names written as __."""
    return [Parameter(name.replace("__", "."), value=value) for name, value in values.items()]


def shipped(name):
    """parameter_overrides holding what `--params-file pr2_pick_place/config/<name>` gives a node (read by
    rclpy's own params-file parser)."""
    from rclpy.parameter import parameter_dict_from_yaml_file

    from pr2_perception.paths import config_dir

    return [Parameter.from_parameter_msg(msg)
            for msg in parameter_dict_from_yaml_file(str(config_dir("pr2_pick_place") / name)).values()]
