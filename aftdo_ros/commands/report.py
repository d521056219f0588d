"""``aftdo report BAG... --out DIR``: Markdown report with metrics, Table 3 and figures.

Writes ``DIR/report.md`` (metrics table; the paper's Table 3 beside ours for the
paper_a/paper_b scenarios), ``DIR/metrics.json`` and PNG figures like the
paper's Figs. 5-16, one line per bag.
"""
import json
import sys

from aftdo_ros.commands.output import add_json_flag
from aftdo_ros.utils import print_json


def add_parser(subparsers) -> None:
    """Register ``aftdo report``."""
    parser = subparsers.add_parser(
        'report', help='write a Markdown report with metrics and figures from bags',
        description='Read bags and write DIR/report.md with the metrics table (the paper\'s '
                    'Table 3 beside ours for paper_a/paper_b), DIR/metrics.json and PNG '
                    'figures (disturbance estimate vs truth, position, altitude, attitude, '
                    'errors, motor speeds), one line per bag.')
    parser.add_argument('bags', nargs='+', metavar='BAG', help='bag folder or .mcap file')
    parser.add_argument('--out', required=True, metavar='DIR', help='output folder')
    parser.add_argument('--title', default=None, help='report title')
    parser.add_argument('--namespace', default=None, metavar='NS',
                        help='vehicle namespace of the topics (default: any, one vehicle)')
    add_json_flag(parser, 'the report path and the metrics')
    parser.set_defaults(func=run)


def run(args) -> int:
    """Load the bags, write the report, print where it is; return 0."""
    from aftdo_ros.analysis import report, rundata   # numpy, numba: paid by this verb only
    runs = []
    for i, bag in enumerate(args.bags):
        print(f'aftdo report: reading {bag} ({i + 1}/{len(args.bags)})', file=sys.stderr)
        runs.append(rundata.load_run(bag, namespace=args.namespace))
        for note in runs[-1].info.get('_truncated', []):
            print(f'aftdo report: warning: {bag}: truncated file read up to the damage '
                  f'({note})', file=sys.stderr)
    path = report.write_report(runs, args.out, title=args.title)
    if args.json:
        print_json({'report': str(path),
                    'metrics': json.loads((path.parent / 'metrics.json').read_text())})
    else:
        print(f'report: {path}')
    return 0
