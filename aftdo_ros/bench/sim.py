"""``aftdo bench sim``: closed-loop speed of the offline simulator vs RotorPy, and the
200-run Monte Carlo of scenario B.

1. Ours: scenario B (``paper_b``, realistic preset, AFTDO-FTC), plant RK4 at 1 kHz,
   controller stages at their rates (250 Hz / 50 Hz), through
   :func:`aftdo_ros.core.simulator.simulate` (numba kernels compiled/loaded by a
   warm-up run first). Reported: plant steps per second (1 ms steps), control ticks
   per second and the real-time factor; median of ``--repeats`` runs.
2. Peer, in the same process right after: RotorPy 3.0 (``pip install rotorpy``),
   its ``SE3Control.update`` + ``Multirotor.step`` (crazyflie parameters, default
   aerodynamics) hovering at 5 m with the same 1 ms step, controller every step
   (RotorPy's own loop structure). Median of ``--repeats`` runs of ``--peer-steps``
   steps. If RotorPy cannot be imported, the reason is printed and the ratio is
   not computed.
3. Monte Carlo: the campaign ``config/campaigns/paper_b_mc.yaml`` with
   ``--mc-runs`` (default 200) samples on a Dask LocalCluster of ``--mc-workers``
   (default 2) workers (``aftdo_ros.campaign``): wall time and metric medians
   (``--mc-runs 0`` skips it).

Prints a table and, with ``--json``, one JSON object.
"""
import argparse
import json
import os
import platform
import shutil
import statistics
import sys
import tempfile
import time

import numpy as np
import yaml

from aftdo_ros.bench import summary
from aftdo_ros.campaign.engine import run_campaign
from aftdo_ros.campaign.spec import campaign_from_dict
from aftdo_ros.core import paths
from aftdo_ros.core.scenario import load_scenario
from aftdo_ros.core.simulator import simulate

try:    # the optional peer simulator; bench_rotorpy reports why it is missing
    import rotorpy
    from rotorpy.controllers.quadrotor_control import SE3Control
    from rotorpy.vehicles.crazyflie_params import quad_params
    from rotorpy.vehicles.multirotor import Multirotor
    ROTORPY_ERROR = None
except Exception as exc:  # noqa: BLE001 - any failure of the peer's import is reported
    ROTORPY_ERROR = f'rotorpy not importable: {type(exc).__name__}: {exc}'


def bench_ours(duration: float, repeats: int) -> dict:
    """Median wall time of scenario B closed loop offline."""
    sc = load_scenario('paper_b', duration=duration)
    simulate(sc.with_overrides(duration=0.2), 'aftdo')   # compile / load kernels
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = simulate(sc, 'aftdo')
        walls.append(time.perf_counter() - t0)
    wall = statistics.median(walls)
    steps = res.n * sc.substeps
    return {'sim_time_s': res.n * sc.control_dt, 'plant_steps': steps, 'ticks': res.n,
            'wall_s': wall, 'steps_per_s': steps / wall, 'ticks_per_s': res.n / wall,
            'real_time_factor': res.n * sc.control_dt / wall, 'walls_s': walls}


def bench_rotorpy(steps: int, repeats: int) -> dict:
    """Median wall time of RotorPy SE3Control + Multirotor.step at 1 ms, 5 m hover."""
    if ROTORPY_ERROR is not None:
        return {'error': ROTORPY_ERROR}
    dt = 0.001
    flat = {'x': np.array([0.0, 0.0, 5.0]), 'x_dot': np.zeros(3), 'x_ddot': np.zeros(3),
            'x_dddot': np.zeros(3), 'x_ddddot': np.zeros(3), 'yaw': 0.0, 'yaw_dot': 0.0,
            'yaw_ddot': 0.0}
    walls = []
    z_end = None
    for _ in range(repeats):
        vehicle = Multirotor(quad_params)
        ctrl = SE3Control(quad_params)
        state = {k: np.array(v, dtype=float) for k, v in vehicle.initial_state.items()}
        state['x'] = np.array([0.0, 0.0, 5.0])
        t0 = time.perf_counter()
        for k in range(steps):
            u = ctrl.update(k * dt, state, flat)
            state = vehicle.step(state, u, dt)
        walls.append(time.perf_counter() - t0)
        z_end = float(state['x'][2])
    wall = statistics.median(walls)
    return {'version': getattr(rotorpy, '__version__', '3.0.0'), 'plant_steps': steps,
            'wall_s': wall, 'steps_per_s': steps / wall, 'real_time_factor': steps * dt / wall,
            'z_end_m': z_end, 'walls_s': walls}


