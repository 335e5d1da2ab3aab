"""The short-lived node every graph-facing verb uses, and what it asks the graph.

There is no ros2 daemon here, so each invocation joins the graph afresh and
waits briefly for discovery: until what it looks for shows up (targeted
look-ups) or until the graph stops changing (listings).  Measured on this
machine (Fast DDS, localhost), another process's endpoints show up after
0.05 s to 3.2 s, in steps of about a second (once in a CI run, more than 3 s:
Fast DDS re-announces a participant every 3 s, so a missed first announcement
costs up to one period), hence the generous waits.
"""
import importlib
import os
import signal
import threading
import time

# rclpy is imported lazily so that `ros2 run`, `ros2 interface` and --help
# start without loading the middleware.

#: How long a targeted look-up (a topic, a node) waits before giving up.
DISCOVERY_TIMEOUT = 5.0
#: Longest wait of a listing; it ends sooner once it has seen another node
#: and the graph has then been quiet for SETTLE_TIME (and MIN_LIST_WAIT passed).
LIST_TIMEOUT = 5.0
MIN_LIST_WAIT = 1.0
SETTLE_TIME = 1.0
POLL_PERIOD = 0.05


class CliError(Exception):
    """A failure to report as `message` on stderr, with exit code 1."""


def add_discovery_arguments(parser, *, targeted):
    default = DISCOVERY_TIMEOUT if targeted else LIST_TIMEOUT
    parser.add_argument(
        '--spin-time', type=float, default=default, metavar='SECONDS',
        help='Longest time to wait for discovery (there is no daemon here; '
             'default: %(default)s)')
    parser.add_argument(
        '--no-daemon', action='store_true',
        help='Accepted for compatibility; this subset never uses a daemon')


def absolute_name(name):
    """ros2cli resolves names given without a leading slash in the root namespace."""
    if not name:
        return name
    return name if name.startswith('/') else '/' + name


def is_hidden_name(full_name):
    return any(part.startswith('_') for part in full_name.split('/') if part)


def import_interface(type_name, kind='msg'):
    """'sensor_msgs/msg/PointCloud2' (or 'sensor_msgs/PointCloud2') -> the class."""
    parts = type_name.split('/')
    if len(parts) == 2:
        parts = [parts[0], kind, parts[1]]
    if len(parts) != 3 or not all(parts) or parts[1] != kind:
        raise CliError('The passed message type is invalid')
    package, _, name = parts
    try:
        module = importlib.import_module(f'{package}.{kind}')
        return getattr(module, name)
    except (ImportError, AttributeError):
        raise CliError(f"The message type '{type_name}' is invalid") from None


