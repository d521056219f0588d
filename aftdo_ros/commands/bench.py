"""``aftdo bench NAME``: run one of the package's benchmarks and print its figures.

Each benchmark is ``aftdo_ros/bench/<name>.py`` with ``main(argv) -> int``;
extra arguments after the name go to it (``aftdo bench sim -- --help``).
"""
import argparse
import importlib
import pkgutil

import aftdo_ros.bench


def available() -> list:
    """Return the names of the benchmarks in this build."""
    return sorted(m.name for m in pkgutil.iter_modules(aftdo_ros.bench.__path__)
                  if not m.name.startswith('_'))


def add_parser(subparsers) -> None:
    """Register ``aftdo bench``."""
    names = available()
    parser = subparsers.add_parser(
        'bench', help='run a benchmark (' + ', '.join(names) + ')',
        description='Run a benchmark and print its figures (medians and ratios '
                    'measured side by side in one run).')
    parser.add_argument('name', choices=names, help='which benchmark')
    parser.add_argument('args', nargs=argparse.REMAINDER,
                        help='arguments passed to the benchmark (see aftdo bench NAME --help)')
    parser.set_defaults(func=run)


def run(args) -> int:
    """Run the chosen benchmark."""
    module = importlib.import_module(f'aftdo_ros.bench.{args.name}')
    rest = [a for a in args.args if a != '--']
    return int(module.main(rest) or 0)
