"""The in-process hand-off (pr2_perception/ros/intra_process.py): nodes of one process get
each other's messages as objects, other processes still get them through DDS.

Contexts stand for processes where that is enough (each rclpy context is a DDS
participant of its own, so a subscription in a second context is remote); one test
subscribes from a real second process.
"""
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from rclpy.node import Node
from sensor_msgs.msg import PointCloud2

from pr2_perception.cloud import Cloud
from pr2_perception.nodes.cluster_node import ClusterNode
from pr2_perception.nodes.filter_node import FilterNode
from pr2_perception.ros import intra_process, qos
from pr2_perception.ros.pointcloud2 import cloud_to_msg, msg_to_cloud
from pr2_sim.analytic import tabletop_scene
from pr2_perception_interfaces.msg import DetectedObjectArray
from perception_fixtures import HEIGHT, WIDTH, stamped
from rosutil import RosHarness, overrides

pytestmark = pytest.mark.dds
TOPIC = "/ipc/points"


@pytest.fixture
def remote():
    """A second rclpy context: another DDS participant, as another process is."""
    harness = RosHarness()
    yield harness
    harness.close()


def small_cloud(seed: int) -> Cloud:
    rng = np.random.default_rng(seed)
    return Cloud(rng.uniform(-1, 1, (50, 3)).astype(np.float32),
                 rng.integers(0, 256, (50, 3), dtype=np.uint8), rng.uniform(1, 4, 50).astype(np.float32))


def stamped_cloud(seed: int) -> PointCloud2:
    return stamped(cloud_to_msg(small_cloud(seed)), seed)


def recorder(ros, topic=TOPIC, depth=10, **kwargs):
    """A node of ``ros`` with an in-process subscription recording what it gets."""
    node = ros.add(Node(f"recorder_{len(ros.nodes)}", context=ros.context))
    got = []
    on_payload = got.append if kwargs.pop("payloads", False) else None
    subscription = intra_process.Subscription(node, PointCloud2, topic, got.append,
                                              qos.keep_last(depth), on_payload=on_payload)
    return node, subscription, got


def dds_recorder(harness, topic=TOPIC):
    node = harness.add(Node(f"dds_recorder_{len(harness.nodes)}", context=harness.context))
    got = []
    node.create_subscription(PointCloud2, topic, got.append, qos.keep_last(10))
    return got


def publisher(ros, topic=TOPIC):
    node = ros.add(Node(f"publisher_{len(ros.nodes)}", context=ros.context))
    return intra_process.Publisher(node, PointCloud2, topic, qos.CLOUD)


def spin_both(ros, remote, done, timeout_s=10.0):
    import time

    deadline = time.monotonic() + timeout_s
    while not done() and time.monotonic() < deadline:
        ros.executor.spin_once(timeout_sec=0.01)
        remote.executor.spin_once(timeout_sec=0.01)
    return done()


def wait_matched(ros, remote, pub, remote_count):
    assert spin_both(ros, remote, lambda: pub.remote_subscription_count() == remote_count), \
        f"{pub.remote_subscription_count()} remote subscriptions matched, expected {remote_count}"


def test_local_subscriber_gets_the_object_remote_one_the_same_content(ros, remote):
    pub = publisher(ros)
    _, _, local = recorder(ros)
    far = dds_recorder(remote)
    wait_matched(ros, remote, pub, 1)
    msg = stamped_cloud(1)
    pub.publish(msg)
    assert spin_both(ros, remote, lambda: local and far)
    ros.spin_for(0.3)  # the local subscription's DDS reader got a copy too: it is dropped
    assert len(local) == 1 and local[0] is msg
    assert len(far) == 1 and far[0] is not msg and far[0] == msg


