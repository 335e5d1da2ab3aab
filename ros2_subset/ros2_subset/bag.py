"""`ros2 bag record | play | info`, in rosbag2's MCAP storage (see _rosbag2)."""
import datetime
import os
import sys
import time

from ._graph import (CliError, GraphNode, absolute_name, choose_qos, import_interface,
                     is_hidden_name)
from ._rosbag2 import (FLUSH_PERIOD, BagWriter, iter_messages, playback_qos, qos_to_dict,
                       read_metadata)

DESCRIPTION = 'Various rosbag related sub-commands'
#: How often `record -a` looks for topics that appeared since it started.
DISCOVERY_PERIOD = 0.5


def add_verbs(subparsers):
    parser = subparsers.add_parser('record', help='Record ROS data to a bag',
                                   description='Record ROS data to a bag')
    parser.add_argument('topics', nargs='*', default=[], metavar='TOPIC',
                        help='List of topics to record.')
    parser.add_argument('-a', '--all', action='store_true',
                        help='Record all topics (hidden ones only with '
                             '--include-hidden-topics).')
    parser.add_argument('-o', '--output',
                        help='Destination of the bagfile to create, defaults to a timestamped '
                             'folder in the current directory.')
    parser.add_argument('-s', '--storage', default='mcap', choices=['mcap'],
                        help='Storage identifier to be used, defaults to %(default)s.')
    parser.add_argument('--include-hidden-topics', action='store_true',
                        help='Record hidden topics as well (with -a).')
    parser.add_argument('-d', '--max-duration', dest='max_duration', type=float, default=None,
                        metavar='SECONDS',
                        help='Stop recording after this long (not in the real ros2cli, '
                             'where -d splits the bag; by default record until Ctrl-C)')
    parser.set_defaults(_main=record_main)

    parser = subparsers.add_parser('play', help='Play back ROS data from a bag',
                                   description='Play back ROS data from a bag')
    parser.add_argument('bag_path', help='Bag to open')
    parser.add_argument('-r', '--rate', type=float, default=1.0,
                        help='rate at which to play back messages. Valid range > 0.0.')
    parser.add_argument('-l', '--loop', action='store_true',
                        help='enables loop playback when playing a bagfile: it starts back '
                             'at the beginning on reaching the end and plays indefinitely.')
    parser.add_argument('--topics', nargs='+', default=None, metavar='TOPIC',
                        help='topics to replay, separated by space. If none specified, all '
                             'topics will be replayed.')
    parser.add_argument('--clock', type=float, nargs='?', const=40.0, default=0.0,
                        metavar='HZ',
                        help='Publish to /clock at a specific frequency in Hz, to act as a '
                             'ROS Time Source. Value must be positive. Defaults to not '
                             'publishing; 40 Hz if given without a value.')
    parser.add_argument('-d', '--delay', type=float, default=0.0, metavar='SECONDS',
                        help='Sleep duration before play (each loop), in s.')
    parser.add_argument('--wait-for-subscribers', type=float, default=0.0, metavar='SECONDS',
                        help='Before playing, wait up to this long until every topic has a '
                             'matched subscription: with no daemon, discovery takes up to '
                             'seconds (not in the real ros2cli; default: do not wait)')
    parser.set_defaults(_main=play_main)

    parser = subparsers.add_parser('info', help='Print information about a bag to the screen',
                                   description='Print information about a bag to the screen')
    parser.add_argument('bag_path', help='Bag to open')
    parser.set_defaults(_main=info_main)


# -- record -------------------------------------------------------------------------
def _default_output():
    return datetime.datetime.now().strftime('rosbag2_%Y_%m_%d-%H_%M_%S')


def _log(text):
    print(f'[INFO] [{time.time():.9f}] [rosbag2_recorder]: {text}', file=sys.stderr,
          flush=True)


