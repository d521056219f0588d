"""``aftdo sim SCENARIO``: run one scenario offline (no ROS) and print its metrics.

The closed loop is :func:`aftdo_ros.core.simulator.simulate` over the pipeline
stages (the same code the nodes run). ``--json`` prints one JSON object on
stdout (``core.metrics.compute_metrics`` plus the simulator's
loss-of-control verdict); otherwise a readable summary. Progress goes to
stderr. ``--out BAG`` also writes the run as a bag (same topics, types and
stamps as the node graph) through ``recording.offline.OfflineBagRecorder``.
"""
import os
import shutil

from aftdo_ros.commands.output import add_force_flag, add_json_flag
from aftdo_ros.commands.status import lost_control_text, outcome_code
from aftdo_ros.core.errors import ConfigError
from aftdo_ros.core.registry import (check_observer, CONTROLLERS, DEFAULT_ESTIMATOR,
                                     ESTIMATORS, OBSERVER_CHOICES)
from aftdo_ros.utils import print_json, progress_bar


def add_benchmark_args(p) -> None:
    """``--noise-scale K``, ``--model {scenario,exact}`` and ``--estimator {shared,none}``
    (sim, run, compare)."""
    p.add_argument('--noise-scale', type=float, default=None, metavar='K',
                   help='scale the scenario\'s sensor noise sigmas by K (0 = no noise; '
                        'default: the scenario\'s, 1)')
    p.add_argument('--model', choices=['scenario', 'exact'], default=None,
                   help='controllers\' nominal model: the scenario\'s model: section '
                        '(default, mismatched in the paper scenarios) or exact (the plant)')
    p.add_argument('--estimator', choices=list(ESTIMATORS), default=None,
                   help='state estimator: shared (one estimate for every controller and '
                        'the observer, docs/estimation.md) or none (the raw measurement); '
                        f'default: the scenario\'s, else {DEFAULT_ESTIMATOR}')


def add_parser(subparsers) -> None:
    """Register ``aftdo sim``."""
    p = subparsers.add_parser(
        'sim', help='run a scenario offline (no ROS) and print its metrics',
        description='Simulate a scenario closed loop offline through the pipeline stages '
                    'and print the metrics of docs/metrics.md.')
    p.add_argument('scenario', help='scenario name (config/scenarios) or YAML path')
    p.add_argument('--controller', default='aftdo', choices=list(CONTROLLERS),
                   help='controller family (default aftdo; smc uses the paper eta = 0.1, '
                        'smc_robust a robust eta)')
    p.add_argument('--observer', default=None, choices=list(OBSERVER_CHOICES),
                   help='disturbance observer (default: aftdo for aftdo, eso for adrc, '
                        'none for smc/pid)')
    p.add_argument('--preset', default=None, help='vehicle preset (overrides the scenario)')
    p.add_argument('--seed', type=int, default=None, help='random seed (overrides the scenario)')
    p.add_argument('--duration', type=float, default=None, help='duration, s (overrides)')
    add_benchmark_args(p)
    p.add_argument('--out', default=None, metavar='BAG', help='also write the run as a bag')
    add_json_flag(p, 'the metrics')
    add_force_flag(p, 'an existing bag at --out')
    p.add_argument('--no-progress', action='store_true',
                   help='no progress bar (there is none either when stderr is not a terminal)')
    p.set_defaults(func=run)


def _fmt(v, unit='', digits=3):
    if v is None:
        return 'n/a'
    if isinstance(v, float):
        return f'{v:.{digits}f}{unit}'
    return f'{v}{unit}'


