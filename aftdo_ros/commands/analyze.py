"""``aftdo analyze BAG... [--json]``: the metrics of docs/metrics.md per bag.

With ``--json`` it prints one JSON object for one bag, a list for several (the
schema of ``aftdo sim --json``: :func:`aftdo_ros.core.metrics.compute_metrics`);
otherwise a readable table.
"""
import sys

from aftdo_ros.commands.output import add_json_flag
from aftdo_ros.utils import print_json


def add_parser(subparsers) -> None:
    """Register ``aftdo analyze``."""
    parser = subparsers.add_parser(
        'analyze', help='compute the metrics (overshoot, estimation error, recovery...) of bags',
        description='Read recorded bags (aftdo run, aftdo sim --out, recovered bags) and '
                    'print the metrics of docs/metrics.md for each: overshoot, fault '
                    'estimation error, recovery time, RMS error, tilt, saturation, loss of '
                    'control.')
    parser.add_argument('bags', nargs='+', metavar='BAG',
                        help='bag folder or .mcap file (several allowed)')
    add_json_flag(parser, 'the metrics (one object for one bag, a list for several)')
    parser.add_argument('--namespace', default=None, metavar='NS',
                        help='vehicle namespace of the topics (default: any, one vehicle)')
    parser.set_defaults(func=run)


def format_metrics(metrics: list) -> str:
    """A readable multi-run table: one column per bag, one row per metric."""
    from aftdo_ros.core.metrics import METRIC_KEYS   # numba: paid by this verb only
    from aftdo_ros.analysis.report import fmt

    skip = {'label', 'source', 'estimation_error_pct_per_channel', 'estimation_channels',
            'estimation_note'}
    rows = [('', [m.get('label') or '?' for m in metrics])]
    for key in METRIC_KEYS:
        if key in skip:
            continue
        cells = []
        for m in metrics:
            v = m.get(key)
            none = 'not recovered' if key.startswith('recovery') else 'n/a'
            cells.append(fmt(v, 0 if key == 'n_ticks' else 4, none))
        rows.append((key, cells))
    rows.append(('estimation_channels',
                 [','.join(m.get('estimation_channels') or []) or '-' for m in metrics]))
    rows.append(('estimation_note', [m.get('estimation_note') or '-' for m in metrics]))
    rows.append(('source', [m.get('source') or '-' for m in metrics]))
    width = max(len(k) for k, _ in rows)
    cols = [max(len(r[1][i]) for r in rows) for i in range(len(metrics))]
    return '\n'.join(
        (k.ljust(width) + '  ' + '  '.join(c.ljust(w) for c, w in zip(cells, cols))).rstrip()
        for k, cells in rows)


def run(args) -> int:
    """Analyze each bag; print JSON or a table; return 0."""
    from aftdo_ros.core.metrics import compute_metrics   # numba: paid by this verb only
    from aftdo_ros.analysis.rundata import load_run

    results = []
    for i, bag in enumerate(args.bags):
        if len(args.bags) > 1:
            print(f'aftdo analyze: reading {bag} ({i + 1}/{len(args.bags)})', file=sys.stderr)
        run = load_run(bag, namespace=args.namespace)
        for note in run.info.get('_truncated', []):
            print(f'aftdo analyze: warning: {bag}: truncated file read up to the damage '
                  f'({note}); `aftdo bag recover` makes it complete', file=sys.stderr)
        results.append(compute_metrics(run))
    if args.json:
        print_json(results[0] if len(results) == 1 else results)
    else:
        print(format_metrics(results))
    return 0
