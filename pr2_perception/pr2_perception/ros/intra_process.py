"""Hand-off between nodes composed in one process, without serialising (rclcpp's
intra-process communication, for rclpy).

The nodes publish and subscribe through :class:`Publisher` and :class:`Subscription`.
Both are ordinary rclpy entities plus a process-wide registry of the subscriptions by
(context, resolved topic):

- ``Publisher.publish`` hands the message object itself to every subscription of this
  process on its topic (same type, compatible QoS). Each has a queue of its QoS depth
  (keep last: the oldest is dropped when full) and a guard condition that wakes the
  executor, so the callback runs as a DDS message's would, in the node's own turn.
- It also publishes on DDS, but only while a subscription outside the process is
  matched: the DDS publisher's matched count includes this process's own subscriptions,
  so the remote ones are that count minus the local ones. (In the moment after a local
  subscription is created and before DDS has matched it, a remote one can miss a
  message, as any subscriber of a volatile topic can while it is being discovered.)
- A publisher can hand over a typed payload (decoded NumPy arrays and a header, e.g.
  :class:`CloudFrame`) with a function that builds the message, called only when DDS or
  a subscription without a payload handler needs it.
- A local subscription keeps its DDS subscription, for publishers in other processes.
  The DDS copy of a local publication also reaches it; it is recognised by the
  publication's sequence number and source timestamp (taken within the publish call)
  and dropped before being deserialised (the subscription takes raw bytes).

Ownership: a publisher gives its message or payload away; it must not change it later
(the nodes build new arrays for every frame). A payload's arrays are made read-only, so
an accidental in-place write on either side fails instead of changing what the other
sees. The subscriptions of one topic share one object, as rclcpp's const shared
delivery does: they must not change it either.

``set_enabled(False)`` (perception_container --intra-process off) turns the hand-off off:
everything then goes through DDS, as between processes.
"""
from __future__ import annotations

import threading
import time
from collections import deque
from dataclasses import dataclass
from typing import Any, Callable

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message

from pr2_perception.cloud import Cloud
from pr2_perception.ros import qos

# Local DDS publications remembered per topic until their copy arrives (or is pushed out).
PENDING_COPIES = 64


@dataclass(frozen=True)
class CloudFrame:
    """A decoded cloud and its message's header: a PointCloud2's content, not encoded."""

    header: Any  # std_msgs/Header
    cloud: Cloud

    def __post_init__(self):
        read_only(self.cloud)


@dataclass(frozen=True)
class ClustersFrame:
    """A DetectedObjectArray and its objects' clouds already decoded, in the same order."""

    msg: Any
    clusters: tuple[Cloud, ...]

    def __post_init__(self):
        if len(self.clusters) != len(self.msg.objects):
            raise ValueError(f"ClustersFrame: {len(self.clusters)} clouds for "
                             f"{len(self.msg.objects)} objects; give one cloud per object")
        for cloud in self.clusters:
            read_only(cloud)


def read_only(cloud: Cloud) -> Cloud:
    """Mark the cloud's arrays read-only (no copy) and return it."""
    for values in (cloud.xyz, cloud.rgb, cloud.weight):
        if values is not None:
            values.flags.writeable = False
    return cloud


@dataclass
class _Publication:
    """A local publication that also went to DDS: its copy is to be dropped locally."""

    sequence: int
    start_ns: int
    end_ns: int | None  # None while publish() is still running
    expected: set  # the local subscriptions whose DDS readers have yet to see the copy


