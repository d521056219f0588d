"""The ``aftdo`` command line: one entry point, one module per subcommand.

Each subcommand lives in ``aftdo_ros/commands/<name>.py`` and defines
``add_parser(subparsers)``, which registers an ``argparse`` sub-parser whose
``func`` default takes the parsed namespace and returns an exit code
(:mod:`aftdo_ros.commands.status`: the codes and the one-line errors).
"""
import argparse
import importlib
import sys

from aftdo_ros import __version__
from aftdo_ros.commands.status import guard

# Order shown in --help.
COMMANDS = ['sim', 'run', 'campaign', 'analyze', 'report', 'compare', 'tune', 'fault', 'goto',
            'bag', 'bench']


def build_parser() -> argparse.ArgumentParser:
    """Return the top-level parser with every available subcommand."""
    parser = argparse.ArgumentParser(
        prog='aftdo',
        description='Fault-tolerant quadrotor control: simulate, run the ROS 2 node '
                    'graph, record, analyze and compare controllers.')
    parser.add_argument('--version', action='version', version=f'aftdo {__version__}')
    sub = parser.add_subparsers(dest='command', metavar='COMMAND')
    sub.required = True
    for name in COMMANDS:
        try:
            module = importlib.import_module(f'aftdo_ros.commands.{name}')
        except ModuleNotFoundError as exc:
            if exc.name == f'aftdo_ros.commands.{name}':
                continue  # subcommand not part of this build
            raise
        module.add_parser(sub)
    return parser


def main(argv=None) -> int:
    """Run the ``aftdo`` command line; return the process exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    # exit codes and the one-line error convention: aftdo_ros/commands/status.py
    return guard(args.command, lambda: args.func(args))


if __name__ == '__main__':
    sys.exit(main())
