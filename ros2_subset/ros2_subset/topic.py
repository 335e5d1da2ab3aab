"""`ros2 topic list | echo | hz | bw | info | pub`."""
import math
import sys
import time

from ._graph import (LIST_TIMEOUT, CliError, GraphNode, absolute_name,
                     add_discovery_arguments, add_qos_arguments, choose_qos,
                     import_interface)
from ._msgyaml import DEFAULT_TRUNCATE_LENGTH, dump_yaml, set_message_fields, to_plain

DESCRIPTION = 'Various topic related sub-commands'
DEFAULT_WINDOW_SIZE = 10000
DEFAULT_BW_WINDOW_SIZE = 100
#: Longest wait of `pub` for its subscribers to acknowledge the last reliable message.
ACK_WAIT_S = 5.0


def _non_negative_int(text):
    import argparse
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value < 0:
        raise argparse.ArgumentTypeError('value must be non-negative integer')
    return value


def _positive_int(text):
    import argparse
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value <= 0:
        raise argparse.ArgumentTypeError('value must be a positive integer')
    return value


def _positive_float(text):
    import argparse
    try:
        value = float(text)
    except ValueError:
        value = 0.0
    if not value > 0:
        raise argparse.ArgumentTypeError('value must be positive')
    return value


def add_verbs(subparsers):
    parser = subparsers.add_parser('list', help='Output a list of available topics',
                                   description='Output a list of available topics')
    parser.add_argument('-t', '--show-types', action='store_true',
                        help='Additionally show the topic type')
    parser.add_argument('-c', '--count-topics', action='store_true',
                        help='Only display the number of topics discovered')
    parser.add_argument('--include-hidden-topics', action='store_true',
                        help='Consider hidden topics as well')
    add_discovery_arguments(parser, targeted=False)
    parser.set_defaults(_main=list_main)

    parser = subparsers.add_parser('echo', help='Output messages from a topic',
                                   description='Output messages from a topic')
    parser.add_argument('topic_name',
                        help="Name of the ROS topic to listen to (e.g. '/chatter')")
    parser.add_argument('message_type', nargs='?',
                        help="Type of the ROS message (e.g. 'std_msgs/msg/String')")
    add_qos_arguments(parser)
    parser.add_argument('--once', action='store_true',
                        help='Print the first message received and then exit')
    parser.add_argument('--field', type=str, default=None,
                        help="Echo a selected field of a message (e.g. 'header.stamp')")
    parser.add_argument(
        '--full-length', '-f', action='store_true',
        help='Output all elements of arrays and all characters of strings and bytes')
    parser.add_argument(
        '--truncate-length', '-l', type=_non_negative_int, default=DEFAULT_TRUNCATE_LENGTH,
        help='Strings and bytes longer than this are cut short with "...", arrays '
             'longer than this are summarised as with --no-arr (default: %(default)s)')
    parser.add_argument('--no-arr', action='store_true',
                        help="Don't print array fields of messages, only their type and length")
    parser.add_argument('--no-str', action='store_true',
                        help="Don't print string fields of messages, only their length")
    add_discovery_arguments(parser, targeted=True)
    parser.set_defaults(_main=echo_main)

    parser = subparsers.add_parser(
        'hz', help='Print the average receiving rate to screen',
        description='Print the average receiving rate to screen.\n\nnote:\n'
                    '  This rate reflects the receiving rate on subscription, which might '
                    'be affected by platform resources and QoS configuration, and may not '
                    "exactly match the publisher's rate.")
    parser.add_argument('topic_name',
                        help="Name of the ROS topic to listen to (e.g. '/chatter')")
    parser.add_argument(
        '--window', '-w', dest='window_size', type=_positive_int, default=DEFAULT_WINDOW_SIZE,
        metavar='WINDOW',
        help='window size, in # of messages, for calculating rate (default: %(default)s)')
    parser.add_argument('--filter', dest='filter_expr', default=None, metavar='EXPR',
                        help='only measure messages matching the specified Python '
                             'expression (the message is `m`)')
    parser.add_argument('--wall-time', action='store_true',
                        help='Accepted for compatibility; rates are always measured on '
                             'the wall clock here')
    parser.add_argument('--count', '-n', type=_positive_int, default=None, metavar='N',
                        help='Exit after printing N rate reports (not in the real ros2cli)')
    add_qos_arguments(parser)
    add_discovery_arguments(parser, targeted=True)
    parser.set_defaults(_main=hz_main)

    parser = subparsers.add_parser('bw', help='Display bandwidth used by topic',
                                   description='Display bandwidth used by topic')
    parser.add_argument('topic', help='Topic name to monitor for bandwidth utilization')
    parser.add_argument(
        '--window', '-w', type=_positive_int, default=DEFAULT_BW_WINDOW_SIZE, metavar='WINDOW',
        help='maximum window size, in # of messages, for calculating rate '
             '(default: %(default)s)')
    parser.add_argument('--count', '-n', type=_positive_int, default=None, metavar='N',
                        help='Exit after printing N reports (not in the real ros2cli)')
    add_discovery_arguments(parser, targeted=True)
    parser.set_defaults(_main=bw_main)

    parser = subparsers.add_parser('pub', help='Publish a message to a topic',
                                   description='Publish a message to a topic')
    parser.add_argument('topic_name',
                        help="Name of the ROS topic to publish to (e.g. '/chatter')")
    parser.add_argument('message_type',
                        help="Type of the ROS message (e.g. 'std_msgs/String')")
    parser.add_argument(
        'values', nargs='?', default='{}',
        help='Values to fill the message with in YAML format (e.g. "data: Hello World"), '
             'otherwise the message will be published with default values')
    parser.add_argument('-r', '--rate', metavar='N', type=_positive_float, default=1.0,
                        help='Publishing rate in Hz (default: 1)')
    parser.add_argument('-p', '--print', metavar='N', type=int, default=1,
                        help='Only print every N-th published message (default: 1)')
    times = parser.add_mutually_exclusive_group()
    times.add_argument('-1', '--once', action='store_true',
                       help='Publish one message and exit')
    times.add_argument('-t', '--times', type=_non_negative_int, default=0,
                       help='Publish this number of times and then exit')
    parser.add_argument(
        '-w', '--wait-matching-subscriptions', type=_non_negative_int, default=None,
        help='Wait until finding the specified number of matching subscriptions. Defaults '
             'to 1 when using "-1"/"--once"/"--times", otherwise defaults to 0.')
    parser.add_argument(
        '--max-wait-time-secs', type=_positive_float, default=None,
        help='This sets the maximum wait time in seconds if --wait-matching-subscriptions '
             'is set. By default, this is not set, meaning it waits forever.')
    parser.add_argument(
        '--keep-alive', metavar='N', type=_positive_float, default=0.1,
        help='Keep publishing node alive for N seconds after the last msg (default: 0.1)')
    parser.add_argument('--qos-reliability', choices=['reliable', 'best_effort'],
                        default='reliable',
                        help='Quality of service reliability setting to publish with '
                             '(default: %(default)s)')
    parser.add_argument('--qos-durability', choices=['transient_local', 'volatile'],
                        default='volatile',
                        help='Quality of service durability setting to publish with '
                             '(default: %(default)s)')
    parser.add_argument('--qos-depth', type=_positive_int, default=1, metavar='N',
                        help='Queue size setting to publish with (default: %(default)s)')
    parser.set_defaults(_main=pub_main)

    parser = subparsers.add_parser('info', help='Print information about a topic',
                                   description='Print information about a topic')
    parser.add_argument('topic_name',
                        help="Name of the ROS topic to get info (e.g. '/chatter')")
    parser.add_argument('--verbose', '-v', action='store_true',
                        help='Prints detailed information like the node name, node '
                             'namespace, topic type, GUID and QoS Profile of the '
                             'publishers and subscribers to this topic')
    add_discovery_arguments(parser, targeted=True)
    parser.set_defaults(_main=info_main)