class Recorder:
    def __init__(self, graph, writer, args):
        from .interface import message_definition

        self.graph, self.writer, self.args = graph, writer, args
        self.message_definition = message_definition
        self.wanted = {absolute_name(t) for t in args.topics}
        self.subscribed = set()

    def subscribe_new_topics(self):
        """Subscribe to every wanted topic that now has a publisher (and one type)."""

        for name, types in self.graph.node.get_topic_names_and_types():
            if name in self.subscribed or len(types) != 1:
                continue
            if self.args.all:
                if is_hidden_name(name) and not self.args.include_hidden_topics:
                    continue
            elif name not in self.wanted:
                continue
            # Match the publishers' QoS (a latched topic is recorded latched) and record
            # what they offer, which play restores.
            qos, publishers = choose_qos(self.graph, name, depth=100)
            if not publishers:
                continue
            type_name = types[0]
            msg_class = import_interface(type_name)
            try:
                definition = self.message_definition(type_name)
            except CliError as error:
                # As rosbag2 does: the messages are still worth keeping, and play needs
                # no definition; only tools decoding without the type miss it.
                _log(f"WARNING: no message definition for '{type_name}' ({error}); "
                     'recording it without one')
                definition = ''
            self.writer.add_topic(name, type_name, definition,
                                  [qos_to_dict(p.qos_profile) for p in publishers])
            # Raw: the CDR bytes go into the bag as they came, never deserialised.
            self.graph.node.create_subscription(
                msg_class, name, lambda data, topic=name: self.writer.write(
                    topic, data, time.time_ns()), qos, raw=True)
            self.subscribed.add(name)
            _log(f"Subscribed to topic '{name}'")

    def all_wanted_subscribed(self):
        return not self.args.all and self.wanted <= self.subscribed


def record_main(args):
    if not args.all and not args.topics:
        raise CliError('Need to specify at least one option out of --all (-a), or topics')
    bag_dir = args.output or _default_output()
    try:
        writer = BagWriter(bag_dir)
    except FileExistsError as error:
        raise CliError(str(error)) from None
    try:
        with GraphNode() as graph:
            recorder = Recorder(graph, writer, args)
            _log(f"Listening for topics... (bag '{bag_dir}')")
            _log('Recording...')
            start = time.monotonic()
            next_discovery = next_flush = start
            while args.max_duration is None or time.monotonic() - start < args.max_duration:
                now = time.monotonic()
                if now >= next_discovery and not recorder.all_wanted_subscribed():
                    recorder.subscribe_new_topics()
                    next_discovery = now + DISCOVERY_PERIOD
                if now >= next_flush:  # what a kill can lose: the last FLUSH_PERIOD
                    writer.flush()
                    next_flush = now + FLUSH_PERIOD
                graph.spin_once(0.05)
    except KeyboardInterrupt:
        pass  # Ctrl-C is how recording ends: the bag is closed below all the same
    finally:
        writer.close()
        _log('Recording stopped')
    return 0


# -- play ---------------------------------------------------------------------------
def _publishers(graph, metadata, topics):
    publishers = {}
    for entry in metadata['topics_with_message_count']:
        topic = entry['topic_metadata']
        if topics is not None and topic['name'] not in topics:
            continue
        publishers[topic['name']] = graph.node.create_publisher(
            import_interface(topic['type']), topic['name'],
            playback_qos(topic['offered_qos_profiles']))
    return publishers


def play_main(args):
    if not args.rate > 0:
        raise CliError('Invalid rate: must be positive')
    try:
        metadata = read_metadata(args.bag_path)
    except FileNotFoundError as error:
        raise CliError(str(error)) from None
    topics = [absolute_name(t) for t in args.topics] if args.topics else None
    with GraphNode() as graph:
        publishers = _publishers(graph, metadata, topics)
        clock = None
        if args.clock:
            from rosgraph_msgs.msg import Clock
            clock = graph.node.create_publisher(Clock, '/clock', 1)
        if args.wait_for_subscribers > 0:
            graph.wait_for(lambda: all(p.get_subscription_count() for p in publishers.values()),
                           args.wait_for_subscribers)
        while True:
            graph.pause(args.delay)
            _play_once(graph, args, metadata, publishers, clock)
            if not args.loop:
                break
        # Reliable messages still in flight when the node goes are lost: let them out.
        graph.pause(0.2)
    return 0


