"""`ros2 param list | get | set | dump | describe`, through the nodes' rcl_interfaces services."""
import sys

from ._graph import (LIST_TIMEOUT, CliError, GraphNode, absolute_name,
                     add_discovery_arguments)

DESCRIPTION = 'Various param related sub-commands'
SERVICE_TIMEOUT = 5.0

_TYPE_NAMES = {
    0: 'not set', 1: 'boolean', 2: 'integer', 3: 'double', 4: 'string',
    5: 'byte array', 6: 'boolean array', 7: 'integer array', 8: 'double array',
    9: 'string array',
}
# ParameterType -> (label printed by `ros2 param get`, ParameterValue field)
_VALUE_FIELDS = {
    1: ('Boolean value is:', 'bool_value'),
    2: ('Integer value is:', 'integer_value'),
    3: ('Double value is:', 'double_value'),
    4: ('String value is:', 'string_value'),
    5: ('Byte values are:', 'byte_array_value'),
    6: ('Boolean values are:', 'bool_array_value'),
    7: ('Integer values are:', 'integer_array_value'),
    8: ('Double values are:', 'double_array_value'),
    9: ('String values are:', 'string_array_value'),
}


def add_verbs(subparsers):
    parser = subparsers.add_parser('list', help='Output a list of available parameters',
                                   description='Output a list of available parameters')
    parser.add_argument('node_name', nargs='?', help='Name of the ROS node')
    parser.add_argument('--include-hidden-nodes', action='store_true',
                        help='Consider hidden nodes as well')
    parser.add_argument('--param-prefixes', nargs='+', default=[],
                        help='Only list parameters with the provided prefixes')
    parser.add_argument('--param-type', action='store_true',
                        help='Print parameter types with parameter names')
    add_discovery_arguments(parser, targeted=True)
    parser.set_defaults(_main=list_main)

    parser = subparsers.add_parser('get', help='Get parameter', description='Get parameter')
    parser.add_argument('node_name', help='Name of the ROS node')
    parser.add_argument('parameter_name', help='Name of the parameter')
    parser.add_argument('--include-hidden-nodes', action='store_true',
                        help='Consider hidden nodes as well')
    parser.add_argument('--hide-type', action='store_true', help='Hide the type information')
    add_discovery_arguments(parser, targeted=True)
    parser.set_defaults(_main=get_main)

    parser = subparsers.add_parser(
        'set', help='Set parameter',
        description='Set parameter. The value is read as YAML to choose its type '
                    "(e.g. 1 is an integer, 1.0 a double, '[1, 2]' an integer array, "
                    'anything else a string).')
    parser.add_argument('node_name', help='Name of the ROS node')
    parser.add_argument('params_and_values', nargs='+', metavar='name value',
                        help='Parameter name and value pair(s): name value [name value ...]')
    parser.add_argument('--include-hidden-nodes', action='store_true',
                        help='Consider hidden nodes as well')
    add_discovery_arguments(parser, targeted=True)
    parser.set_defaults(_main=set_main)

    parser = subparsers.add_parser(
        'dump', help='Show all of the parameters of a node in a YAML file format',
        description='Show all of the parameters of a node in a YAML file format (a params '
                    'file that --ros-args --params-file loads back)')
    parser.add_argument('node_name', help='Name of the ROS node')
    parser.add_argument('--include-hidden-nodes', action='store_true',
                        help='Consider hidden nodes as well')
    add_discovery_arguments(parser, targeted=True)
    parser.set_defaults(_main=dump_main)

    parser = subparsers.add_parser(
        'describe', help='Show descriptive information about declared parameters',
        description='Show descriptive information about declared parameters')
    parser.add_argument('node_name', help='Name of the ROS node')
    parser.add_argument('parameter_names', nargs='+', help='Names of the parameters')
    parser.add_argument('--include-hidden-nodes', action='store_true',
                        help='Consider hidden nodes as well')
    add_discovery_arguments(parser, targeted=True)
    parser.set_defaults(_main=describe_main)


def _call(graph, srv_type, service_name, request):
    client = graph.node.create_client(srv_type, service_name)
    try:
        if not client.wait_for_service(timeout_sec=SERVICE_TIMEOUT):
            raise CliError('Wait for service timed out')
        future = client.call_async(request)
        if not graph.spin_until_future_complete(future, SERVICE_TIMEOUT):
            raise CliError(f"Exception while calling service of node '{service_name}': "
                           'timed out waiting for the response')
        if future.exception() is not None:
            raise CliError(f"Exception while calling service of node '{service_name}': "
                           f'{future.exception()}')
        return future.result()
    finally:
        graph.node.destroy_client(client)


def _require_node(graph, node_name):
    full_name = absolute_name(node_name)
    if not graph.wait_for_node(full_name):
        raise CliError('Node not found')
    return full_name


# -- list -------------------------------------------------------------------------
def _list_one(graph, full_name, args, show_header):
    from rcl_interfaces.srv import DescribeParameters, ListParameters

    request = ListParameters.Request()
    request.prefixes = list(args.param_prefixes)
    response = _call(graph, ListParameters, f'{full_name}/list_parameters', request)
    names = sorted(response.result.names)
    types = {}
    if args.param_type and names:
        described = _call(graph, DescribeParameters, f'{full_name}/describe_parameters',
                          DescribeParameters.Request(names=names))
        types = {d.name: _TYPE_NAMES.get(d.type, 'unknown') for d in described.descriptors}
    if show_header:
        print(f'{full_name}:')
    for name in names:
        if args.param_type:
            print(f'  {name} (type: {types.get(name, "unknown")})')
        else:
            print(f'  {name}')