def test_a_payload_goes_to_payload_subscribers_and_the_encoded_message_to_the_rest(ros, remote):
    pub = publisher(ros)
    _, _, payloads = recorder(ros, payloads=True)
    _, _, messages = recorder(ros)
    far = dds_recorder(remote)
    wait_matched(ros, remote, pub, 1)
    cloud = small_cloud(2)
    header = stamped_cloud(2).header
    encoded = []

    def encode():
        encoded.append(cloud_to_msg(cloud, frame_id=header.frame_id, stamp=header.stamp))
        return encoded[-1]

    frame = intra_process.CloudFrame(header, cloud)
    pub.publish(payload=frame, encode=encode)
    assert spin_both(ros, remote, lambda: payloads and messages and far)
    ros.spin_for(0.3)
    assert len(encoded) == 1  # once, for DDS and the subscriber that wants a message
    assert payloads == [frame] and messages == encoded and far == encoded
    decoded = msg_to_cloud(far[0])  # what a remote cluster_node works on
    for ours, theirs in ((cloud.xyz, decoded.xyz), (cloud.rgb, decoded.rgb), (cloud.weight, decoded.weight)):
        np.testing.assert_array_equal(ours, theirs)
    assert far[0].header == header


def test_without_remote_subscribers_nothing_is_encoded_nor_published_on_dds(ros, remote):
    pub = publisher(ros)
    _, _, payloads = recorder(ros, payloads=True)
    probe = remote.add(Node("counter", context=remote.context))
    wait_matched(ros, remote, pub, 0)
    assert ros.spin_until(lambda: probe.count_subscribers(TOPIC) == 1)
    calls = []
    pub.publish(payload=intra_process.CloudFrame(stamped_cloud(3).header, small_cloud(3)),
                encode=lambda: calls.append(1))
    assert ros.spin_until(lambda: payloads)
    assert calls == [] and pub.sequence == 0 and not pub.wants_message()


def test_keep_last_holds_for_the_local_queue(ros):
    pub = publisher(ros)
    _, deep, three = recorder(ros, depth=3)
    _, _, one = recorder(ros, depth=1)
    msgs = [stamped_cloud(seed) for seed in range(1, 6)]
    for msg in msgs:  # faster than the subscriptions are served: nothing spins meanwhile
        pub.publish(msg)
    assert intra_process.pending_items(deep) == 3
    assert ros.spin_until(lambda: len(three) == 3 and one)
    ros.spin_for(0.2)
    assert [m.header.stamp.sec for m in three] == [3, 4, 5]  # the oldest were dropped
    assert one == [msgs[-1]]


def test_a_local_subscription_still_gets_other_publishers_through_dds(ros, remote):
    _, _, local = recorder(ros)
    node = ros.nodes[0]
    plain = node.create_publisher(PointCloud2, TOPIC, qos.CLOUD)  # not through the hand-off
    far = remote.add(Node("far_publisher", context=remote.context)).create_publisher(
        PointCloud2, TOPIC, qos.CLOUD)
    assert spin_both(ros, remote, lambda: plain.get_subscription_count() and far.get_subscription_count())
    plain.publish(stamped_cloud(1))
    far.publish(stamped_cloud(2))
    assert spin_both(ros, remote, lambda: len(local) == 2)
    ros.spin_for(0.3)
    assert sorted(m.header.stamp.sec for m in local) == [1, 2]


def test_another_process_s_cloud_is_read_from_its_bytes_when_the_subscription_has_a_reader(ros, remote):
    from pr2_perception.ros.serialized_cloud import SerializedCloud, read_cloud

    def refuses(data):
        raise ValueError("not this encoding")

    node = ros.add(Node("readers", context=ros.context))
    got = {"read": [], "refused": []}
    for name, reader in (("read", read_cloud), ("refused", refuses)):
        intra_process.Subscription(node, PointCloud2, TOPIC, got[name].append, qos.keep_last(10),
                                   read_serialized=reader)
    far = remote.add(Node("far_publisher", context=remote.context)).create_publisher(
        PointCloud2, TOPIC, qos.CLOUD)
    assert spin_both(ros, remote, lambda: far.get_subscription_count() == 2)
    msg = stamped_cloud(4)
    far.publish(msg)
    assert spin_both(ros, remote, lambda: got["read"] and got["refused"])
    (read,), (refused,) = got["read"], got["refused"]
    # The reader's view of the bytes, and rclpy's message where the reader refused them.
    assert isinstance(read, SerializedCloud) and read.header == msg.header
    assert isinstance(refused, PointCloud2) and refused == msg
    assert np.array_equal(msg_to_cloud(read).xyz, msg_to_cloud(msg).xyz)


