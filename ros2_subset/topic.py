"""`ros2 topic list | echo | hz | info`."""
import math
import sys
import time

from ._graph import (LIST_TIMEOUT, CliError, GraphNode, absolute_name,
                     add_discovery_arguments, add_qos_arguments, choose_qos,
                     import_interface)
from ._msgyaml import DEFAULT_TRUNCATE_LENGTH, dump_yaml, to_plain

DESCRIPTION = 'Various topic related sub-commands'
DEFAULT_WINDOW_SIZE = 10000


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
