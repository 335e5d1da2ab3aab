"""A second process that sends every message of one topic straight back on another, for
round trips of message types through a real second DDS participant.

Usage: python echo_peer.py PACKAGE/msg/TYPE IN_TOPIC OUT_TOPIC [PACKAGE/msg/TYPE IN_TOPIC OUT_TOPIC ...]
"""
import importlib
import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy


def message_class(name: str):
    package, _, kind = name.partition("/msg/")
    return getattr(importlib.import_module(f"{package}.msg"), kind)


class Echo(Node):
    def __init__(self, routes):
        super().__init__("echo_peer")
        profile = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        for kind, in_topic, out_topic in routes:
            publisher = self.create_publisher(kind, out_topic, profile)
            self.create_subscription(kind, in_topic, publisher.publish, profile)


def main():
    rclpy.init()
    args = sys.argv[1:]
    node = Echo([(message_class(args[i]), args[i + 1], args[i + 2]) for i in range(0, len(args), 3)])
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):  # Ctrl-C, or the test's terminate()
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
