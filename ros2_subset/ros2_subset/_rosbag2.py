"""rosbag2's MCAP storage: a bag directory holding `metadata.yaml` and `<dir>_0.mcap`.

What a full ROS 2 Jazzy install's `ros2 bag info/play` and the Foxglove app
read: the MCAP `ros2` profile (CDR messages, `ros2msg` schemas with every
nested definition embedded, each channel's `offered_qos_profiles` in its
metadata) and rosbag2's metadata file at version 9, the version Jazzy writes
(QoS profiles as a YAML list, `ros_distro`, `custom_data`).

Crash safety: the writer is flushed at least every FLUSH_PERIOD while recording (the
chunk in progress is closed and written, metadata.yaml rewritten atomically), so a
recorder killed outright (SIGKILL, power loss of the process) loses at most the messages
of the last FLUSH_PERIOD. Such a bag has no MCAP summary; the reader then reads it
front to back and stops at the first incomplete record.
"""
import os
import struct
import tempfile

import yaml

METADATA_FILE = 'metadata.yaml'
METADATA_VERSION = 9
STORAGE_ID = 'mcap'
SERIALIZATION_FORMAT = 'cdr'
ROS_DISTRO = 'jazzy'
#: The longest a received message stays only in the recorder's memory (s).
FLUSH_PERIOD = 1.0
#: rmw's "infinite" duration (RMW_DURATION_INFINITE), as rosbag2 writes it.
INFINITE = {'sec': 9223372036, 'nsec': 854775807}

_HISTORY = {0: 'system_default', 1: 'keep_last', 2: 'keep_all', 3: 'unknown'}
_RELIABILITY = {0: 'system_default', 1: 'reliable', 2: 'best_effort', 3: 'unknown',
                4: 'best_available'}
_DURABILITY = {0: 'system_default', 1: 'transient_local', 2: 'volatile', 3: 'unknown',
               4: 'best_available'}
_LIVELINESS = {0: 'system_default', 1: 'automatic', 3: 'manual_by_topic', 4: 'unknown',
               5: 'best_available'}


