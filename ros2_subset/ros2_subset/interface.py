"""`ros2 interface show`: the .msg/.srv/.action text, nested types expanded."""
import os
import re
import sys

from ._ament import PackageNotFound, package_prefixes
from ._graph import CliError

DESCRIPTION = 'Show information about ROS interfaces'

_PRIMITIVES = {
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
    'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring',
}
_SEPARATORS = {'---'}
_EXTENSIONS = {'msg': 'msg', 'srv': 'srv', 'action': 'action'}


def add_verbs(subparsers):
    parser = subparsers.add_parser('show', help='Output the interface definition',
                                   description='Output the interface definition')
    comments = parser.add_mutually_exclusive_group()
    comments.add_argument('--all-comments', action='store_true',
                          help='Show all comments, including for nested interface '
                               'definitions')
    comments.add_argument('--no-comments', action='store_true',
                          help='Show no comments or whitespace')
    parser.add_argument(
        'type',
        help="Show an interface definition (e.g. 'std_msgs/msg/String'). Passing '-' "
             "reads the argument from stdin (e.g. 'ros2 topic type /chatter | "
             "ros2 interface show -').")
    parser.set_defaults(_main=show_main)


def interface_path(identifier):
    parts = identifier.split('/')
    if len(parts) != 3 or not all(parts):
        raise CliError(f"Invalid name '{identifier}'. Expected three parts separated by '/'")
    package, kind, name = parts
    if kind not in _EXTENSIONS:
        raise CliError(f"Invalid name '{identifier}'. The middle part must be one of "
                       f"{sorted(_EXTENSIONS)}")
    found = package_prefixes(package)
    if not found:
        raise CliError(str(PackageNotFound(package)))
    for prefix in found:
        path = os.path.join(prefix, 'share', package, kind, f'{name}.{_EXTENSIONS[kind]}')
        if os.path.isfile(path):
            return path
    expected = os.path.join(found[0], 'share', package, kind, f'{name}.{_EXTENSIONS[kind]}')
    raise CliError(f"Could not find the interface '{expected}'")


def _split_comment(line):
    """(definition part, has a comment) of one line; '#' inside quotes is kept."""
    quote = None
    for index, char in enumerate(line):
        if quote:
            if char == quote:
                quote = None
        elif char in '\'"':
            quote = char
        elif char == '#':
            return line[:index].rstrip(), True
    return line.rstrip(), False


def nested_type(definition, package):
    """'geometry_msgs/Point[] points' -> 'geometry_msgs/msg/Point'; None for primitives."""
    if not definition or definition in _SEPARATORS:
        return None
    type_token = definition.split()[0]
    base = re.split(r'[\[<]', type_token, maxsplit=1)[0]
    if base in _PRIMITIVES:
        return None
    if '/' in base:
        nested_package, name = base.split('/', 1)
    elif base == 'Header':
        nested_package, name = 'std_msgs', 'Header'
    else:
        nested_package, name = package, base
    return f'{nested_package}/msg/{name}'


def show(identifier, *, comments, nested_comments, depth=0, out=sys.stdout):
    package = identifier.split('/')[0]
    with open(interface_path(identifier), encoding='utf-8') as handle:
        lines = [line.rstrip() for line in handle]
    indent = '\t' * depth
    for line in lines:
        definition, has_comment = _split_comment(line)
        if comments:
            text = line
        elif not definition:
            continue  # blank or comment-only line
        else:
            text = definition.strip() if has_comment else line
        out.write(f'{indent}{text}\n' if text else '\n')
        inner = nested_type(definition.strip(), package)
        if inner:
            show(inner, comments=nested_comments, nested_comments=nested_comments,
                 depth=depth + 1, out=out)


#: What separates the definitions in a `ros2msg` schema (rosbag2's message
#: definition encoding): a line of 80 '=' and one naming the type.
DEFINITION_SEPARATOR = '=' * 80


def message_definition(identifier):
    """The complete `ros2msg` definition of a message type, as rosbag2 embeds it.

    The type's own .msg text first, then every type it uses (recursively, each
    once) after a separator line and a `MSG: package/msg/Name` line.
    """
    parts, queue, seen = [], [identifier], {identifier}
    while queue:
        current = queue.pop(0)
        with open(interface_path(current), encoding='utf-8') as handle:
            text = handle.read()
        parts.append(text if current == identifier
                     else f'{DEFINITION_SEPARATOR}\nMSG: {current}\n{text}')
        package = current.split('/')[0]
        for line in text.splitlines():
            inner = nested_type(_split_comment(line)[0].strip(), package)
            if inner and inner not in seen:
                seen.add(inner)
                queue.append(inner)
    return '\n'.join(part.rstrip('\n') for part in parts) + '\n'


def show_main(args):
    identifier = args.type
    if identifier == '-':
        if sys.stdin.isatty():
            raise CliError('expected stdin pipe')
        identifier = sys.stdin.readline().strip()
        if not identifier:
            raise CliError('the passed value is empty')
    show(identifier, comments=args.all_comments or not args.no_comments,
         nested_comments=args.all_comments)
    return 0