# -- list -----------------------------------------------------------------------
def list_main(args):
    with GraphNode(args.spin_time) as graph:
        topics = graph.settled(
            lambda: graph.topic_names_and_types(args.include_hidden_topics))
    if args.count_topics:
        print(len(topics))
        return 0
    for name, types in topics:
        if args.show_types:
            print(f"{name} [{', '.join(types)}]")
        else:
            print(name)
    return 0


# -- shared by echo and hz --------------------------------------------------------
def _resolve_type(graph, topic, message_type):
    if message_type is not None:
        return import_interface(message_type)
    types = graph.wait_for_topic_types(topic)
    if not types:
        print(f'WARNING: topic [{topic}] does not appear to be published yet',
              file=sys.stderr)
        raise CliError('Could not determine the type for the passed topic')
    if len(types) > 1:
        raise CliError(f"Cannot echo topic '{topic}', as it contains more than one type: "
                       f"[{', '.join(types)}]")
    return import_interface(types[0])


def _subscription_qos(graph, topic, args):
    """Wait for a publisher (so its QoS can be matched), then pick the QoS."""
    if args.qos_reliability is None or args.qos_durability is None:
        if not graph.wait_for(lambda: graph.node.count_publishers(topic)):
            print(f'WARNING: topic [{topic}] does not appear to be published yet',
                  file=sys.stderr)
            while not graph.node.count_publishers(topic):
                graph.pause(0.1)
    profile, _ = choose_qos(graph, topic, reliability=args.qos_reliability,
                            durability=args.qos_durability, depth=args.qos_depth,
                            history=args.qos_history)
    return profile