class _Bus:
    def __init__(self):
        self.lock = threading.Lock()
        self.enabled = True
        self.subscriptions: dict[tuple, list[Subscription]] = {}
        self.publications: dict[tuple, deque[_Publication]] = {}

    def local(self, key, msg_type, profile: QoSProfile) -> list[Subscription]:
        with self.lock:
            return [s for s in self.subscriptions.get(key, ()) if s.msg_type is msg_type
                    and compatible(profile, s.profile)]

    def is_local_copy(self, key, subscription, info: dict) -> bool:
        stamp, sequence = info.get("source_timestamp"), info.get("publication_sequence_number")
        with self.lock:
            pending = self.publications.get(key)
            if not pending or stamp is None:
                return False
            for publication in pending:
                if subscription in publication.expected and \
                        (sequence is None or sequence == publication.sequence) and \
                        publication.start_ns <= stamp and \
                        (publication.end_ns is None or stamp <= publication.end_ns):
                    publication.expected.discard(subscription)
                    if not publication.expected:
                        pending.remove(publication)
                    return True
        return False


_BUS = _Bus()


def set_enabled(enabled: bool) -> None:
    """Hand messages over in the process (the default), or send everything through DDS."""
    _BUS.enabled = bool(enabled)


def compatible(offered: QoSProfile, requested: QoSProfile) -> bool:
    """Whether DDS would match a publisher offering ``offered`` with a subscription
    requesting ``requested`` (reliability and durability: the policies these topics set)."""
    if requested.reliability == ReliabilityPolicy.RELIABLE and \
            offered.reliability != ReliabilityPolicy.RELIABLE:
        return False
    return not (requested.durability == DurabilityPolicy.TRANSIENT_LOCAL and
                offered.durability != DurabilityPolicy.TRANSIENT_LOCAL)


def _volatile(profile: QoSProfile, what: str) -> None:
    # A late joiner of a latched topic needs the last message kept for it: DDS does that.
    if profile.durability == DurabilityPolicy.TRANSIENT_LOCAL:
        raise ValueError(f"{what}: the in-process hand-off is for volatile topics; create a "
                         "plain rclpy entity for a transient-local (latched) one")


class Publisher:
    """A node's publisher whose messages go to this process's subscriptions as objects
    and to other processes' through DDS (see the module docstring)."""

    def __init__(self, node, msg_type, topic: str, profile: QoSProfile):
        _volatile(profile, f"publisher on {topic}")
        self.msg_type, self.profile = msg_type, profile
        self.publisher = node.create_publisher(msg_type, topic, profile)
        self.topic_name = self.publisher.topic_name
        self.key = (node.context, self.topic_name)
        self.sequence = 0  # DDS publications so far: the next one's sequence number - 1

    def local_subscriptions(self) -> list[Subscription]:
        return _BUS.local(self.key, self.msg_type, self.profile) if _BUS.enabled else []

    def remote_subscription_count(self) -> int:
        """Matched DDS subscriptions outside this process (all of them with the hand-off off)."""
        return max(self.publisher.get_subscription_count() - len(self.local_subscriptions()), 0)

    def wants_message(self) -> bool:
        """Whether publishing needs the message itself: for DDS, or for a local subscription
        that takes no payload (with a payload, publish() builds it only then)."""
        local = self.local_subscriptions()
        return not _BUS.enabled or self.publisher.get_subscription_count() > len(local) or \
            any(s.on_payload is None for s in local)

    def wants_payload(self) -> bool:
        """Whether a local subscription takes a payload: without one, publish() needs none."""
        return any(s.on_payload is not None for s in self.local_subscriptions())

    def get_subscription_count(self) -> int:
        """Every subscription the messages reach, local and remote (rclpy's meaning)."""
        return self.publisher.get_subscription_count()

    def publish(self, msg=None, *, payload=None, encode: Callable[[], Any] | None = None) -> None:
        """Publish ``msg``, or ``payload`` with ``encode()`` building the message from it
        when something needs the message."""
        if msg is None and (payload is None or encode is None):
            raise ValueError("publish() needs a message, or a payload and a function to encode it")
        local = self.local_subscriptions()
        if not _BUS.enabled:
            self._publish_dds(msg if msg is not None else encode(), [])
            return
        remote = self.publisher.get_subscription_count() > len(local)
        if msg is None and (remote or any(s.on_payload is None for s in local)):
            msg = encode()
        if remote:
            self._publish_dds(msg, local)
        for subscription in local:
            if payload is not None and subscription.on_payload is not None:
                subscription.deliver(subscription.on_payload, payload)
            else:
                subscription.deliver(subscription.callback, msg)

    def _publish_dds(self, msg, local: list[Subscription]) -> None:
        self.sequence += 1
        publication = _Publication(self.sequence, time.time_ns(), None, set(local))
        if local:  # the local subscriptions' DDS readers get this copy too: dropped there
            with _BUS.lock:
                _BUS.publications.setdefault(self.key, deque(maxlen=PENDING_COPIES)).append(publication)
        self.publisher.publish(msg)
        publication.end_ns = time.time_ns()