def test_a_compatible_qos_is_required_as_dds_requires_it(ros):
    node = ros.add(Node("best_effort", context=ros.context))
    from rclpy.qos import ReliabilityPolicy

    weak = intra_process.Publisher(node, PointCloud2, TOPIC,
                                   qos.keep_last(1, reliability=ReliabilityPolicy.BEST_EFFORT))
    _, _, reliable = recorder(ros)
    assert weak.local_subscriptions() == []
    with pytest.raises(ValueError, match="volatile topics"):
        intra_process.Publisher(node, PointCloud2, "/latched", qos.LATCHED)
    with pytest.raises(ValueError, match="a payload and a function"):
        weak.publish(payload=object())


def test_the_filter_gives_its_objects_away_and_never_touches_them_again(ros):
    filter_node = ros.add(FilterNode(context=ros.context))
    ros.add(ClusterNode(context=ros.context))
    _, _, frames = recorder(ros, topic="/pr2/objects/points", depth=5, payloads=True)
    clusters = []
    intra_process.Subscription(ros.nodes[-1], DetectedObjectArray, "/pr2/clusters",
                               clusters.append, qos.keep_last(5), on_payload=clusters.append)
    feeder = ros.add(Node("feeder", context=ros.context)).create_publisher(
        PointCloud2, "/pr2/world/points", qos.CLOUD)
    assert ros.spin_until(lambda: feeder.get_subscription_count() > 0)
    scenes = [tabletop_scene(n, width=WIDTH, height=HEIGHT, seed=0).cloud for n in (1, 2)]
    feeder.publish(stamped(cloud_to_msg(scenes[0]), 1))
    assert ros.spin_until(lambda: frames and clusters, 30)
    first, first_clusters = frames[0], clusters[0]
    kept = [first.cloud.xyz.copy(), first.cloud.rgb.copy(), first.cloud.weight.copy()]
    kept_clusters = [c.xyz.copy() for c in first_clusters.clusters]
    assert first.header.frame_id == "world" and first.header.stamp.sec == 1
    assert isinstance(first_clusters, intra_process.ClustersFrame) and first_clusters.clusters
    for values in (first.cloud.xyz, first.cloud.rgb, first_clusters.clusters[0].xyz):
        assert not values.flags.writeable
        with pytest.raises(ValueError, match="read-only"):
            values[0] = 0
    for second in (2, 3):  # more frames through the same nodes
        feeder.publish(stamped(cloud_to_msg(scenes[(second - 1) % 2]), second))
        assert ros.spin_until(lambda: len(frames) == second and len(clusters) == second, 30)
    assert len(frames[1].cloud) != len(kept[0])  # scene 2: other objects, other points
    for now, then in zip((first.cloud.xyz, first.cloud.rgb, first.cloud.weight), kept):
        np.testing.assert_array_equal(now, then)
    for now, then in zip(first_clusters.clusters, kept_clusters):
        np.testing.assert_array_equal(now.xyz, then)
    # The clusters' message and their decoded clouds agree.
    for obj, cloud in zip(first_clusters.msg.objects, first_clusters.clusters):
        np.testing.assert_array_equal(msg_to_cloud(obj.cloud).xyz, cloud.xyz)