# -- echo -------------------------------------------------------------------------
def _select_field(msg, path):
    value, field_type = msg, None
    for part in path.split('.'):
        fields = type(value).get_fields_and_field_types() \
            if hasattr(type(value), 'get_fields_and_field_types') else {}
        if part not in fields:
            raise CliError(f"Invalid field '{path}': '{part}' is not a field of "
                           f"'{type(value).__name__}'")
        value, field_type = getattr(value, part), fields[part]
    return value, field_type


def _format_echo(msg, args):
    truncate_length = None if args.full_length else args.truncate_length
    value, field_type = msg, None
    if args.field:
        value, field_type = _select_field(msg, args.field)
    plain = to_plain(value, field_type, truncate_length=truncate_length,
                     no_arr=args.no_arr, no_str=args.no_str)
    if isinstance(plain, (dict, list)):
        return dump_yaml(plain)
    text = dump_yaml(plain)
    return text[:-len('...\n')] if text.endswith('\n...\n') else text


def echo_main(args):
    topic = absolute_name(args.topic_name)
    with GraphNode(args.spin_time) as graph:
        msg_class = _resolve_type(graph, topic, args.message_type)
        if args.field:  # fail early on a bad field name
            _select_field(msg_class(), args.field)
        qos = _subscription_qos(graph, topic, args)
        received = []

        def on_message(msg):
            if args.once and received:
                return
            received.append(True)
            sys.stdout.write(_format_echo(msg, args) + '---\n')
            sys.stdout.flush()

        graph.node.create_subscription(msg_class, topic, on_message, qos)
        while not (args.once and received):
            graph.spin_once(0.1)
    return 0


