"""``aftdo tune FAMILY``: tune a controller family's gains, or check a tuned gains file.

``aftdo tune FAMILY [--observer NAME] [--budget N] [--seed S] --out FILE`` runs the
one tuning procedure (docs/tuning.md: seeded differential evolution and a
+-30 % pattern search on the training cost, ``aftdo_ros.tuning``) and writes
the gains file (the shipped ones are ``config/gains/<family>.yaml``).
``aftdo tune FAMILY --check [--gains FILE]`` scores a gains file (default the
shipped one) against each tuned gain at 0.7 and 1.3 times its value and each
other observer, prints the table, and exits 1 when one of them lowers the
cost by more than ``--tolerance`` or the mean overshoot by more than 10 %.
"""
import os
from pathlib import Path
import sys

from aftdo_ros.commands.output import add_force_flag, add_json_flag
from aftdo_ros.commands.status import EXIT_FAILED, EXIT_OK
from aftdo_ros.core.errors import ConfigError
from aftdo_ros.core.registry import CONTROLLERS, OBSERVER_CHOICES, check_controller
from aftdo_ros.utils import print_json

#: Default evaluation budget (the same for every family; docs/tuning.md#procedure-and-budget).
DEFAULT_BUDGET = 200


def add_parser(subparsers) -> None:
    """Register ``aftdo tune``."""
    p = subparsers.add_parser(
        'tune', help='tune a controller family\'s gains (one procedure for every family), '
                     'or --check a gains file',
        description='Tune the gains of one controller family (and of its observer) with '
                    'the one procedure of docs/tuning.md: seeded differential evolution '
                    'and a +-30 %% pattern search on the training cost (no-fault and fault '
                    'cases, config/scenarios/train_*.yaml, seeds 101-102: disjoint from the '
                    'benchmark), same budget for every family; write the gains file with '
                    'its provenance. With --check: show that no +-30 %% change of a tuned '
                    'gain and no other observer lowers the cost (exit 1 if one does).')
    p.add_argument('family', help=f'controller family ({", ".join(CONTROLLERS)})')
    p.add_argument('--observer', default=None, metavar='NAME',
                   help='observer the family flies with (default its own: aftdo for aftdo, '
                        f'eso for adrc, none otherwise; one of {", ".join(OBSERVER_CHOICES)})')
    p.add_argument('--budget', type=int, default=DEFAULT_BUDGET, metavar='N',
                   help=f'cost evaluations, the defaults included (default {DEFAULT_BUDGET}; '
                        'one evaluation flies every training case once)')
    p.add_argument('--seed', type=int, default=0, metavar='S',
                   help='seed of the differential evolution (default 0)')
    p.add_argument('--out', default=None, metavar='FILE',
                   help='gains file to write (e.g. config/gains/<family>.yaml); required '
                        'unless --check')
    p.add_argument('--workers', type=int, default=1, metavar='W',
                   help='processes scoring a generation (default 1; the result does not '
                        'depend on it)')
    p.add_argument('--duration', type=float, default=None, metavar='S',
                   help='shorten every training case to S seconds (quick trials, tests)')
    p.add_argument('--check', action='store_true',
                   help='check a gains file instead of tuning (+-30 %% per gain, other '
                        'observers)')
    p.add_argument('--gains', default=None, metavar='FILE',
                   help='with --check: the gains file (default the shipped '
                        'config/gains/<family>.yaml)')
    p.add_argument('--tolerance', type=float, default=None, metavar='F',
                   help='with --check: largest cost decrease allowed, a fraction '
                        '(default 0.01)')
    add_json_flag(p, 'the result')
    add_force_flag(p, 'an existing --out file')
    p.set_defaults(func=run)


def _out_path(args) -> Path:
    if not args.out:
        raise ConfigError('tune: --out FILE is required (e.g. config/gains/'
                          f'{args.family}.yaml), or use --check')
    out = Path(args.out)
    if out.suffix not in ('.yaml', '.yml'):
        raise ConfigError(f'tune: --out: {out} must be a .yaml file')
    if out.is_dir():
        raise ConfigError(f'tune: --out: {out} is a directory')
    parent = out.parent if str(out.parent) else Path('.')
    if not parent.is_dir():
        raise ConfigError(f'tune: --out: folder {parent} does not exist')
    if not os.access(parent, os.W_OK):
        raise ConfigError(f'tune: --out: folder {parent} is not writable')
    if out.exists() and not args.force:
        raise ConfigError(f'tune: --out: {out} exists (use --force to replace it)')
    return out


def _fmt(v, digits=4) -> str:
    return 'n/a' if v is None else f'{v:.{digits}f}'