def _play_once(graph, args, metadata, publishers, clock):
    """Publish every message at its recorded offset from the start, scaled by the rate."""
    bag_start = metadata['starting_time']['nanoseconds_since_epoch']
    wall_start = time.monotonic()
    clock_period = 1.0 / args.clock if clock else None
    next_clock = wall_start

    def wait_until(bag_time_ns):
        nonlocal next_clock
        due = wall_start + (bag_time_ns - bag_start) * 1e-9 / args.rate
        while True:
            now = time.monotonic()
            if clock and next_clock <= now:
                _publish_clock(clock, bag_start + int((now - wall_start) * args.rate * 1e9))
                next_clock += clock_period
            if now >= due:
                return
            graph.pause(min(due - now, (next_clock - now) if clock else due - now, 0.05))

    def cut(file_name, count):
        print(f"[WARN] [rosbag2_player]: {file_name} ends early (its recording was killed or "
              f"the file cut): played the {count} complete messages before the cut",
              file=sys.stderr, flush=True)

    for topic, data, log_time in iter_messages(args.bag_path, metadata, list(publishers),
                                               on_cut=cut):
        wait_until(log_time)
        publishers[topic].publish(data)  # bytes: published as they were recorded


def _publish_clock(publisher, time_ns):
    from rosgraph_msgs.msg import Clock
    msg = Clock()
    msg.clock.sec, msg.clock.nanosec = divmod(time_ns, 1_000_000_000)
    publisher.publish(msg)


# -- info ---------------------------------------------------------------------------
def _size_text(num_bytes):
    for unit in ('B', 'KiB', 'MiB', 'GiB'):
        if num_bytes < 1024 or unit == 'GiB':
            return f'{num_bytes:.1f} {unit}' if unit != 'B' else f'{num_bytes} B'
        num_bytes /= 1024


def _time_text(nanoseconds):
    stamp = datetime.datetime.fromtimestamp(nanoseconds * 1e-9)
    return (f"{stamp.strftime('%b %d %Y %H:%M:%S')}.{nanoseconds % 1_000_000_000:09d} "
            f'({nanoseconds * 1e-9:.9f})')


def info_main(args):
    """The layout of rosbag2's `ros2 bag info`."""
    try:
        metadata = read_metadata(args.bag_path)
    except FileNotFoundError as error:
        raise CliError(str(error)) from None
    files = metadata['relative_file_paths']
    size = sum(os.path.getsize(os.path.join(args.bag_path, f)) for f in files)
    start = metadata['starting_time']['nanoseconds_since_epoch']
    duration = metadata['duration']['nanoseconds']
    topics = metadata['topics_with_message_count']
    print()
    print(f'Files:             {files[0]}')
    for name in files[1:]:
        print(f'                   {name}')
    print(f'Bag size:          {_size_text(size)}')
    print(f"Storage id:        {metadata['storage_identifier']}")
    print(f"ROS Distro:        {metadata.get('ros_distro', 'unknown')}")
    print(f'Duration:          {duration * 1e-9:.9f}s')
    print(f'Start:             {_time_text(start)}')
    print(f'End:               {_time_text(start + duration)}')
    print(f"Messages:          {metadata['message_count']}")
    lines = [f"Topic: {t['topic_metadata']['name']} | Type: {t['topic_metadata']['type']} | "
             f"Count: {t['message_count']} | Serialization Format: "
             f"{t['topic_metadata']['serialization_format']}" for t in topics]
    print('Topic information: ' + ('\n                   '.join(lines) if lines else ''))
    print('Service:           0')
    print('Service information: ')
    return 0