# -- hz ---------------------------------------------------------------------------
class RateMeter:
    """Arrival intervals over a sliding window, reported about once a second."""

    def __init__(self, window_size):
        self.window_size = window_size
        self.intervals = []
        self.last_arrival = None
        self.last_report = None

    def add(self, now_ns):
        if self.last_arrival is not None:
            self.intervals.append(now_ns - self.last_arrival)
            if len(self.intervals) > self.window_size:
                del self.intervals[0]
        self.last_arrival = now_ns

    def report(self):
        """The report line, or None if there is nothing new to say yet."""
        if not self.intervals:
            return None
        if self.last_report is None:
            self.last_report = self.last_arrival
            return None
        if self.last_arrival < self.last_report + 1_000_000_000:
            return None
        self.last_report = self.last_arrival
        n = len(self.intervals)
        mean = sum(self.intervals) / n
        rate = 1e9 / mean if mean > 0 else 0.0
        std_dev = math.sqrt(sum((x - mean) ** 2 for x in self.intervals) / n)
        return ('average rate: %.3f\n\tmin: %.3fs max: %.3fs std dev: %.5fs window: %s'
                % (rate, min(self.intervals) * 1e-9, max(self.intervals) * 1e-9,
                   std_dev * 1e-9, n))


def hz_main(args):
    topic = absolute_name(args.topic_name)
    accept = None
    if args.filter_expr:
        code = compile(args.filter_expr, '<filter>', 'eval')

        def accept(m):
            return eval(code, {}, {'m': m})

    with GraphNode(args.spin_time) as graph:
        msg_class = _resolve_type(graph, topic, None)
        qos = _subscription_qos(graph, topic, args)
        meter = RateMeter(args.window_size)

        def on_message(msg):
            if accept is None or accept(msg):
                meter.add(time.monotonic_ns())

        # Without a filter the bytes are never deserialised: cheap for big clouds.
        graph.node.create_subscription(msg_class, topic, on_message, qos,
                                       raw=accept is None)
        reports = 0
        while args.count is None or reports < args.count:
            graph.spin_once(0.1)
            line = meter.report()
            if line:
                print(line, flush=True)
                reports += 1
    return 0


# -- bw ---------------------------------------------------------------------------
def _size_text(num_bytes, unit):
    if unit == 'B':
        return f'{num_bytes:.0f} B'
    return f'{num_bytes / (1000 if unit == "KB" else 1e6):.2f} {unit}'


class BandwidthMeter:
    """Message sizes and arrival times over a sliding window, as ros2cli's `bw`."""

    def __init__(self, window_size):
        self.window_size = window_size
        self.times, self.sizes = [], []

    def add(self, now, size):
        self.times.append(now)
        self.sizes.append(size)
        if len(self.times) > self.window_size:
            del self.times[0], self.sizes[0]

    def report(self, now):
        """The two report lines, or None before two messages have arrived."""
        if len(self.times) < 2 or now <= self.times[0]:
            return None
        total, n = sum(self.sizes), len(self.sizes)
        rate = total / (now - self.times[0])
        # One unit for every figure, chosen by the rate, as ros2cli does.
        unit = 'B' if rate < 1000 else 'KB' if rate < 1e6 else 'MB'
        bw, mean, smallest, largest = (_size_text(v, unit) for v in
                                       (rate, total / n, min(self.sizes), max(self.sizes)))
        return (f'{bw}/s from {n} messages\n\tMessage size mean: {mean} min: {smallest} '
                f'max: {largest}')


def bw_main(args):
    topic = absolute_name(args.topic)
    with GraphNode(args.spin_time) as graph:
        msg_class = _resolve_type(graph, topic, None)
        meter = BandwidthMeter(args.window)
        # ros2cli's `bw` subscribes best-effort, with which large clouds never arrive over
        # Fast DDS (DESIGN.md): this one is reliable when every publisher is.
        qos, _ = choose_qos(graph, topic, depth=10)
        # Raw: the size is that of the serialised message, and nothing is deserialised.
        graph.node.create_subscription(
            msg_class, topic, lambda data: meter.add(time.monotonic(), len(data)), qos,
            raw=True)
        print(f'Subscribed to [{topic}]', flush=True)
        reports, next_report = 0, time.monotonic() + 1.0
        while args.count is None or reports < args.count:
            graph.spin_once(0.1)
            now = time.monotonic()
            if now >= next_report:
                next_report += 1.0
                line = meter.report(now)
                if line:
                    print(line, flush=True)
                    reports += 1
    return 0


