"""`ros2 node list`."""
import sys

from ._graph import GraphNode, add_discovery_arguments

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
