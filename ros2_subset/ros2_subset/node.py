"""`ros2 node list | info`."""
import sys

from ._graph import (LIST_TIMEOUT, CliError, GraphNode, add_discovery_arguments,
                     is_hidden_name)

DESCRIPTION = 'Various node related sub-commands'


def add_verbs(subparsers):
    parser = subparsers.add_parser('list', help='Output a list of available nodes',
                                   description='Output a list of available nodes')
    parser.add_argument('-a', '--all', action='store_true',
                        help='Display all nodes even hidden ones')
    parser.add_argument('-c', '--count-nodes', action='store_true',
                        help='Only display the number of nodes discovered')
    add_discovery_arguments(parser, targeted=False)
    parser.set_defaults(_main=list_main)

    parser = subparsers.add_parser('info', help='Output information about a node',
                                   description='Output information about a node')
    parser.add_argument('node_name', help='Fully qualified node name to request information')
    parser.add_argument('--include-hidden', action='store_true',
                        help='Display hidden topics, services, and actions as well')
    add_discovery_arguments(parser, targeted=True)
    parser.set_defaults(_main=info_main)


def list_main(args):
    with GraphNode(args.spin_time) as graph:
        names = graph.settled(lambda: graph.node_names(include_hidden=args.all))
    if args.count_nodes:
        print(len(names))
        return 0
    if len(set(names)) != len(names):
        print('WARNING: Be aware that there are nodes in the graph that share an exact '
              'name, which can have unintended side effects.', file=sys.stderr)
    for name in names:
        print(name)
    return 0


_ACTION_SEPARATOR = '/_action/'


def _split_node_name(full_name):
    namespace, _, name = full_name.rpartition('/')
    return name, namespace or '/'


def _endpoints(graph, full_name, include_hidden):
    """The node's (subscribers, publishers, service servers, service clients,
    action servers, action clients), each a sorted list of (name, types)."""
    name, namespace = _split_node_name(full_name)
    node = graph.node

    def visible(pairs):
        return sorted((n, list(t)) for n, t in pairs if include_hidden or not is_hidden_name(n))

    def split_actions(pairs):
        # An action is its hidden /_action/ topics and services, shown under its own name.
        plain = [(n, t) for n, t in pairs if _ACTION_SEPARATOR not in n]
        actions = {n.split(_ACTION_SEPARATOR)[0]: [t[0].replace('_SendGoal', '')
                                                   .replace('/srv/', '/action/')]
                   for n, t in pairs if n.endswith(_ACTION_SEPARATOR + 'send_goal')}
        return plain, sorted(actions.items())

    servers, action_servers = split_actions(
        node.get_service_names_and_types_by_node(name, namespace))
    clients, action_clients = split_actions(
        node.get_client_names_and_types_by_node(name, namespace))
    return (visible(node.get_subscriber_names_and_types_by_node(name, namespace)),
            visible(node.get_publisher_names_and_types_by_node(name, namespace)),
            visible(servers), visible(clients), action_servers, action_clients)


def info_main(args):
    with GraphNode(args.spin_time) as graph:
        count = graph.wait_for(lambda: graph.node_names(include_hidden=True)
                               .count(args.node_name))
        if not count:
            raise CliError(f"Unable to find node '{args.node_name}'")
        if count > 1:
            print(f'There are {count} nodes in the graph with the exact name '
                  f'"{args.node_name}". You are seeing information about only one of them.',
                  file=sys.stderr)
        # The node's endpoints are discovered one by one: wait until they settle.
        sections = graph.settled(lambda: _endpoints(graph, args.node_name, args.include_hidden),
                                 timeout=min(args.spin_time, LIST_TIMEOUT))
    print(args.node_name)
    for title, entries in zip(('Subscribers', 'Publishers', 'Service Servers',
                               'Service Clients', 'Action Servers', 'Action Clients'),
                              sections):
        print(f'  {title}:')
        # ros2cli prints the entries with print(*lines, sep='\n'): an empty line if none.
        print('\n'.join(f'    {name}: {", ".join(types)}' for name, types in entries))
    return 0