# -- pub --------------------------------------------------------------------------
def pub_main(args):
    import yaml
    from rclpy.duration import Duration
    from rclpy.qos import QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy

    msg_class = import_interface(args.message_type)
    values = yaml.safe_load(args.values)
    if not isinstance(values, dict):
        raise CliError('The passed value needs to be a dictionary in YAML format')
    msg = msg_class()
    try:
        set_message_fields(msg, values)
    except Exception as error:
        raise CliError(f'Failed to populate field: {error}') from None
    times = 1 if args.once else args.times
    wait_for = args.wait_matching_subscriptions
    if wait_for is None:
        wait_for = 1 if times else 0
    qos = QoSProfile(
        depth=args.qos_depth,
        reliability=QoSReliabilityPolicy.RELIABLE if args.qos_reliability == 'reliable'
        else QoSReliabilityPolicy.BEST_EFFORT,
        durability=QoSDurabilityPolicy.TRANSIENT_LOCAL
        if args.qos_durability == 'transient_local' else QoSDurabilityPolicy.VOLATILE)
    topic = absolute_name(args.topic_name)
    with GraphNode() as graph:
        publisher = graph.node.create_publisher(msg_class, topic, qos)
        if wait_for:
            print(f'Waiting for at least {wait_for} matching subscription(s)...', flush=True)
            timeout = args.max_wait_time_secs
            if not graph.wait_for(lambda: publisher.get_subscription_count() >= wait_for,
                                  float('inf') if timeout is None else timeout):
                raise CliError(f'Timed out waiting for subscribers: {wait_for} expected, '
                               f'{publisher.get_subscription_count()} found')
        print('publisher: beginning loop', flush=True)
        count, period = 0, 1.0 / args.rate
        next_publish = time.monotonic()
        while times == 0 or count < times:
            graph.pause(max(0.0, next_publish - time.monotonic()))
            next_publish += period
            count += 1
            if args.print and count % args.print == 0:
                print(f'publishing #{count}: {msg!r}\n', flush=True)
            publisher.publish(msg)
        if qos.reliability == QoSReliabilityPolicy.RELIABLE:
            # A subscriber this publisher has matched may not have matched the publisher
            # yet (on a busy machine, for longer than the keep-alive): it would drop the
            # message as from an unknown writer. A reliable writer repeats it until every
            # matched reader has acknowledged it; wait for that, within a bound.
            publisher.wait_for_all_acked(Duration(seconds=ACK_WAIT_S))
        # Give the last message time to reach the wire before the node goes.
        graph.pause(args.keep_alive)
    return 0


# -- info -------------------------------------------------------------------------
def info_main(args):
    topic = absolute_name(args.topic_name)
    with GraphNode(args.spin_time) as graph:
        if not graph.wait_for_topic_types(topic):
            raise CliError(f"Unknown topic '{topic}'")
        node = graph.node
        types, publishers, subscriptions = graph.settled(lambda: (
            graph.topic_types(topic), node.get_publishers_info_by_topic(topic),
            node.get_subscriptions_info_by_topic(topic)),
            timeout=min(args.spin_time, LIST_TIMEOUT))
    end = '\n\n' if args.verbose else '\n'
    print('Type: %s' % (types[0] if len(types) == 1 else types), end=end)
    print('Publisher count: %d' % len(publishers), end=end)
    if args.verbose:
        for info in publishers:
            print(info, end=end)
    print('Subscription count: %d' % len(subscriptions), end=end)
    if args.verbose:
        for info in subscriptions:
            print(info, end=end)
    return 0