def test_the_simulator_hands_its_cloud_to_a_composed_filter_and_the_rest_gets_it_on_dds(
        ros, remote, monkeypatch):
    from pr2_perception.nodes import filter_node as filter_module
    from pr2_perception.pipeline import filter_scene
    from pr2_perception.ros.tf_listener import stamp_ns
    from pr2_sim.sim_node import TabletopSimNode

    decoded = []  # the filter's message decodes
    decode = filter_module.msg_to_cloud
    monkeypatch.setattr(filter_module, "msg_to_cloud",
                        lambda *args, **kwargs: decoded.append(1) or decode(*args, **kwargs))
    ros.add(TabletopSimNode(context=ros.context, parameter_overrides=overrides(
        scene="test1", width=WIDTH, height=HEIGHT, shadows=False, rate=5.0, publish_image=False)))
    filter_node = ros.add(FilterNode(context=ros.context))
    _, _, objects = recorder(ros, topic="/pr2/objects/points", depth=10, payloads=True)
    far = dds_recorder(remote, "/pr2/world/points")
    stamps = lambda: {stamp_ns(m.header.stamp) for m in far} & {stamp_ns(f.header.stamp) for f in objects}
    assert spin_both(ros, remote, lambda: len(stamps()) >= 2, 60)
    assert decoded == []  # every frame came decoded: none was a PointCloud2 to the filter
    # A frame's objects are those the filter finds in the same frame's DDS message.
    params = filter_node.params
    for frame in objects:
        msg = next((m for m in far if m.header.stamp == frame.header.stamp), None)
        if msg is None:  # sent before the remote subscription was matched
            continue
        limits = params.crop_limits
        expected = filter_scene(decode(msg, box=limits), params, to_working=np.eye(4),
                                crop=limits is None).objects
        assert len(expected) > 1000  # scene 1's three objects
        for ours, theirs in ((frame.cloud.xyz, expected.xyz), (frame.cloud.rgb, expected.rgb),
                             (frame.cloud.weight, expected.weight)):
            np.testing.assert_array_equal(ours, theirs)


def test_a_subscriber_in_another_process_gets_the_dds_messages(ros, tmp_path):
    import hashlib
    import select

    script = tmp_path / "listener.py"
    script.write_text(textwrap.dedent(f"""
        import hashlib, sys, rclpy
        from rclpy.node import Node
        from sensor_msgs.msg import PointCloud2
        from pr2_perception.ros import qos
        rclpy.init()
        node = Node("listener")
        def on(msg):
            print(msg.header.stamp.sec, hashlib.sha1(bytes(msg.data)).hexdigest(), flush=True)
        node.create_subscription(PointCloud2, "{TOPIC}", on, qos.keep_last(10))
        print("ready", flush=True)
        rclpy.spin(node)
    """))
    listener = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True,
                                env=dict(os.environ))

    def line(timeout_s=30.0):
        ready, _, _ = select.select([listener.stdout], [], [], timeout_s)
        assert ready, "the listener process printed nothing"
        return listener.stdout.readline().split()

    try:
        assert line() == ["ready"]
        node = ros.add(Node("publisher", context=ros.context))
        pub = intra_process.Publisher(node, PointCloud2, TOPIC, qos.keep_last(10))
        _, _, local = recorder(ros)
        assert ros.spin_until(lambda: pub.remote_subscription_count() == 1, 30)
        msgs = [stamped_cloud(seed) for seed in (1, 2, 3)]
        for msg in msgs:  # one at a time: each must reach both
            pub.publish(msg)
            assert line() == [str(msg.header.stamp.sec), hashlib.sha1(bytes(msg.data)).hexdigest()]
            assert ros.spin_until(lambda: local and local[-1] is msg)
        ros.spin_for(0.3)
        assert len(local) == 3 and all(a is b for a, b in zip(local, msgs))
    finally:
        listener.terminate()
        listener.wait(timeout=10)


def test_a_destroyed_node_is_forgotten(ros):
    cluster_node = ros.add(ClusterNode(context=ros.context))
    pub = publisher(ros, "/pr2/objects/points")
    assert [s.node for s in pub.local_subscriptions()] == [cluster_node]
    ros.executor.remove_node(cluster_node)
    ros.nodes.remove(cluster_node)
    cluster_node.destroy_node()
    assert pub.local_subscriptions() == []
    pub.publish(stamped_cloud(1))  # nothing local left to wake: no error


def test_with_the_hand_off_off_everything_goes_through_dds(ros):
    intra_process.set_enabled(False)
    try:
        pub = publisher(ros)
        _, _, local = recorder(ros)
        assert ros.spin_until(lambda: pub.get_subscription_count() == 1)
        msg = stamped_cloud(1)
        pub.publish(msg)
        assert ros.spin_until(lambda: local)
        ros.spin_for(0.3)
        assert len(local) == 1 and local[0] is not msg and local[0] == msg
    finally:
        intra_process.set_enabled(True)