def _duration(duration):
    nanoseconds = duration.nanoseconds
    if nanoseconds >= 9223372036854775807 or nanoseconds == 0:
        # 0 is how rclpy reports "not set" (the default: infinite).
        return dict(INFINITE)
    return {'sec': nanoseconds // 1_000_000_000, 'nsec': nanoseconds % 1_000_000_000}


def qos_to_dict(profile):
    """An rclpy QoSProfile (a publisher's, from graph info) as rosbag2 writes it."""
    return {
        'history': _HISTORY.get(int(profile.history), 'unknown'),
        'depth': int(profile.depth),
        'reliability': _RELIABILITY.get(int(profile.reliability), 'unknown'),
        'durability': _DURABILITY.get(int(profile.durability), 'unknown'),
        'deadline': _duration(profile.deadline),
        'lifespan': _duration(profile.lifespan),
        'liveliness': _LIVELINESS.get(int(profile.liveliness), 'unknown'),
        'liveliness_lease_duration': _duration(profile.liveliness_lease_duration),
        'avoid_ros_namespace_conventions': bool(profile.avoid_ros_namespace_conventions),
    }


def playback_qos(offered, depth=10):
    """The QoS to replay a topic with, from its recorded publishers' profiles.

    As rosbag2 adapts it: reliable and transient-local only if every recorded
    publisher was (a latched topic stays latched), the depth at least the
    largest recorded one so a latched history is kept whole.
    """
    from rclpy.qos import QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy

    reliable = bool(offered) and all(p.get('reliability') == 'reliable' for p in offered)
    latched = bool(offered) and all(p.get('durability') == 'transient_local' for p in offered)
    return QoSProfile(
        depth=max([depth] + [int(p.get('depth', 0)) for p in offered]),
        reliability=QoSReliabilityPolicy.RELIABLE if reliable
        else QoSReliabilityPolicy.BEST_EFFORT,
        durability=QoSDurabilityPolicy.TRANSIENT_LOCAL if latched
        else QoSDurabilityPolicy.VOLATILE)


def mcap_file_name(bag_dir):
    return os.path.basename(os.path.normpath(bag_dir)) + '_0.mcap'


class BagWriter:
    """Writes one bag: call add_topic once per topic, then write(), then close()."""

    def __init__(self, bag_dir):
        from mcap.writer import CompressionType
        from mcap_ros2.writer import Writer

        if os.path.exists(bag_dir):
            raise FileExistsError(f"Output folder '{bag_dir}' already exists.")
        os.makedirs(bag_dir)
        self.bag_dir = bag_dir
        self.file_name = mcap_file_name(bag_dir)
        self._handle = open(os.path.join(bag_dir, self.file_name), 'wb')
        # Uncompressed chunks: full-resolution clouds arrive faster than zstd packs
        # them on this 2-core machine (rosbag2's own "fastwrite" preset does the same).
        self._ros2 = Writer(self._handle, compression=CompressionType.NONE)
        self._mcap = self._ros2._writer  # raw CDR bytes go straight to the container
        self.topics = {}  # name -> {'type', 'qos', 'channel', 'count'}
        self.start_ns = self.end_ns = None
        self.flush()

    def add_topic(self, name, type_name, definition, offered_qos):
        schema = self._ros2.register_msgdef(type_name, definition)
        channel = self._mcap.register_channel(
            topic=name, message_encoding=SERIALIZATION_FORMAT, schema_id=schema.id,
            metadata={'offered_qos_profiles': yaml.safe_dump(offered_qos, sort_keys=False),
                      'topic_type_hash': ''})
        self.topics[name] = {'type': type_name, 'qos': offered_qos, 'channel': channel,
                             'count': 0}

    def write(self, topic, data, time_ns):
        entry = self.topics[topic]
        self._mcap.add_message(channel_id=entry['channel'], log_time=time_ns,
                               publish_time=time_ns, sequence=entry['count'], data=data)
        entry['count'] += 1
        self.start_ns = time_ns if self.start_ns is None else min(self.start_ns, time_ns)
        self.end_ns = time_ns if self.end_ns is None else max(self.end_ns, time_ns)

    def flush(self):
        """Make everything written so far survive the process: the open chunk goes to the
        file, and the metadata counts what the file holds."""
        self._mcap.flush()
        write_metadata(self.bag_dir, self.metadata())

    def close(self):
        self._ros2.finish()
        self._handle.close()
        write_metadata(self.bag_dir, self.metadata())

    def metadata(self):
        start = self.start_ns or 0
        duration = (self.end_ns - self.start_ns) if self.start_ns is not None else 0
        count = sum(t['count'] for t in self.topics.values())
        return {
            'version': METADATA_VERSION,
            'storage_identifier': STORAGE_ID,
            'duration': {'nanoseconds': duration},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': count,
            'topics_with_message_count': [
                {'topic_metadata': {'name': name, 'type': t['type'],
                                    'serialization_format': SERIALIZATION_FORMAT,
                                    'offered_qos_profiles': t['qos'],
                                    'type_description_hash': ''},
                 'message_count': t['count']}
                for name, t in self.topics.items()],
            'compression_format': '',
            'compression_mode': '',
            'relative_file_paths': [self.file_name],
            'files': [{'path': self.file_name,
                       'starting_time': {'nanoseconds_since_epoch': start},
                       'duration': {'nanoseconds': duration},
                       'message_count': count}],
            'custom_data': None,
            'ros_distro': ROS_DISTRO,
        }


def write_metadata(bag_dir, metadata):
    """Atomically: a reader (or a crash) sees the previous file or this one, never half."""
    handle, temporary = tempfile.mkstemp(dir=bag_dir, prefix='.' + METADATA_FILE)
    try:
        with os.fdopen(handle, 'w', encoding='utf-8') as stream:
            yaml.safe_dump({'rosbag2_bagfile_information': metadata}, stream, sort_keys=False,
                           default_flow_style=False)
        os.replace(temporary, os.path.join(bag_dir, METADATA_FILE))
    except BaseException:
        os.unlink(temporary)
        raise


def read_metadata(bag_dir):
    path = os.path.join(bag_dir, METADATA_FILE)
    if not os.path.isfile(path):
        raise FileNotFoundError(f"Could not find metadata in bag directory '{bag_dir}'")
    with open(path, encoding='utf-8') as handle:
        metadata = yaml.safe_load(handle)['rosbag2_bagfile_information']
    for entry in metadata['topics_with_message_count']:
        topic = entry['topic_metadata']
        # Versions before 9 hold the profiles as one YAML string.
        if isinstance(topic.get('offered_qos_profiles'), str):
            topic['offered_qos_profiles'] = yaml.safe_load(topic['offered_qos_profiles']) or []
    return metadata


class CutBag(Exception):
    """A bag file ends inside a record (its recorder was killed, or the file was cut)."""


def iter_messages(bag_dir, metadata, topics=None, on_cut=None):
    """(topic, CDR bytes, log time in ns) in recorded order, across the bag's files.

    A file without its summary (an unclosed or cut recording) is read front to back: its
    complete messages are yielded, then ``on_cut(file name, messages read)`` is called
    (or CutBag raised when there is no ``on_cut``).
    """
    from mcap.exceptions import McapError
    from mcap.reader import NonSeekingReader, make_reader

    # What the mcap library raises at a record cut short, by where the cut falls.
    truncated = (McapError, EOFError, ValueError, struct.error)

    for relative in metadata['relative_file_paths']:
        path = os.path.join(bag_dir, relative)
        with open(path, 'rb') as handle:
            reader = make_reader(handle)
            try:
                complete = reader.get_summary() is not None  # None: never closed
            except truncated:
                complete = False
            if complete:
                for _, channel, message in reader.iter_messages(topics=topics,
                                                                log_time_order=True):
                    yield channel.topic, message.data, message.log_time
                continue
            handle.seek(0)
            count = 0
            try:
                stream = NonSeekingReader(handle).iter_messages(topics=topics,
                                                                log_time_order=False)
                for _, channel, message in stream:
                    yield channel.topic, message.data, message.log_time
                    count += 1
            except truncated:
                pass  # the cut: everything before it has been yielded
            if on_cut is None:
                raise CutBag(f"{relative} ends early after {count} messages")
            on_cut(relative, count)
