"""Fill a TransformBuffer from tf and tf_static (our tf2_ros.TransformListener).

The names are relative: /tf and /tf_static at the root namespace, as tf2_ros; a robot
under a namespace has its own tree (/robot1/tf), as multi-robot setups remap tf, so two
simulators' identical frame names do not overwrite each other (``-r tf:=/tf`` shares one).

The wire type is the real robots' ``tf2_msgs/msg/TFMessage``, with tf2_ros's QoS (see
qos.py), so the transforms of any ROS 2 robot arrive here.

As tf2_ros does by default (``spin_thread=True``), the subscriptions live on a node and
executor of their own, spun in a thread: on the node's executor they would wait behind
its cloud callbacks, and an executor takes one message per subscription per round, so
with a 100-message /tf queue and one slow cloud callback per round, tf fell seconds behind
the clouds (measured: every camera-frame cloud of the simulator was "in the future" of the
newest transform). The buffer is thread-safe.
"""
from __future__ import annotations

import threading

from rclpy.executors import ExternalShutdownException, ShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from tf2_msgs.msg import TFMessage

from pr2_perception.ros import qos
from pr2_perception.transforms import TransformBuffer


def stamp_seconds(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def stamp_ns(stamp) -> int:
    """A header stamp as integer nanoseconds: exact, for matching one stamp to another."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def frame_name(frame_id: str) -> str:
    """tf2 ignores a leading slash (ROS 1 names); so do we."""
    return frame_id.lstrip("/")


class TransformListener:
    """Subscribes /tf and /tf_static into ``buffer``, on a node beside ``node`` (same context
    and namespace, so remappings apply) spun in a daemon thread until :meth:`close`.

    A malformed transform (a zero quaternion, a loop) is skipped with a warning through
    ``warn(key, text)`` (the node's ThrottledWarning); the others of the message are kept.
    """

    def __init__(self, node: Node, buffer: TransformBuffer, warn=None):
        self.buffer, self.warn = buffer, warn
        self.node = Node(f"{node.get_name()}_transform_listener", namespace=node.get_namespace(),
                         context=node.context, start_parameter_services=False)
        self.node.create_subscription(TFMessage, "tf", lambda msg: self.add(msg, static=False), qos.TF)
        self.node.create_subscription(TFMessage, "tf_static", lambda msg: self.add(msg, static=True),
                                      qos.TF_STATIC_LISTENER)
        self._executor = SingleThreadedExecutor(context=node.context)
        self._executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, name="tf_listener", daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        from rclpy._rclpy_pybind11 import RCLError

        try:
            while not self._stop.is_set() and self.node.context.ok():
                self._executor.spin_once(timeout_sec=0.1)
        except (ExternalShutdownException, ShutdownException):
            pass
        except RCLError:
            # Ctrl-C shuts the context down from the signal handler, between the loop's
            # check and the executor's wait: "context is not valid" then is the shutdown.
            if self.node.context.ok() and not self._stop.is_set():
                raise

    def add(self, msg: TFMessage, static: bool) -> None:
        for transform in msg.transforms:
            t, q = transform.transform.translation, transform.transform.rotation
            parent, child = frame_name(transform.header.frame_id), frame_name(transform.child_frame_id)
            try:
                self.buffer.set_transform(parent, child, stamp_seconds(transform.header.stamp),
                                          (t.x, t.y, t.z), (q.x, q.y, q.z, q.w), static=static)
            except ValueError as error:
                if self.warn is not None:
                    self.warn("tf", f"ignoring a transform on {'/tf_static' if static else '/tf'}: {error}")

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        self._executor.shutdown()
        self.node.destroy_node()