def _row(name: str, r: dict, base: bool = False) -> str:
    dcost = '' if base else f"{r['cost_change_pct']:+7.2f}%"
    dov = None if base else r['overshoot_change_pct']
    flag = '' if base else ('  BEATS THE FILE' if r['beats'] else '')
    return (f"{name:32s} {_fmt(r['cost']):>8s} {dcost:>8s} {_fmt(r['overshoot_pct'], 3):>7s} "
            f"{'' if base else ('n/a' if dov is None else f'{dov:+6.1f}%'):>7s} "
            f"{_fmt(r['fault_response_pct'], 3):>7s} {1000 * r['rms_m']:6.2f} "
            f"{r['var_rad_s']:6.1f} {r['sat_s']:6.3f} {r['lost']:4d} "
            f"{'yes' if r['feasible'] else 'NO':>4s}{flag}")


def check_table(res: dict) -> str:
    """The readable table of a check (``procedure.check``)."""
    lines = [f"check {res['family']} (observer {res['observer']}) {res['file']}: "
             f"{res['cases']} training flights (means); a variant beats the file with a cost "
             f"{100 * res['tolerance']:g} % lower, or within the constraints (feas) an "
             f"overshoot {100 * res['overshoot_tolerance']:g} % lower",
             f"{'variant':32s} {'cost':>8s} {'d cost':>8s} {'ovs %':>7s} {'d ovs':>7s} "
             f"{'resp %':>7s} {'rms mm':>6s} {'var':>6s} {'sat s':>6s} {'lost':>4s} "
             f"{'feas':>4s}",
             _row('(the file)', res['base'], base=True)]
    lines += [_row(r['variant'], r) for r in res['rows']]
    rep = res.get('reproduced')
    lines.append(f"file's recorded cost {_fmt(res.get('file_cost'))}, scored now "
                 f"{_fmt(res['base']['cost'])}"
                 + ('' if rep is None else (' (reproduced)' if rep else ' (NOT reproduced)')))
    lines.append('check: ok, no variant beats the file' if res['ok']
                 else 'check: FAILED, a variant beats the file')
    return '\n'.join(lines)


def run(args) -> int:
    """Tune or check; print the result; return the exit code (0, 1 check failed, 2 bad
    input)."""
    from aftdo_ros.tuning import procedure   # numba: paid by this verb only
    gainfiles = procedure.gainfiles
    family = check_controller(args.family, 'tune: family')
    if args.duration is not None and not args.duration > 0:
        raise ConfigError(f'tune: --duration: must be > 0, got {args.duration!r}')
    if args.check:
        if args.out:
            raise ConfigError('tune: --out and --check do not go together')
        path = Path(args.gains) if args.gains else gainfiles.gains_dir() / f'{family}.yaml'
        if not path.is_file():
            raise ConfigError(f'tune --check: no gains file {path} (tune first: aftdo tune '
                              f'{family} --out {path})')
        tol = procedure.COST_TOLERANCE if args.tolerance is None else args.tolerance
        if not 0.0 <= tol < 1.0:
            raise ConfigError(f'tune: --tolerance: must be in [0, 1), got {tol!r}')
        res = procedure.check(path, family, duration=args.duration, tolerance=tol)
        if args.json:
            print_json(res)
        else:
            print(check_table(res))
        return EXIT_OK if res['ok'] else EXIT_FAILED
    if args.gains or args.tolerance is not None:
        raise ConfigError('tune: --gains and --tolerance go with --check')
    procedure.arguments(family, args.observer, args.budget, args.workers)
    out = _out_path(args)
    print(f'tune {family}: budget {args.budget}, seed {args.seed} ...', file=sys.stderr)
    content = procedure.tune_family(family, args.observer, budget=args.budget,
                                    seed=args.seed, duration=args.duration,
                                    workers=args.workers)
    gainfiles.write(out, content, procedure.header(content))
    p = content['provenance']
    if args.json:
        print_json(dict(content, out=str(out)))
    else:
        print(f"tune {family} (observer {content['observer']}): cost {p['cost_default']:.4f} "
              f"(defaults) -> {p['cost_tuned']:.4f} in {p['evaluations']} evaluations, "
              f"{p['wall_time_s']:.0f} s; wrote {out}")
        for loop, g in content['gains'].items():
            print(f'  {loop}: ' + ', '.join(f'{k} {v:g}' for k, v in g.items()))
        for name, kw in content['observers'].items():
            print(f'  observer {name}: ' + ', '.join(f'{k} {v}' for k, v in kw.items()))
    return EXIT_OK
