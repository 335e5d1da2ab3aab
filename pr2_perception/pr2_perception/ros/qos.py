"""QoS profiles, one per kind of topic, chosen deliberately.

Clouds are published reliable: measured on a 2-core Xeon, a 10 MB PointCloud2 over Fast DDS with
best-effort (sensor-data) QoS never arrived in 60 tries, while reliable delivered 60/60
with a 51 ms median. Depth 1 keeps only the newest frame so a slow subscriber drops old
frames instead of queueing them.

Cloud *inputs* must also take a real camera driver's clouds, and drivers publish with
REP 2003's sensor-data QoS (best effort). A reliable subscription never matches a
best-effort publisher, while a best-effort one would turn our own reliable clouds
best-effort too (and lose the large ones). rclpy in Jazzy has ``BEST_AVAILABLE``: the
subscription is reliable when every publisher already on the topic is, best effort
otherwise. It is decided once, when the subscription is created, and a driver started
after the node would never match (checked here: none of its messages arrived), so
:class:`AnyReliabilitySubscription` creates the subscription again when DDS reports a
publisher with an incompatible reliability.
"""
from __future__ import annotations

from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy


def keep_last(depth: int, *, reliability=ReliabilityPolicy.RELIABLE,
              durability=DurabilityPolicy.VOLATILE) -> QoSProfile:
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=reliability,
                      durability=durability)


CLOUD = keep_last(1)

# What cloud subscriptions ask for: whatever the publishers offer (see the module docstring).
CLOUD_INPUT = keep_last(1, reliability=ReliabilityPolicy.BEST_AVAILABLE)

# Detections and markers are small; a little history smooths bursts.
DETECTIONS = keep_last(5)

# Latched: a late subscriber (a user's `ros2 topic echo`) gets the last value.
LATCHED = keep_last(1, durability=DurabilityPolicy.TRANSIENT_LOCAL)

# tf2_ros's profiles, so that we talk to real robots' tf publishers and listeners:
# /tf is reliable and volatile with room for bursts from many broadcasters; /tf_static
# is latched (each static broadcaster keeps its last message for late joiners), and a
# listener keeps many so that it gets the message of every broadcaster.
TF = keep_last(100)
TF_STATIC_LISTENER = keep_last(100, durability=DurabilityPolicy.TRANSIENT_LOCAL)
TF_STATIC_BROADCASTER = keep_last(1, durability=DurabilityPolicy.TRANSIENT_LOCAL)


class AnyReliabilitySubscription:
    """A subscription that receives reliable and best-effort publishers, whenever they start.

    Created with ``CLOUD_INPUT`` (BEST_AVAILABLE); when a publisher it cannot match
    appears (DDS's requested-incompatible-QoS event), it is replaced by a new
    BEST_AVAILABLE subscription, which then resolves to best effort. ``subscription``
    is the current one. ``raw``: the callback takes the serialised bytes (rclpy's raw
    subscription), as the in-process hand-off's subscriptions do.
    """

    def __init__(self, node: Node, msg_type, topic: str, callback, profile: QoSProfile = CLOUD_INPUT,
                 *, raw: bool = False):
        self.node, self.msg_type, self.topic, self.callback, self.profile, self.raw = \
            node, msg_type, topic, callback, profile, raw
        self.subscription = self._create()

    def _create(self):
        events = SubscriptionEventCallbacks(incompatible_qos=self._on_incompatible)
        return self.node.create_subscription(self.msg_type, self.topic, self.callback, self.profile,
                                             event_callbacks=events, raw=self.raw)

    def _on_incompatible(self, info) -> None:
        old, self.subscription = self.subscription, self._create()
        self.node.destroy_subscription(old)
        self.node.get_logger().info(
            f"a publisher on {self.subscription.topic_name} offers a reliability this subscription "
            f"did not match ({info.last_policy_kind.name}); subscribed again to take every publisher")