def montecarlo(runs: int, seed: int, workers: int, progress) -> dict:
    """The paper_b_mc campaign with ``runs`` samples and campaign seed ``seed``
    (``progress``: tqdm bar on, off, or None = when stderr is a terminal)."""
    path = paths.resolve('campaigns', 'paper_b_mc')
    data = yaml.safe_load(path.read_text())
    data.update(seeds=int(runs), seed=int(seed))
    data.pop('bags', None)
    camp = campaign_from_dict(data, source='paper_b_mc', folder=path.parent)
    out = tempfile.mkdtemp(prefix='aftdo-bench-mc-')
    try:
        res = run_campaign(camp, out, workers=workers, progress=progress, dashboard=False,
                           report=False, log=lambda m: None)
    finally:
        shutil.rmtree(out, ignore_errors=True)
    df = res['table']
    summary = {'runs': len(df), 'wall_time_s': res['wall_s'], 'workers': workers,
               'seed': seed}
    for key in ('overshoot_pct', 'estimation_error_pct', 'recovery_time_s'):
        v = df[key].astype(float).to_numpy()
        ok = v[np.isfinite(v)]
        summary[key] = {'median': float(np.median(ok)) if ok.size else None,
                        'p95': float(np.percentile(ok, 95)) if ok.size else None,
                        'max': float(np.max(ok)) if ok.size else None,
                        'n_finite': int(ok.size)}
    rec = df['recovery_time_s'].astype(float).to_numpy()
    summary['recovered_within_1p9_s'] = int(np.sum(np.isfinite(rec) & (rec <= 1.9)))
    summary['loss_of_control'] = int(df['loss_of_control'].fillna(True).astype(bool).sum())
    return summary


def main(argv=None) -> int:
    """Run the benchmark; print the figures; return 0."""
    p = argparse.ArgumentParser(prog='aftdo bench sim', description=summary(__doc__))
    p.add_argument('--duration', type=float, default=20.0, help='scenario B length, s')
    p.add_argument('--repeats', type=int, default=3, help='repeats (median reported)')
    p.add_argument('--peer-steps', type=int, default=2000,
                   help='RotorPy steps per repeat (0: skip RotorPy)')
    p.add_argument('--mc-runs', type=int, default=200, help='Monte Carlo runs (0: skip)')
    p.add_argument('--mc-workers', type=int, default=2, help='Monte Carlo (Dask) worker processes')
    p.add_argument('--seed', type=int, default=0, help='Monte Carlo campaign seed')
    p.add_argument('--json', action='store_true', help='print one JSON object')
    args = p.parse_args(argv)
    if args.duration <= 0.0:
        p.error(f'--duration must be > 0 s, got {args.duration}')
    for name in ('repeats', 'mc_workers'):
        if getattr(args, name) < 1:
            p.error(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")
    for name in ('peer_steps', 'mc_runs'):
        if getattr(args, name) < 0:
            p.error(f"--{name.replace('_', '-')} must be >= 0, got {getattr(args, name)}")
    out = {'machine': {'cpus': os.cpu_count(), 'python': platform.python_version(),
                       'load_avg_1min': os.getloadavg()[0]}}
    out['ours'] = ours = bench_ours(args.duration, args.repeats)
    out['rotorpy'] = peer = (bench_rotorpy(args.peer_steps, args.repeats) if args.peer_steps
                             else {'error': 'skipped (--peer-steps 0)'})
    if 'steps_per_s' in peer:
        out['steps_per_s_ratio'] = ours['steps_per_s'] / peer['steps_per_s']
    if args.mc_runs > 0:
        out['montecarlo'] = montecarlo(args.mc_runs, args.seed, args.mc_workers,
                                       progress=False if args.json else None)
    if args.json:
        print(json.dumps(out))
        return 0
    print(f"machine: {out['machine']['cpus']} CPUs, Python {out['machine']['python']}, "
          f"load average {out['machine']['load_avg_1min']:.2f}")
    print(f"{'':28s}{'plant steps/s':>15s}{'real-time x':>13s}{'wall s':>9s}")
    print(f"{'aftdo_ros (scenario B)':28s}{ours['steps_per_s']:15.0f}"
          f"{ours['real_time_factor']:13.1f}{ours['wall_s']:9.3f}   "
          f"({ours['ticks']} control ticks, {ours['ticks_per_s']:.0f} ticks/s)")
    if 'steps_per_s' in peer:
        print(f"{'RotorPy ' + peer['version'] + ' (SE3, hover)':28s}{peer['steps_per_s']:15.0f}"
              f"{peer['real_time_factor']:13.2f}{peer['wall_s']:9.3f}   "
              f"({peer['plant_steps']} steps)")
        print(f"ratio (plant steps/s): {out['steps_per_s_ratio']:.1f}x")
    else:
        print(f"RotorPy: {peer['error']} (no ratio)")
    if 'montecarlo' in out:
        mc = out['montecarlo']
        print(f"Monte Carlo: {mc['runs']} runs of scenario B on {mc['workers']} workers in "
              f"{mc['wall_time_s']:.1f} s; median overshoot "
              f"{mc['overshoot_pct']['median']:.3f} %, estimation error "
              f"{mc['estimation_error_pct']['median']:.3f} %, recovery "
              f"{mc['recovery_time_s']['median']:.2f} s; recovered within 1.9 s: "
              f"{mc['recovered_within_1p9_s']}/{mc['runs']}; loss of control: "
              f"{mc['loss_of_control']}")
    sys.stdout.flush()
    return 0
