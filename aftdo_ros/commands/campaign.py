"""``aftdo campaign SPEC.yaml --out DIR``: run a campaign of many offline flights on Dask.

SPEC is a campaign file (``config/campaigns/<name>.yaml`` by name, or a path;
format in ``aftdo_ros.campaign.spec`` and docs/campaigns.md). The file is
validated, and every run expanded, before any cluster starts. Without
``--scheduler`` the runs go to a LocalCluster of ``--workers`` single-threaded
processes on 127.0.0.1; with ``--scheduler tcp://HOST:8786`` (or a scheduler
file) to an existing cluster. Results, report and bags land in DIR; a killed
campaign continues with ``--resume``.
"""
from pathlib import Path
import sys

from aftdo_ros.commands.output import add_json_flag
from aftdo_ros.core import paths
from aftdo_ros.utils import print_json


def add_parser(subparsers) -> None:
    """Register ``aftdo campaign``."""
    p = subparsers.add_parser(
        'campaign', help='run a campaign (sweep / Monte Carlo) of offline flights on Dask',
        description='Run every flight of a campaign file on a Dask cluster and write one '
                    'row per run (Parquet and CSV), the report and the selected bags.')
    p.add_argument('spec', help='campaign name (config/campaigns) or YAML path')
    p.add_argument('--out', required=True, metavar='DIR', help='output folder')
    p.add_argument('--scheduler', default=None, metavar='ADDRESS',
                   help='existing Dask scheduler (tcp://host:8786 or a scheduler file); '
                        'default: a LocalCluster on 127.0.0.1')
    p.add_argument('--workers', type=int, default=None, metavar='N',
                   help='LocalCluster worker processes (default: one per core)')
    p.add_argument('--resume', action='store_true',
                   help='continue a campaign in DIR: skip the runs already done')
    p.add_argument('--no-dashboard', action='store_true', help='no Dask dashboard')
    p.add_argument('--no-report', action='store_true', help='no Markdown/PNG report')
    p.add_argument('--no-progress', action='store_true', help='no progress bar')
    p.add_argument('--dry-run', action='store_true',
                   help='validate and count the runs, run nothing')
    add_json_flag(p, 'the outcome (runs, resumed, raised, lost control, files)')
    p.set_defaults(func=run)


def run(args) -> int:
    """Validate, run, summarise; return 0 (1 when some run raised, 2 on bad input)."""
    from aftdo_ros.campaign import engine, spec   # numba, Dask: paid by this verb only
    camp = spec.load_campaign(args.spec)
    if args.workers is not None and args.workers < 1:
        raise ValueError('--workers: must be >= 1')
    print(f'campaign {camp.name}: {camp.n_samples} samples x {len(camp.controllers)} '
          f'controllers = {camp.n_runs} runs (base scenario {camp.scenario})',
          file=sys.stderr)
    if args.dry_run:
        if args.json:
            print_json({'campaign': camp.name, 'runs': camp.n_runs, 'dry_run': True})
        return 0
    text = Path(paths.resolve('campaigns', args.spec)).read_text()
    res = engine.run_campaign(camp, args.out, scheduler=args.scheduler, workers=args.workers,
                              resume=args.resume, progress=False if args.no_progress else None,
                              dashboard=not args.no_dashboard, report=not args.no_report,
                              source_text=text)
    df = res['table']
    if args.json:
        print_json({'campaign': camp.name, 'ran': res['ran'], 'resumed': res['skipped'],
                    'raised': res['failed'], 'lost_control': res['lost'], 'rows': len(df),
                    'wall_s': res['wall_s'], 'table': Path(args.out) / 'results.parquet',
                    'report': res['report']})
        return 1 if res['failed'] else 0
    print(f"campaign {camp.name}: {res['ran']} runs in {res['wall_s']:.1f} s "
          f"({res['skipped']} resumed), {res['failed']} raised, {res['lost']} lost control; "
          f"{len(df)} rows in {Path(args.out) / 'results.parquet'} and results.csv"
          + (f"; report {res['report']}" if res['report'] else ''))
    return 1 if res['failed'] else 0