def list_main(args):
    with GraphNode(args.spin_time) as graph:
        if args.node_name:
            _list_one(graph, _require_node(graph, args.node_name), args, show_header=False)
            return 0
        nodes = graph.settled(lambda: (graph.node_names(args.include_hidden_nodes),
                                       graph.service_names()),
                              timeout=min(args.spin_time, LIST_TIMEOUT))[0]
        services = graph.service_names()
        status = 0
        for full_name in nodes:
            if f'{full_name}/list_parameters' not in services:
                continue
            try:
                _list_one(graph, full_name, args, show_header=True)
            except CliError as error:
                print(error, file=sys.stderr)
                status = 1
        return status


# -- get --------------------------------------------------------------------------
def get_main(args):
    from rcl_interfaces.srv import GetParameters

    with GraphNode(args.spin_time) as graph:
        full_name = _require_node(graph, args.node_name)
        response = _call(graph, GetParameters, f'{full_name}/get_parameters',
                         GetParameters.Request(names=[args.parameter_name]))
    if not response.values:
        raise CliError('Parameter not set')
    value = response.values[0]
    if value.type == 0:
        print('Parameter not set.')
        return 0
    if value.type not in _VALUE_FIELDS:
        raise CliError(f"Unknown parameter type '{value.type}'")
    label, field = _VALUE_FIELDS[value.type]
    if args.hide_type:
        print(getattr(value, field))
    else:
        print(label, getattr(value, field))
    return 0


# -- set --------------------------------------------------------------------------
def set_main(args):
    from rcl_interfaces.msg import Parameter
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import get_parameter_value

    words = args.params_and_values
    if len(words) % 2:
        raise CliError('Parameters must be provided as name/value pairs: '
                       f'name value [name value ...]. Got {len(words)} argument(s).')
    pairs = list(zip(words[::2], words[1::2]))
    parameters = [Parameter(name=name, value=get_parameter_value(string_value=text))
                  for name, text in pairs]
    with GraphNode(args.spin_time) as graph:
        full_name = _require_node(graph, args.node_name)
        response = _call(graph, SetParameters, f'{full_name}/set_parameters',
                         SetParameters.Request(parameters=parameters))
    status = 0
    for (name, _), result in zip(pairs, response.results):
        if result.successful:
            text, stream = 'Set parameter successful', sys.stdout
        else:
            text, stream, status = 'Setting parameter failed', sys.stderr, 1
        if result.reason:
            text += ': ' + result.reason
        print(f'{name}: {text}' if len(pairs) > 1 else text, file=stream)
    return status


# -- dump -------------------------------------------------------------------------
def _plain_value(value):
    """A ParameterValue as the Python value a params file holds."""
    if value.type not in _VALUE_FIELDS:
        return None
    plain = getattr(value, _VALUE_FIELDS[value.type][1])
    if value.type >= 5:  # the array types come as array.array, numpy arrays or lists
        return plain.tolist() if hasattr(plain, 'tolist') else list(plain)
    return plain


def _nest(tree, dotted_name, value):
    """'a.b.c' -> tree['a']['b']['c'], the nesting params files use for dotted names."""
    *parents, leaf = dotted_name.split('.')
    for part in parents:
        tree = tree.setdefault(part, {})
    tree[leaf] = value


def dump_main(args):
    import yaml
    from rcl_interfaces.srv import GetParameters, ListParameters

    with GraphNode(args.spin_time) as graph:
        full_name = _require_node(graph, args.node_name)
        names = sorted(_call(graph, ListParameters, f'{full_name}/list_parameters',
                             ListParameters.Request()).result.names)
        values = _call(graph, GetParameters, f'{full_name}/get_parameters',
                       GetParameters.Request(names=names)).values if names else []
    parameters = {}
    for name, value in zip(names, values):
        _nest(parameters, name, _plain_value(value))
    # Keyed by the node's full name, which --params-file matches as well as its plain name.
    print(yaml.safe_dump({full_name: {'ros__parameters': parameters}},
                         default_flow_style=False))
    return 0


# -- describe -----------------------------------------------------------------------
def describe_main(args):
    from rcl_interfaces.srv import DescribeParameters

    with GraphNode(args.spin_time) as graph:
        full_name = _require_node(graph, args.node_name)
        response = _call(graph, DescribeParameters, f'{full_name}/describe_parameters',
                         DescribeParameters.Request(names=list(args.parameter_names)))
    for descriptor in response.descriptors:
        print('Parameter name:', descriptor.name)
        print('  Type:', _TYPE_NAMES.get(descriptor.type, 'unknown'))
        if descriptor.description:
            print('  Description:', descriptor.description)
        print('  Constraints:')
        if descriptor.read_only:
            print('    Read only: true')
        ranges = list(descriptor.floating_point_range) + list(descriptor.integer_range)
        if ranges:
            print('    Min value:', ranges[0].from_value)
            print('    Max value:', ranges[0].to_value)
            if ranges[0].step:
                print('    Step:', ranges[0].step)
        if descriptor.additional_constraints:
            print('    Additional constraints:', descriptor.additional_constraints)
    return 0
