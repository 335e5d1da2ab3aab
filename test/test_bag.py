"""`ros2 bag record | play | info` (ros2_subset) over Fast DDS, in rosbag2's MCAP storage.

A module fixture records a small graph once (a String at 10 Hz, a latched
String, a PointCloud2 at 5 Hz) with `ros2 bag record`, ended by Ctrl-C as a
user ends it; the tests read that bag back with the `mcap` library on its own
and play it into subscribers. The last test records a scene's clouds while the
perception nodes run on them, then replays the clouds into the same nodes.
"""
import signal
import subprocess
import time

import numpy as np
import pytest
import yaml

from cliutil import COMMAND_TIMEOUT, cli_env, ros2, ros2_command, wait_for_output

pytestmark = pytest.mark.dds
CHATTER = "/bag_test/chatter"
LATCHED = "/bag_test/latched"
CLOUD = "/bag_test/cloud"
CLOUD_POINTS = 5000


def _reliable(depth=10, latched=False):
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                      else DurabilityPolicy.VOLATILE)


def _cloud(count):
    from sensor_msgs.msg import PointCloud2, PointField
    cloud = PointCloud2(height=1, width=CLOUD_POINTS, point_step=12, row_step=12 * CLOUD_POINTS,
                        is_dense=True, fields=[
                            PointField(name=a, offset=4 * i, datatype=PointField.FLOAT32, count=1)
                            for i, a in enumerate("xyz")])
    cloud.header.frame_id = "world"
    cloud.header.stamp.sec = 1000 + count  # a stamp play must keep, unlike the clock's
    cloud.data = np.full(3 * CLOUD_POINTS, count, np.float32).tobytes()
    return cloud