def summary(m: dict) -> str:
    """Readable multi-line summary of the metrics dict."""
    lines = [
        f"scenario {m.get('scenario')}  preset {m.get('preset')}  controller "
        f"{m.get('controller')}  observer {m.get('observer')}  estimator {m.get('estimator')}  "
        f"seed {m.get('seed')}",
        f"duration {_fmt(m.get('duration_s'), ' s', 2)}  ticks {m.get('n_ticks')}  "
        f"fault time {_fmt(m.get('fault_time_s'), ' s', 2)}",
        f"overshoot           {_fmt(m.get('overshoot_pct'), ' %', 2)} "
        f"({_fmt(m.get('overshoot_m'), ' m')}; 3-D {_fmt(m.get('overshoot_3d_m'), ' m')})",
        f"fault response      {_fmt(m.get('fault_response_pct'), ' %', 2)} "
        f"({_fmt(m.get('fault_response_m'), ' m')}; from the pre-fault mean error)",
        f"estimation error    {_fmt(m.get('estimation_error_pct'), ' %', 2)} "
        f"(channels {', '.join(m.get('estimation_channels') or []) or '-'})",
        f"recovery time       {_fmt(m.get('recovery_time_s'), ' s', 2)} (0.05 m band), "
        f"{_fmt(m.get('recovery_time_0p1_s'), ' s', 2)} (0.1 m band)"
        + ('' if m.get('recovery_time_s') is not None else '  [not recovered]'),
        f"RMS error           {_fmt(m.get('rms_error_m'), ' m')}  max tilt "
        f"{_fmt(m.get('max_tilt_deg'), ' deg', 1)}",
    ]
    if m.get('loss_of_control'):
        lines.append(f'LOSS OF CONTROL: {lost_control_text(m)}')
        for t_ev, why in (m.get('loss_of_control_events') or [])[1:]:
            lines.append(f'  then at {t_ev:.3f} s: {why}')
        if m.get('stopped_early'):
            lines.append(f"  run stopped at {_fmt(m.get('stopped_at_s'), ' s', 3)}")
    else:
        lines.append('loss of control     no')
    return '\n'.join(lines)


def _progress(bar):
    """Return a ``progress(done, total)`` callback updating a tqdm bar."""
    def update(done, total):
        bar.update(done - bar.n)
    return update


def run(args) -> int:
    """Run the simulation; print JSON or a summary; return the exit code.

    0, or 3 (``status.EXIT_LOST_CONTROL``) when the flight lost control; bad
    input is 2 (``status.guard``).
    """
    from aftdo_ros.core import scenario, simulator   # numba: paid by this verb only

    scen = scenario.load_scenario(args.scenario, preset=args.preset, seed=args.seed,
                                  duration=args.duration, noise_scale=args.noise_scale,
                                  model=args.model, estimator=args.estimator)
    observer = check_observer(args.observer, args.controller)
    sink = None
    if args.out and os.path.exists(args.out):
        if not args.force:
            raise ConfigError(f'out: {args.out} exists (use --force to replace it)')
        shutil.rmtree(args.out) if os.path.isdir(args.out) else os.remove(args.out)
    if args.out:
        from aftdo_ros.recording.offline import OfflineBagRecorder   # only with --out
        sink = OfflineBagRecorder(args.out,
                                  info=simulator.run_info(scen, args.controller, observer))
    bar = progress_bar(scen.n_ticks, f'{scen.name} {args.controller}', unit='tick',
                       enabled=not args.no_progress)
    progress_cb = None if bar.disable else _progress(bar)
    try:
        res = simulator.simulate(scen, args.controller, observer=observer, sink=sink,
                                 progress=progress_cb)
    finally:
        if bar is not None:
            bar.close()
    metrics = res.metrics()
    metrics['wall_time_s'] = res.wall_time_s
    metrics['real_time_factor'] = (res.n * scen.control_dt / res.wall_time_s
                                   if res.wall_time_s > 0 else None)
    if args.out:
        metrics['bag'] = str(args.out)
    metrics['lost_control'] = lost_control_text(metrics)
    code = outcome_code(lost_control=metrics['lost_control'] is not None)
    metrics['exit_code'] = code
    if args.json:
        print_json(metrics)
    else:
        print(summary(metrics))
        print(f"wall time {res.wall_time_s:.2f} s ({metrics['real_time_factor']:.1f}x real time)"
              + (f'; bag {args.out}' if args.out else ''))
    return code
