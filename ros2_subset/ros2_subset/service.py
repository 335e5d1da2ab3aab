"""`ros2 service list | type | call`."""
import time

import yaml

from ._graph import (CliError, GraphNode, absolute_name,
                     add_discovery_arguments, import_interface, is_hidden_name)
from ._msgyaml import set_message_fields

DESCRIPTION = 'Various service related sub-commands'


def add_verbs(subparsers):
    parser = subparsers.add_parser('list', help='Output a list of available services',
                                   description='Output a list of available services')
    parser.add_argument('-t', '--show-types', action='store_true',
                        help='Additionally show the service type')
    parser.add_argument('-c', '--count-services', action='store_true',
                        help='Only display the number of services discovered')
    parser.add_argument('--include-hidden-services', action='store_true',
                        help='Consider hidden services as well')
    add_discovery_arguments(parser, targeted=False)
    parser.set_defaults(_main=list_main)

    parser = subparsers.add_parser('type', help='Output a service\'s type',
                                   description='Output a service\'s type')
    parser.add_argument('service_name',
                        help="Name of the ROS service to get type (e.g. '/add_two_ints')")
    parser.add_argument('--include-hidden-services', action='store_true',
                        help='Consider hidden services as well')
    add_discovery_arguments(parser, targeted=True)
    parser.set_defaults(_main=type_main)

    parser = subparsers.add_parser('call', help='Call a service',
                                   description='Call a service')
    parser.add_argument('service_name',
                        help="Name of the ROS service to call to (e.g. '/add_two_ints')")
    parser.add_argument('service_type',
                        help="Type of the ROS service (e.g. 'std_srvs/srv/Empty')")
    parser.add_argument(
        'values', nargs='?', default='{}',
        help="Values to fill the service request with in YAML format (e.g. '{a: 1, b: 2}'), "
             'otherwise the service request will be published with default values')
    parser.add_argument('-r', '--rate', metavar='N', type=float,
                        help='Repeat the call at a specific rate in Hz')
    parser.add_argument('--timeout', type=float, default=None, metavar='SECONDS',
                        help='Give up waiting for the service or its response after this '
                             'long (not in the real ros2cli; default: wait forever)')
    parser.set_defaults(_main=call_main)


def _services(graph, include_hidden):
    pairs = graph.node.get_service_names_and_types()
    return sorted((name, list(types)) for name, types in pairs
                  if include_hidden or not is_hidden_name(name))


def list_main(args):
    with GraphNode(args.spin_time) as graph:
        services = graph.settled(lambda: _services(graph, args.include_hidden_services))
    if args.count_services:
        print(len(services))
        return 0
    for name, types in services:
        print(f"{name} [{', '.join(types)}]" if args.show_types else name)
    return 0


def type_main(args):
    service = absolute_name(args.service_name)
    with GraphNode(args.spin_time) as graph:
        types = graph.wait_for(lambda: dict(_services(graph, True)).get(service))
    if not types:
        raise CliError(f"Unknown service '{service}'")
    for type_name in types:
        print(type_name)
    return 0


def call_main(args):
    if args.rate is not None and args.rate <= 0:
        raise CliError('rate must be greater than zero')
    srv_class = import_interface(args.service_type, 'srv')
    if not hasattr(srv_class, 'Request') or not hasattr(srv_class, 'Response'):
        raise CliError('The passed type is not a service')
    request = srv_class.Request()
    try:
        set_message_fields(request, yaml.safe_load(args.values))
    except Exception as error:  # any bad value: reported as ros2cli does
        raise CliError(f'Failed to populate field: {error}') from None
    service = absolute_name(args.service_name)
    period = 1.0 / args.rate if args.rate else None
    with GraphNode() as graph:
        client = graph.node.create_client(srv_class, service)
        if not client.service_is_ready():
            print('waiting for service to become available...', flush=True)
            # Polled in short steps so that a Ctrl-C is honoured while waiting.
            deadline = None if args.timeout is None else time.monotonic() + args.timeout
            while not client.wait_for_service(timeout_sec=0.1):
                graph.check_interrupt()
                if deadline is not None and time.monotonic() > deadline:
                    raise CliError(f"Service '{service}' did not become available")
        while True:
            print(f'requester: making request: {request!r}\n', flush=True)
            last_call = time.monotonic()
            future = client.call_async(request)
            timeout = float('inf') if args.timeout is None else args.timeout
            if not graph.spin_until_future_complete(future, timeout):
                raise CliError('Exception while calling service: timed out waiting for '
                               'the response')
            if future.exception() is not None:
                raise CliError(f'Exception while calling service: {future.exception()!r}')
            print(f'response:\n{future.result()!r}\n', flush=True)
            if period is None:
                return 0
            graph.pause(max(0.0, last_call + period - time.monotonic()))