class GraphNode:
    """Context manager: an rclpy context and a hidden node on it."""

    def __init__(self, spin_time=DISCOVERY_TIMEOUT):
        self.spin_time = spin_time
        self.context = None
        self.node = None
        self.executor = None
        self.interrupted = False
        self._previous_sigint = None

    def __enter__(self):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions

        self._catch_sigint()
        self.context = rclpy.Context()
        # rclpy's own handlers stay out: Ctrl-C is ours (see _catch_sigint).
        rclpy.init(args=[], context=self.context,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node(
            f'_ros2cli_{os.getpid()}', context=self.context,
            start_parameter_services=False, enable_rosout=False)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        return self

    def __exit__(self, exc_type, exc, traceback):
        try:
            if self.executor is not None:
                self.executor.shutdown(timeout_sec=0)
            if self.node is not None:
                self.node.destroy_node()
        finally:
            if self.context is not None and self.context.ok():
                self.context.try_shutdown()
            if self._previous_sigint is not None:
                signal.signal(signal.SIGINT, self._previous_sigint)
        if exc_type is None:
            self.check_interrupt()  # a Ctrl-C after the last check still counts
        return False

    # -- Ctrl-C ---------------------------------------------------------------
    def _catch_sigint(self):
        """Make SIGINT only take note; check_interrupt() raises KeyboardInterrupt.

        Python's default handler raises KeyboardInterrupt in whatever Python code
        runs when the signal is handled, and with rclpy that can be code whose
        exceptions never reach us: Future.__del__, which runs each time a finished
        message task is dropped (Python prints "Exception ignored" and carries on,
        so `ros2 topic echo` never stops), or the message class's __init__ called
        from take_message's C conversion (the interrupt comes out as a RuntimeError
        with a traceback).  Raising it ourselves, between spins, loses nothing.
        """
        if threading.current_thread() is threading.main_thread():
            self._previous_sigint = signal.signal(signal.SIGINT, self._note_sigint)

    def _note_sigint(self, signum, frame):
        self.interrupted = True

    def check_interrupt(self):
        if self.interrupted:
            raise KeyboardInterrupt

    def pause(self, seconds):
        """time.sleep for the waiting loops, which then honour a Ctrl-C."""
        time.sleep(seconds)
        self.check_interrupt()

    # -- spinning -----------------------------------------------------------
    def spin_once(self, timeout_sec=POLL_PERIOD):
        self.executor.spin_once(timeout_sec=timeout_sec)
        self.check_interrupt()

    def spin_until_future_complete(self, future, timeout_sec):
        deadline = time.monotonic() + timeout_sec
        while not future.done() and time.monotonic() < deadline:
            self.spin_once(min(0.1, max(0.0, deadline - time.monotonic())))
        return future.done()

    # -- waiting for discovery ----------------------------------------------
    def wait_for(self, probe, timeout=None):
        """Poll `probe()` until it returns something truthy or `timeout` passes."""
        timeout = self.spin_time if timeout is None else timeout
        deadline = time.monotonic() + timeout
        while True:
            found = probe()
            if found or time.monotonic() >= deadline:
                return found
            self.pause(POLL_PERIOD)

    def settled(self, snapshot, timeout=None):
        """`snapshot()` once the graph has been quiet for a while.

        Waits the whole `timeout` (spin_time by default) while no node but
        this one has been discovered: an empty graph is rarer than a slow
        discovery.
        """
        timeout = self.spin_time if timeout is None else timeout
        start = time.monotonic()
        last = snapshot()
        last_change = start
        while True:
            now = time.monotonic()
            if now - start >= timeout:
                return last
            if (now - start >= MIN_LIST_WAIT and now - last_change >= SETTLE_TIME
                    and self.sees_other_nodes()):
                return last
            self.pause(POLL_PERIOD)
            current = snapshot()
            if current != last:
                last, last_change = current, time.monotonic()

    def sees_other_nodes(self):
        own = (self.node.get_name(), self.node.get_namespace())
        return any(pair != own for pair in self.node.get_node_names_and_namespaces())

    # -- graph queries ---------------------------------------------------------
    def topic_names_and_types(self, include_hidden=False):
        pairs = self.node.get_topic_names_and_types()
        if not include_hidden:
            pairs = [(n, t) for n, t in pairs if not is_hidden_name(n)]
        return sorted((n, list(t)) for n, t in pairs)

    def topic_types(self, topic):
        for name, types in self.node.get_topic_names_and_types():
            if name == topic:
                return list(types)
        return []

    def wait_for_topic_types(self, topic, timeout=None):
        return self.wait_for(lambda: self.topic_types(topic), timeout)

    def node_names(self, include_hidden=False):
        names = []
        for name, namespace in self.node.get_node_names_and_namespaces():
            full = namespace.rstrip('/') + '/' + name
            if include_hidden or not is_hidden_name(full):
                names.append(full)
        return sorted(names)

    def wait_for_node(self, full_name, timeout=None):
        return self.wait_for(lambda: full_name in self.node_names(include_hidden=True),
                             timeout)

    def service_names(self):
        return {name for name, _ in self.node.get_service_names_and_types()}


def choose_qos(graph, topic, *, reliability=None, durability=None, depth=5,
               history='keep_last'):
    """A subscription QoS that matches the topic's publishers.

    Reliable only if every publisher is reliable (large clouds never arrive
    best-effort over Fast DDS); transient-local only if every publisher is.
    Explicit choices win.  Returns (profile, publisher infos).
    """
    from rclpy.qos import (QoSDurabilityPolicy, QoSHistoryPolicy, QoSProfile,
                           QoSReliabilityPolicy)

    publishers = graph.node.get_publishers_info_by_topic(topic)
    if reliability is None:
        all_reliable = publishers and all(
            p.qos_profile.reliability == QoSReliabilityPolicy.RELIABLE for p in publishers)
        reliability = 'reliable' if all_reliable else 'best_effort'
    if durability is None:
        all_latched = publishers and all(
            p.qos_profile.durability == QoSDurabilityPolicy.TRANSIENT_LOCAL
            for p in publishers)
        durability = 'transient_local' if all_latched else 'volatile'
    profile = QoSProfile(
        depth=depth,
        history=QoSHistoryPolicy.KEEP_ALL if history == 'keep_all'
        else QoSHistoryPolicy.KEEP_LAST,
        reliability=QoSReliabilityPolicy.RELIABLE if reliability == 'reliable'
        else QoSReliabilityPolicy.BEST_EFFORT,
        durability=QoSDurabilityPolicy.TRANSIENT_LOCAL if durability == 'transient_local'
        else QoSDurabilityPolicy.VOLATILE,
    )
    return profile, publishers


def add_qos_arguments(parser):
    parser.add_argument(
        '--qos-reliability', choices=['reliable', 'best_effort'],
        help='Quality of service reliability setting to subscribe with (default: '
             'reliable if every publisher is reliable, else best_effort)')
    parser.add_argument(
        '--qos-durability', choices=['transient_local', 'volatile'],
        help='Quality of service durability setting to subscribe with (default: '
             'transient_local if every publisher is, else volatile)')
    parser.add_argument(
        '--qos-depth', type=int, default=5, metavar='N',
        help='Queue size setting to subscribe with (default: %(default)s)')
    parser.add_argument(
        '--qos-history', choices=['keep_last', 'keep_all'], default='keep_last',
        help='History of samples setting to subscribe with (default: %(default)s)')
