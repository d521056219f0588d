"""``aftdo compare SCENARIO --controllers aftdo,smc,adrc --out DIR``: Table 3, reproduced.

Runs the scenario once per controller (through the ROS 2 node graph by
default, lockstep sim time; ``--offline`` uses the offline simulator), keeps
each bag in ``DIR/<controller>/bag``, writes ``DIR/report.md`` with figures,
and prints the Table 3 comparison (our rows beside the paper's). Progress goes
to stderr.
"""
import sys

from aftdo_ros.analysis.paper import is_paper_scenario
from aftdo_ros.commands.output import add_force_flag, add_json_flag
from aftdo_ros.commands.sim import add_benchmark_args
from aftdo_ros.commands.status import lost_control_text, outcome_code

from aftdo_ros.core.registry import MODES
from aftdo_ros.utils import print_json


def add_parser(subparsers) -> None:
    """Register ``aftdo compare``."""
    parser = subparsers.add_parser(
        'compare', help='run a scenario with several controllers and compare them (Table 3)',
        description='Run SCENARIO once per controller (node graph by default, or --offline), '
                    'keep each bag in DIR/<controller>/bag, write DIR/report.md with the '
                    'metrics, the paper\'s Table 3 beside ours and figures, and print the '
                    'comparison.')
    parser.add_argument('scenario', metavar='SCENARIO',
                        help='scenario name (paper_a, paper_b, ...) or YAML file')
    parser.add_argument('--controllers', default='aftdo,smc,adrc',
                        help='comma-separated controller families (default aftdo,smc,adrc)')
    parser.add_argument('--offline', action='store_true',
                        help='use the offline simulator instead of the ROS 2 node graph')
    parser.add_argument('--mode', choices=MODES, default='lockstep',
                        help='graph time mode (default lockstep; ignored with --offline)')
    parser.add_argument('--seed', type=int, default=None,
                        help='seed override (the first seed of --seeds)')
    parser.add_argument('--seeds', type=int, default=10, metavar='N',
                        help='also fly N seeds offline (common random numbers) and report '
                             'the median and 10-90 %% range of every metric (default 10; '
                             '0: only the one run per controller)')
    parser.add_argument('--robustness', action='store_true',
                        help='add the robustness curve: per controller the highest noise '
                             'scale (1, 2, 3, 4, 6, 8) at which no seed loses control')
    parser.add_argument('--ablation', action='store_true',
                        help='with --offline: also fly the ablation, law x observer x '
                             'estimator (every family with its own, the AFTDO and no '
                             'observer, estimator shared and none, noise x1 and x2) over '
                             'the --seeds seeds; writes DIR/ablation.json and a report '
                             'section (docs/ablation.md)')
    parser.add_argument('--preset', default=None, help='vehicle preset override (paper, '
                                                       'realistic or a YAML file)')
    parser.add_argument('--duration', type=float, default=None, metavar='S',
                        help='duration override, s of sim time')
    add_benchmark_args(parser)
    parser.add_argument('--out', required=True, metavar='DIR', help='output folder')
    add_force_flag(parser, 'existing DIR/<controller> run folders')
    add_json_flag(parser, 'the report path, bags, metrics and failed runs (the table goes to '
                          'stderr)')
    parser.add_argument('--timeout', type=float, default=None, metavar='S',
                        help='wall-clock limit per graph run, s')
    parser.add_argument('--title', default=None, help='report title')
    parser.add_argument('--separate', action='store_true',
                        help='graph runs with one process per node (default: the five graph '
                             'nodes composed in one process, aftdo run --compose: the same '
                             'messages bit for bit, faster)')
    parser.set_defaults(func=run)


def run(args) -> int:
    """Run the comparison; print the table and the report path; return the exit code.

    0; 3 when a controller's flight lost control (one ``<controller>: lost
    control at t = ... s (reason)`` line each); 1 when a run failed.
    """
    from aftdo_ros.analysis.seeds import ROBUSTNESS_SCALES   # numba: paid by this verb only
    from aftdo_ros.comparison import compare

    res = compare(args.scenario, args.controllers, args.out, offline=args.offline,
                  mode=args.mode, seed=args.seed, preset=args.preset, duration=args.duration,
                  force=args.force, timeout=args.timeout, title=args.title,
                  noise_scale=args.noise_scale, model=args.model,
                  estimator=args.estimator, seeds=args.seeds,
                  robustness_scales=ROBUSTNESS_SCALES if args.robustness else None,
                  compose=not args.separate, ablation=args.ablation)
    out = sys.stderr if args.json else sys.stdout
    print(res.table, file=out)
    if not any(is_paper_scenario(m.get('scenario')) for m in res.metrics):
        print('(paper columns: the paper\'s Table 3, for its own scenario at t_f = 8.5 s)',
              file=out)
    print('recovery: s after the fault, 0.05 m band; paper recovery times converted from '
          'absolute (t_f = 8.5 s)', file=out)
    print(f'report: {res.report}', file=out)
    if res.ablation is not None:
        print(f'ablation: {res.ablation}', file=out)
    lost = []
    for m in res.metrics:
        text = lost_control_text(m)
        if text:
            lost.append(f'{m.get("controller")}: {text}')
    for line in lost:
        print(f'aftdo compare: {line}', file=out)
    if args.json:
        print_json({'report': res.report, 'bags': res.bags, 'metrics': res.metrics,
                    'failed': res.failed, 'lost_control': lost, 'ablation': res.ablation})
    if res.failed:
        print(f'aftdo compare: run(s) failed: {", ".join(res.failed)}', file=sys.stderr)
    return outcome_code(lost_control=bool(lost), failed=bool(res.failed))