def start_recording(ros, topics, output, extra=()):
    """`ros2 bag record` as a subprocess, returned once it subscribed to every topic."""
    process = subprocess.Popen(ros2_command("bag", "record", *topics, "-o", str(output), *extra),
                               env=cli_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    text = ""
    deadline = time.monotonic() + COMMAND_TIMEOUT
    while not all(f"Subscribed to topic '{t}'" in text for t in topics):
        assert time.monotonic() < deadline and process.poll() is None, text
        ros.spin_for(0.1)  # the publishers live in this process: keep them serving
        text += wait_for_output(process, "Subscribed", timeout=0.1)
    return process


def stop_recording(ros, process):
    process.send_signal(signal.SIGINT)
    deadline = time.monotonic() + COMMAND_TIMEOUT
    while process.poll() is None and time.monotonic() < deadline:
        ros.spin_for(0.1)
    out = process.communicate(timeout=COMMAND_TIMEOUT)[0].decode()
    assert process.returncode == 0, out
    assert "Traceback" not in out
    return out


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """The bag and what was published into it: {topic: [(serialised bytes, message)]}."""
    from rclpy.node import Node
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import PointCloud2
    from std_msgs.msg import String

    from rosutil import RosHarness

    ros = RosHarness()
    node = ros.add(Node("bag_test_talker", context=ros.context))
    chatter = node.create_publisher(String, CHATTER, _reliable())
    latched = node.create_publisher(String, LATCHED, _reliable(depth=1, latched=True))
    clouds = node.create_publisher(PointCloud2, CLOUD, _reliable())
    sent = {CHATTER: [], LATCHED: [], CLOUD: []}

    def publish(publisher, topic, msg):
        publisher.publish(msg)
        sent[topic].append((serialize_message(msg), msg))

    publish(latched, LATCHED, String(data="latched before the recorder started"))
    bag = tmp_path_factory.mktemp("bags") / "talker_bag"
    process = start_recording(ros, [CHATTER, LATCHED, CLOUD], bag)
    try:
        for i in range(30):  # 3 s: chatter every 0.1 s, a cloud every 0.2 s
            publish(chatter, CHATTER, String(data=f"hello {i}"))
            if i % 2 == 0:
                publish(clouds, CLOUD, _cloud(i // 2))
            ros.spin_for(0.1)
        ros.spin_for(0.5)  # the last messages' way to the recorder
    finally:
        log = stop_recording(ros, process)
        ros.close()
    return bag, sent, log


def metadata_of(bag):
    return yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]


def test_record_writes_rosbag2_metadata_with_counts_types_and_qos(recorded):
    bag, sent, log = recorded
    assert "Recording stopped" in log
    info = metadata_of(bag)
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    assert info["ros_distro"] == "jazzy"
    assert info["relative_file_paths"] == ["talker_bag_0.mcap"]
    topics = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert {name: t["message_count"] for name, t in topics.items()} == {
        CHATTER: 30, LATCHED: 1, CLOUD: 15}
    assert info["message_count"] == 46 == info["files"][0]["message_count"]
    assert topics[CLOUD]["topic_metadata"]["type"] == "sensor_msgs/msg/PointCloud2"
    assert all(t["topic_metadata"]["serialization_format"] == "cdr" for t in topics.values())
    (latched_qos,) = topics[LATCHED]["topic_metadata"]["offered_qos_profiles"]
    assert (latched_qos["reliability"], latched_qos["durability"]) == ("reliable",
                                                                       "transient_local")
    (chatter_qos,) = topics[CHATTER]["topic_metadata"]["offered_qos_profiles"]
    assert chatter_qos["durability"] == "volatile"
    assert set(chatter_qos) == {"history", "depth", "reliability", "durability", "deadline",
                                "lifespan", "liveliness", "liveliness_lease_duration",
                                "avoid_ros_namespace_conventions"}
    # 30 chatter messages 0.1 s apart, the latched one before them all
    assert 2.5e9 < info["duration"]["nanoseconds"] < 10e9


def test_bag_info_prints_the_counts_and_types(recorded):
    bag, _, _ = recorded
    result = ros2("bag", "info", str(bag))
    assert result.returncode == 0, result.stderr
    assert "Files:             talker_bag_0.mcap" in result.stdout
    assert "Storage id:        mcap" in result.stdout
    assert "Messages:          46" in result.stdout
    duration = float(result.stdout.split("Duration:")[1].split("s\n")[0])
    assert duration == pytest.approx(metadata_of(bag)["duration"]["nanoseconds"] * 1e-9, abs=1e-6)
    assert (f"Topic: {CLOUD} | Type: sensor_msgs/msg/PointCloud2 | Count: 15 | "
            "Serialization Format: cdr") in result.stdout
    assert f"Topic: {CHATTER} | Type: std_msgs/msg/String | Count: 30 |" in result.stdout


def test_the_mcap_file_reads_back_with_the_mcap_library_schemas_embedded(recorded):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    bag, sent, _ = recorded
    with open(bag / "talker_bag_0.mcap", "rb") as handle:
        reader = make_reader(handle, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        schemas = {s.name: s for s in summary.schemas.values()}
        cloud_schema = schemas["sensor_msgs/msg/PointCloud2"]
        assert cloud_schema.encoding == "ros2msg"
        text = cloud_schema.data.decode()
        assert "PointField[] fields" in text
        assert "MSG: std_msgs/msg/Header" in text and "MSG: builtin_interfaces/msg/Time" in text
        channels = {c.topic: c for c in summary.channels.values()}
        assert {c.message_encoding for c in channels.values()} == {"cdr"}
        latched = yaml.safe_load(channels[LATCHED].metadata["offered_qos_profiles"])
        assert latched[0]["durability"] == "transient_local"
        got = {CHATTER: [], LATCHED: [], CLOUD: []}
        raw = {CLOUD: []}
        for _, channel, message, message_dict in reader.iter_decoded_messages():
            got[channel.topic].append(message_dict)
            if channel.topic == CLOUD:
                raw[CLOUD].append(message.data)
    # Decoded from the embedded definitions alone, no ROS type involved
    assert [m.data for m in got[CHATTER]] == [m.data for _, m in sent[CHATTER]]
    assert [m.data for m in got[LATCHED]] == [m.data for _, m in sent[LATCHED]]
    assert [m.header.stamp.sec for m in got[CLOUD]] == [1000 + i for i in range(15)]
    assert decoded(raw[CLOUD], CLOUD) == [m for _, m in sent[CLOUD]]  # the CDR, as it came


def test_the_bag_opens_in_rosbags_an_independent_rosbag2_reader(recorded):
    # rosbags (PyPI) reads rosbag2 directories itself: metadata.yaml, the storage plugin
    # it names, the topics' types and QoS, and the CDR against its own Jazzy type store.
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    bag, sent, _ = recorded
    store = get_typestore(Stores.ROS2_JAZZY)
    got = {CHATTER: [], LATCHED: [], CLOUD: []}
    with Reader(bag) as reader:
        assert reader.message_count == 46
        connections = {c.topic: c for c in reader.connections}
        assert {t: c.msgcount for t, c in connections.items()} == {CHATTER: 30, LATCHED: 1, CLOUD: 15}
        assert connections[CLOUD].msgtype == "sensor_msgs/msg/PointCloud2"
        for connection, _, raw in reader.messages():
            got[connection.topic].append(store.deserialize_cdr(raw, connection.msgtype))
    assert [m.data for m in got[CHATTER]] == [m.data for _, m in sent[CHATTER]]
    assert [m.data for m in got[LATCHED]] == [m.data for _, m in sent[LATCHED]]
    for mine, sent_cloud in zip(got[CLOUD], (m for _, m in sent[CLOUD]), strict=True):
        assert (mine.width, mine.point_step, mine.header.stamp.sec) == (
            sent_cloud.width, sent_cloud.point_step, sent_cloud.header.stamp.sec)
        assert bytes(mine.data) == bytes(sent_cloud.data)


def decoded(raw_messages, topic):
    """The messages from their CDR bytes. Bytes are not compared: what arrives over Fast
    DDS is padded to a multiple of 4 bytes, which serialize_message's output is not."""
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import PointCloud2
    from std_msgs.msg import String

    kind = PointCloud2 if topic == CLOUD else String
    return [deserialize_message(data, kind) for data in raw_messages]


class Listener:
    """Subscribes to the bag's topics and keeps (arrival time, serialised bytes)."""

    def __init__(self, ros, topics, latched_topics=()):
        from rclpy.node import Node
        from sensor_msgs.msg import PointCloud2
        from std_msgs.msg import String

        self.ros = ros
        self.node = ros.add(Node("bag_test_listener", context=ros.context))
        self.got = {t: [] for t in topics}
        kinds = {CHATTER: String, LATCHED: String, CLOUD: PointCloud2}
        for topic in topics:
            self.node.create_subscription(
                kinds[topic], topic, lambda data, t=topic: self.got[t].append(
                    (time.monotonic(), data)),
                _reliable(depth=100, latched=topic in latched_topics), raw=True)

    def play(self, *args, until):
        process = subprocess.Popen(ros2_command("bag", "play", *args), env=cli_env(),
                                   stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        try:
            assert self.ros.spin_until(until, timeout_s=COMMAND_TIMEOUT)
            while process.poll() is None:
                self.ros.spin_for(0.1)
        finally:
            if process.poll() is None:
                process.kill()
            out = process.communicate(timeout=COMMAND_TIMEOUT)[0].decode()
        assert process.returncode == 0, out
        return out


def test_play_replays_every_message_in_order_with_the_recorded_gaps(ros, recorded):
    bag, sent, _ = recorded
    listener = Listener(ros, [CHATTER, CLOUD])
    listener.play(str(bag), "--wait-for-subscribers", "15",
                  until=lambda: len(listener.got[CHATTER]) == 30 and len(listener.got[CLOUD]) == 15)
    ros.spin_for(0.3)
    for topic in (CHATTER, CLOUD):  # the same messages (so the same stamps), in order
        assert decoded([data for _, data in listener.got[topic]], topic) == [
            m for _, m in sent[topic]]
    # Timing kept, loosely: the chatter's 29 gaps of 0.1 s were not played as one burst.
    arrivals = [t for t, _ in listener.got[CHATTER]]
    assert arrivals[-1] - arrivals[0] > 1.0


def test_play_of_chosen_topics_only(ros, recorded):
    bag, sent, _ = recorded
    listener = Listener(ros, [CHATTER, CLOUD])
    listener.play(str(bag), "--topics", CLOUD, "--rate", "4", "--wait-for-subscribers", "15",
                  until=lambda: len(listener.got[CLOUD]) == 15)
    ros.spin_for(0.3)
    assert listener.got[CHATTER] == []
    assert decoded([data for _, data in listener.got[CLOUD]], CLOUD) == [
        m for _, m in sent[CLOUD]]


def test_a_latched_topic_stays_latched_when_played(ros, recorded):
    """A subscriber that joins after play published the latched message still gets it."""
    from rclpy.node import Node
    from std_msgs.msg import String

    bag, _, _ = recorded
    listener = Listener(ros, [CHATTER])
    late = {"latched": [], "volatile": []}

    def join_late():
        # The latched message comes first in the bag: by chatter message 5 it is out.
        if len(listener.got[CHATTER]) >= 5 and not hasattr(join_late, "node"):
            join_late.node = ros.add(Node("bag_test_late_joiner", context=ros.context))
            join_late.node.create_subscription(String, LATCHED, late["latched"].append,
                                               _reliable(latched=True))
            join_late.node.create_subscription(String, LATCHED, late["volatile"].append,
                                               _reliable())
        return bool(late["latched"])

    listener.play(str(bag), "--wait-for-subscribers", "15", until=join_late)
    assert [m.data for m in late["latched"]] == ["latched before the recorder started"]
    assert late["volatile"] == []  # the control: a volatile subscriber joined too late


def test_play_publishes_the_recorded_time_on_clock(ros, recorded):
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock

    bag, _, _ = recorded
    info = metadata_of(bag)
    start = info["starting_time"]["nanoseconds_since_epoch"]
    listener = Listener(ros, [CHATTER])
    clock = []
    ros.add(Node("bag_test_clock", context=ros.context)).create_subscription(
        Clock, "/clock", lambda m: clock.append(m.clock.sec * 10**9 + m.clock.nanosec), 100)
    listener.play(str(bag), "--clock", "20", "--wait-for-subscribers", "15",
                  until=lambda: len(listener.got[CHATTER]) == 30)
    assert len(clock) > 10
    assert clock == sorted(clock)
    assert start <= clock[0] and clock[-1] <= start + info["duration"]["nanoseconds"] + 10**8


def test_record_refuses_an_existing_output_and_needs_topics(tmp_path):
    (tmp_path / "exists").mkdir()
    result = ros2("bag", "record", "-a", "-o", str(tmp_path / "exists"))
    assert result.returncode == 1 and "already exists" in result.stderr
    result = ros2("bag", "record", "-o", str(tmp_path / "new"))
    assert result.returncode == 1 and "at least one" in result.stderr
    result = ros2("bag", "info", str(tmp_path / "exists"))
    assert result.returncode == 1 and "Could not find metadata" in result.stderr


# ---------------------------------------------------------------- a scene, into perception

# The perception tests' pipeline and tiny model (perception_fixtures.py, the model_path fixture).
from perception_fixtures import HEIGHT, WIDTH, pipeline, result  # noqa: E402


def test_a_recorded_scene_replayed_into_perception_gives_the_live_detections(
        ros, tmp_path, model_path):
    from rclpy.serialization import deserialize_message

    from pr2_perception.ros.pointcloud2 import cloud_to_msg
    from pr2_perception_interfaces.msg import DetectedObjectArray
    from pr2_sim.analytic import tabletop_scene
    from ros2_subset._rosbag2 import iter_messages, read_metadata

    probe, _ = pipeline(ros, model_path=str(model_path))
    bag = tmp_path / "scene_bag"
    recorder = start_recording(ros, ["/pr2/world/points", "/pr2/detected_objects"], bag)
    # The recorder and the filter both listen before the first cloud goes out.
    assert ros.spin_until(lambda: probe.cloud_pub.get_subscription_count() >= 2, 15)
    seconds = (1, 2, 3)
    for second, scene_number in zip(seconds, (1, 2, 3)):
        scene = tabletop_scene(scene_number, width=WIDTH, height=HEIGHT, seed=second)
        assert probe.send(probe.cloud_pub, cloud_to_msg(scene.cloud), second,
                          lambda: probe.frames("/pr2/detected_objects", second), timeout_s=30)
    live = {s: result(probe.frames("/pr2/detected_objects", s)[0]) for s in seconds}
    assert all(live[s] for s in seconds)
    ros.spin_for(1.0)
    stop_recording(ros, recorder)

    recorded = {}
    for topic, data, _ in iter_messages(bag, read_metadata(bag), ["/pr2/detected_objects"]):
        msg = deserialize_message(data, DetectedObjectArray)
        recorded[msg.header.stamp.sec] = result(msg)

    probe.got.clear()  # the replay: the clouds only, no simulator, no probe publishing
    process = subprocess.Popen(ros2_command("bag", "play", str(bag), "--topics",
                                            "/pr2/world/points", "--wait-for-subscribers", "15"),
                               env=cli_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        assert ros.spin_until(lambda: all(probe.frames("/pr2/detected_objects", s)
                                          for s in seconds), 60)
    finally:
        out = process.communicate(timeout=COMMAND_TIMEOUT)[0].decode()
    assert process.returncode == 0, out
    for second in seconds:
        replayed = result(probe.frames("/pr2/detected_objects", second)[0])
        for found in (replayed, recorded[second]):
            assert [label for label, _ in found] == [label for label, _ in live[second]]
            for (_, a), (_, b) in zip(found, live[second]):
                np.testing.assert_allclose(a, b, atol=1e-6)


def test_a_record_killed_outright_keeps_every_message_older_than_the_flush_period(ros, tmp_path):
    """SIGKILL gives the recorder no chance to close the bag: what it had flushed (every
    FLUSH_PERIOD) is all there is. 40 messages published, then more than a flush period
    waited: all 40 are in the bag and in its metadata, and play sends all 40."""
    from rclpy.node import Node
    from std_msgs.msg import String

    from ros2_subset._rosbag2 import FLUSH_PERIOD

    node = ros.add(Node("bag_kill_talker", context=ros.context))
    publisher = node.create_publisher(String, CHATTER, _reliable(depth=100))
    bag = tmp_path / "killed"
    process = start_recording(ros, [CHATTER], bag)
    try:
        assert ros.spin_until(lambda: publisher.get_subscription_count() > 0, timeout_s=10)
        for count in range(40):
            publisher.publish(String(data=f"kept {count}"))
            ros.spin_for(0.02)
        ros.spin_for(2.5 * FLUSH_PERIOD)  # at least one flush after the last arrival
    finally:
        process.kill()
        process.communicate(timeout=COMMAND_TIMEOUT)
    assert yaml.safe_load((bag / "metadata.yaml").read_text())[
        "rosbag2_bagfile_information"]["message_count"] == 40
    listener = Listener(ros, [CHATTER])
    out = listener.play(str(bag), "--wait-for-subscribers", "15",
                        until=lambda: len(listener.got[CHATTER]) == 40)
    assert [m.data for m in decoded([d for _, d in listener.got[CHATTER]], CHATTER)] == [
        f"kept {count}" for count in range(40)]
    assert "ends early" in out and "Traceback" not in out


def test_play_of_a_cut_bag_plays_the_complete_messages_and_says_so(ros, tmp_path):
    """A file cut in the middle of a chunk: the 30 messages of the chunks before the cut are
    played, one warning names the file, and there is no traceback."""
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    from ros2_subset._rosbag2 import BagWriter
    from ros2_subset.interface import message_definition

    bag = tmp_path / "cut"
    writer = BagWriter(str(bag))
    writer.add_topic(CHATTER, "std_msgs/msg/String", message_definition("std_msgs/msg/String"),
                     [yaml.safe_load(yaml.safe_dump({"reliability": "reliable", "depth": 100}))])
    start = time.time_ns()
    for count in range(60):
        writer.write(CHATTER, serialize_message(String(data=f"m {count}")), start + count * 10**7)
        if count == 29:
            writer.flush()
            flushed = (bag / "cut_0.mcap").stat().st_size
    writer.close()
    with open(bag / "cut_0.mcap", "r+b") as handle:  # the cut: inside the second chunk
        handle.truncate(flushed + 40)
    listener = Listener(ros, [CHATTER])
    out = listener.play(str(bag), "--wait-for-subscribers", "15",
                        until=lambda: len(listener.got[CHATTER]) == 30)
    ros.spin_for(0.3)
    assert [m.data for m in decoded([d for _, d in listener.got[CHATTER]], CHATTER)] == [
        f"m {count}" for count in range(30)]
    assert "cut_0.mcap ends early" in out and "played the 30 complete messages" in out
    assert "Traceback" not in out
