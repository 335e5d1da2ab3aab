"""`ros2 run <package> <executable> [args...]`: find it under <prefix>/lib/<package>/ and exec."""
import argparse
import os
import shlex
import sys

from ._ament import package_prefixes
from ._graph import CliError

DESCRIPTION = 'Run a package specific executable'


def add_arguments(parser):
    parser.add_argument(
        '--prefix',
        help='Prefix command, which should go before the executable. Command must be '
             "wrapped in quotes if it contains spaces (e.g. --prefix 'gdb -ex run --args').")
    parser.add_argument('package_name', help='Name of the ROS package')
    parser.add_argument('executable_name', help='Name of the executable')
    parser.add_argument('argv', nargs=argparse.REMAINDER,
                        help='Pass arbitrary arguments to the executable')
    parser.set_defaults(_main=run_main)


def _executables(prefix, package, name):
    """Executable files called `name` anywhere under <prefix>/lib/<package>/."""
    found = []
    for directory, subdirectories, files in os.walk(os.path.join(prefix, 'lib', package)):
        subdirectories[:] = sorted(d for d in subdirectories if not d.startswith('.'))
        if name in files:
            path = os.path.join(directory, name)
            if os.access(path, os.X_OK):
                found.append(path)
    return found


def find_executable(package, name):
    prefixes = package_prefixes(package, accept_lib_dir=True)
    if not prefixes:
        raise CliError(f"Package '{package}' not found")
    for prefix in prefixes:
        found = _executables(prefix, package, name)
        if len(found) > 1:
            raise CliError('Multiple executables found:' + ''.join(f'\n- {p}' for p in found))
        if found:
            return found[0]
    raise CliError('No executable found')


def run_main(args):
    path = find_executable(args.package_name, args.executable_name)
    command = (shlex.split(args.prefix) if args.prefix else []) + [path] + list(args.argv)
    sys.stdout.flush()
    sys.stderr.flush()
    try:
        os.execvp(command[0], command)  # signals and the exit code are the child's own
    except OSError as error:
        raise CliError(f'Failed to run {command[0]}: {error}') from None