class Subscription:
    """A node's subscription that takes this process's publications as objects and other
    processes' through DDS (see the module docstring). ``on_payload``, when given, takes a
    publisher's typed payload instead of the message. ``read_serialized``, when given, reads
    another process's message from its serialised bytes in place of rclpy's
    deserialisation (e.g. serialized_cloud.read_cloud, which does not copy a cloud's
    points); rclpy's still reads what it refuses with a ValueError."""

    def __init__(self, node, msg_type, topic: str, callback: Callable[[Any], None],
                 profile: QoSProfile, *, on_payload: Callable[[Any], None] | None = None,
                 any_reliability: bool = False, read_serialized: Callable[[bytes], Any] | None = None):
        _volatile(profile, f"subscription to {topic}")
        self.node, self.msg_type, self.callback, self.on_payload, self.profile = \
            node, msg_type, callback, on_payload, profile
        self.read_serialized = read_serialized
        depth = profile.depth if profile.history != HistoryPolicy.KEEP_ALL else None
        self.queue: deque = deque(maxlen=max(depth, 1) if depth is not None else None)
        self.lock = threading.Lock()
        # any_reliability: other processes' publishers reliable or best effort, whenever they
        # start (a camera driver's sensor-data QoS; qos.AnyReliabilitySubscription).
        self._dds = (qos.AnyReliabilitySubscription(node, msg_type, topic, self._on_dds, profile, raw=True)
                     if any_reliability else
                     node.create_subscription(msg_type, topic, self._on_dds, profile, raw=True))
        self.topic_name = self.subscription.topic_name
        self.key = (node.context, self.topic_name)
        self.guard = node.create_guard_condition(self._on_local)
        with _BUS.lock:
            _BUS.subscriptions.setdefault(self.key, []).append(self)

    @property
    def subscription(self):
        """The current DDS subscription (rclpy's)."""
        return self._dds.subscription if isinstance(self._dds, qos.AnyReliabilitySubscription) else self._dds

    def deliver(self, handler, item) -> None:
        """Queue ``item`` for ``handler`` (keep last: the oldest goes when the queue is full)
        and wake the executor."""
        with self.lock:
            self.queue.append((handler, item))
        self.guard.trigger()

    def _on_local(self) -> None:
        with self.lock:
            if not self.queue:
                return
            handler, item = self.queue.popleft()
            more = bool(self.queue)
        if more:  # one item per wake-up, so that the executor can interleave other callbacks
            self.guard.trigger()
        handler(item)

    def _on_dds(self, data: bytes, info: dict) -> None:
        if _BUS.enabled and _BUS.is_local_copy(self.key, self, info):
            return
        self.callback(self._deserialize(data))

    def _deserialize(self, data: bytes):
        if self.read_serialized is not None:
            try:
                return self.read_serialized(data)
            except ValueError:
                pass  # an encoding it does not read: rclpy's deserialisation reads them all
        return deserialize_message(data, self.msg_type)


def pending_items(subscription: Subscription) -> int:
    """Items queued for ``subscription``'s callback (for tests and diagnostics)."""
    with subscription.lock:
        return len(subscription.queue)


def release(node) -> None:
    """Forget ``node``'s local subscriptions (call before the node is destroyed, whose
    guard conditions go with it)."""
    with _BUS.lock:
        for key, subscriptions in _BUS.subscriptions.items():
            subscriptions[:] = [s for s in subscriptions if s.node is not node]
