"""`ros2`: the subset of ROS 2's ros2cli that pr2_perception's users need.

The real ros2cli cannot be installed into the plain venv this project runs
from, so this module provides `ros2 run`, `ros2 topic list/echo/hz/bw/info/pub`,
`ros2 node list/info`, `ros2 param list/get/set/dump/describe`,
`ros2 service list/type/call`, `ros2 bag record/play/info` and
`ros2 interface show` with the real tool's syntax and output.  When the real ros2cli is importable it is used
instead.
"""
import argparse
import importlib.util
import os
import sys

from ._graph import CliError

PROG = 'ros2'
COMMANDS_METAVAR = 'Call `ros2 <command> -h` for more detailed usage.'
DESCRIPTION = (
    'ros2 is an extensible command-line tool for ROS 2.\n\n'
    'This is the pr2_perception subset of ros2cli: only the commands and verbs\n'
    'below, with the real tool\'s syntax and output, for the venv where ROS 2 is\n'
    'installed from wheels and the real ros2cli cannot be. A full ROS 2\n'
    "installation's own ros2cli takes precedence: scripts/setup.sh does not\n"
    'install this command when it finds one, and this command hands over to\n'
    'ros2cli whenever its Python can import it.')
SUBSET_ONLY_ENV = 'PR2_PERCEPTION_ROS2CLI_SUBSET'  # set to 1 to never hand over


def _commands():
    from . import bag, interface, node, param, run, service, topic
    return {'bag': bag, 'interface': interface, 'node': node, 'param': param, 'run': run,
            'service': service, 'topic': topic}


def _listing(entries):
    """The 'Commands:' section text, laid out like ros2cli's."""
    width = max(len(name) for name in entries)
    return '\n'.join(f'{name:<{width}}  {text}' for name, text in entries.items())


def build_parser():
    modules = _commands()
    parser = argparse.ArgumentParser(
        prog=PROG, description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = parser.add_subparsers(
        title='Commands', dest='_command', metavar=COMMANDS_METAVAR,
        description=_listing({name: m.DESCRIPTION for name, m in modules.items()}))
    for name, module in modules.items():
        command = commands.add_parser(
            name, description=module.DESCRIPTION,
            formatter_class=argparse.RawDescriptionHelpFormatter)
        if hasattr(module, 'add_verbs'):
            verbs = command.add_subparsers(
                title='Commands', dest='_verb',
                metavar=f'Call `ros2 {name} <command> -h` for more detailed usage.')
            module.add_verbs(verbs)
            # List the verbs like ros2cli does: as the section's text, once.
            listing = _listing({action.dest: action.help for action in
                                sorted(verbs._choices_actions, key=lambda a: a.dest)})
            verbs._choices_actions.clear()
            for group in command._action_groups:
                if group.title == 'Commands':
                    group.description = listing
            command.set_defaults(_help=command.print_help)
        else:
            module.add_arguments(command)
    parser.set_defaults(_help=parser.print_help)
    return parser


def _real_ros2cli():
    """ros2cli's own entry point if this Python can import it, else None."""
    if os.environ.get(SUBSET_ONLY_ENV) or importlib.util.find_spec('ros2cli') is None:
        return None
    try:
        from ros2cli.cli import main as real_main
    except Exception:  # a broken or foreign ros2cli: keep to the subset
        return None
    return real_main


def main(argv=None):
    """Run one `ros2` command line; returns the exit code."""
    real_main = _real_ros2cli()
    if real_main is not None:
        return real_main()
    args = build_parser().parse_args(sys.argv[1:] if argv is None else argv)
    if not hasattr(args, '_main'):
        args._help()
        return 0
    try:
        return args._main(args) or 0
    except CliError as error:
        print(error, file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        # The reader went away (`ros2 topic echo ... | head`): stop quietly.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
