"""``aftdo bench campaign``: wall time of a 1,000-run campaign of scenario B on Dask,
the scaling from 1 to 2 workers, and the single-run cost beside them.

The campaign is ``config/campaigns/paper_b_mc.yaml`` (fault time, LOE of motors
2 and 3, gyro bias and wind drawn per sample, AFTDO-FTC) with a fixed 20 s
duration and ``--runs`` samples.

1. Single run: one 20 s run of sample 0 in this process, kernels warm; median
   of ``--repeats`` (simulate + metrics, what a worker does per run).
2. Campaign: ``--runs`` runs on a LocalCluster of ``--workers`` single-threaded
   processes (127.0.0.1, no dashboard): total wall time (cluster start, kernel
   warm-up, runs, table), and the run phase (first task to last result).
3. Scaling: ``--scaling-runs`` runs on 1 worker and on 2 workers (run phase),
   ``--scaling-repeats`` times interleaved (1, 2, 1, 2, ...: outside load drifts
   alike over both), the median of each; efficiency = T(1) / (2 T(2)) of the
   medians, and the median of the per-pair efficiencies. Beside it,
   how busy the workers were: the sum of the runs' wall times on the workers
   over ``workers x`` the run phase (the engine's own share; on a machine
   loaded by others the wall-time efficiency says more about the others).

Prints a table and, with ``--json``, one JSON object. Figures depend on the
machine's load: the 1-minute load average is printed with them.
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

import yaml

from aftdo_ros.campaign.engine import run_campaign, run_one, warm_kernels
from aftdo_ros.campaign.spec import campaign_from_dict
from aftdo_ros.core import paths
from aftdo_ros.core.scenario import scenario_from_dict


def bench_campaign(runs: int):
    """The benchmark campaign (paper_b_mc, 20 s runs, ``runs`` samples)."""
    path = paths.resolve('campaigns', 'paper_b_mc')
    data = yaml.safe_load(path.read_text())
    data['seeds'] = int(runs)
    data['axes'].pop('post_fault', None)
    data['axes']['duration'] = 20.0
    data.pop('bags', None)
    data['name'] = f'bench_b{runs}'
    return campaign_from_dict(data, source='bench', folder=path.parent)


def single_run(repeats: int) -> dict:
    """Median wall time of one 20 s run (simulate + metrics) in this process."""
    camp = bench_campaign(1)
    spec = camp.runs()[0]
    substeps = scenario_from_dict(spec['scenario']).substeps
    warm_kernels([(spec['controller'], spec['observer'])])
    walls, sims = [], []
    for _ in range(repeats):
        row = run_one(spec)
        walls.append(row['wall_time_s'])
        sims.append(row['sim_wall_s'])
    sim = statistics.median(sims)
    return {'wall_s': statistics.median(walls), 'walls_s': walls, 'sim_wall_s': sim,
            'n_ticks': row['n_ticks'], 'plant_steps_per_s': row['n_ticks'] * substeps / sim}


def campaign_run(runs: int, workers: int) -> dict:
    """Run the benchmark campaign on ``workers`` workers; wall and run-phase times."""
    camp = bench_campaign(runs)
    out = tempfile.mkdtemp(prefix='aftdo-bench-campaign-')
    try:
        t0 = time.perf_counter()
        res = run_campaign(camp, out, workers=workers, progress=False, dashboard=False,
                           report=False, log=lambda m: None)
        wall = time.perf_counter() - t0
    finally:
        shutil.rmtree(out, ignore_errors=True)
    df = res['table']
    return {'runs': len(df), 'workers': workers, 'wall_s': wall, 'run_s': res['run_s'],
            'runs_per_s': len(df) / res['run_s'], 'failed': res['failed'],
            'lost': res['lost'],
            'overshoot_median_pct': float(df['overshoot_pct'].median()),
            'utilisation': float(df['wall_time_s'].sum()) / (workers * res['run_s']),
            'worker_wall_median_s': float(df['wall_time_s'].median())}


def main(argv=None) -> int:
    """Run the benchmark; print the figures; return 0."""
    p = argparse.ArgumentParser(prog='aftdo bench campaign',
                                description='Wall time of a campaign of scenario B runs on '
                                            'Dask, 1 -> 2 worker scaling, single-run cost.')
    p.add_argument('--runs', type=int, default=1000, help='campaign runs (20 s each)')
    p.add_argument('--workers', type=int, default=2, help='workers of the campaign')
    p.add_argument('--scaling-runs', type=int, default=200,
                   help='runs of each scaling measurement (0: skip)')
    p.add_argument('--scaling-repeats', type=int, default=2,
                   help='interleaved repeats of each scaling measurement (median reported)')
    p.add_argument('--repeats', type=int, default=5, help='single-run repeats (median)')
    p.add_argument('--json', action='store_true', help='print one JSON object')
    args = p.parse_args(argv)
    load0 = os.getloadavg()
    out = {'machine': {'cpus': os.cpu_count(), 'python': platform.python_version(),
                       'load_avg_1min_start': load0[0]}}
    out['single'] = single = single_run(args.repeats)
    out['campaign'] = camp = campaign_run(args.runs, args.workers)
    if args.scaling_runs > 0:
        t1, t2, u1, u2 = [], [], [], []
        for _ in range(args.scaling_repeats):      # interleaved: 1, 2, 1, 2, ...
            r1 = campaign_run(args.scaling_runs, 1)
            r2 = campaign_run(args.scaling_runs, 2)
            t1.append(r1['run_s'])
            t2.append(r2['run_s'])
            u1.append(r1['utilisation'])
            u2.append(r2['utilisation'])
        b1, b2 = statistics.median(t1), statistics.median(t2)
        pairs = [a / (2.0 * b) for a, b in zip(t1, t2)]
        out['scaling'] = {'runs': args.scaling_runs, 'run_s_1': b1, 'run_s_2': b2,
                          'runs_s_1': t1, 'runs_s_2': t2, 'speedup': b1 / b2,
                          'efficiency': b1 / (2.0 * b2),
                          'efficiency_pairs': pairs,
                          'efficiency_pairs_median': statistics.median(pairs),
                          'utilisation_1': statistics.median(u1),
                          'utilisation_2': statistics.median(u2)}
    out['machine']['load_avg_1min_end'] = os.getloadavg()[0]
    if args.json:
        print(json.dumps(out))
        return 0
    m = out['machine']
    print(f"machine: {m['cpus']} CPUs, Python {m['python']}, load average (1 min) "
          f"{m['load_avg_1min_start']:.2f} at start, {m['load_avg_1min_end']:.2f} at end")
    print(f"single 20 s run of scenario B (simulate + metrics, this process): "
          f"{single['wall_s'] * 1e3:.1f} ms median of {len(single['walls_s'])} "
          f"({single['plant_steps_per_s']:.0f} plant steps/s in the loop)")
    print(f"campaign: {camp['runs']} runs on {camp['workers']} workers in "
          f"{camp['wall_s']:.1f} s wall (run phase {camp['run_s']:.1f} s, "
          f"{camp['runs_per_s']:.1f} runs/s; median {camp['worker_wall_median_s'] * 1e3:.0f} ms "
          f"per run on a worker, workers busy {100 * camp['utilisation']:.0f} %); "
          f"{camp['failed']} raised, {camp['lost']} lost control; "
          f"median overshoot {camp['overshoot_median_pct']:.3f} %")
    if 'scaling' in out:
        s = out['scaling']
        print(f"scaling ({s['runs']} runs, run phase, median of {len(s['runs_s_1'])} "
              f"interleaved): 1 worker {s['run_s_1']:.1f} s, 2 workers {s['run_s_2']:.1f} s: "
              f"speed-up {s['speedup']:.2f}x, efficiency {100 * s['efficiency']:.0f} % "
              f"(median of the pairs {100 * s['efficiency_pairs_median']:.0f} %; all: 1 worker "
              f"{', '.join(f'{v:.1f}' for v in s['runs_s_1'])} s; 2 workers "
              f"{', '.join(f'{v:.1f}' for v in s['runs_s_2'])} s); workers busy "
              f"{100 * s['utilisation_1']:.0f} % (1) and {100 * s['utilisation_2']:.0f} % (2) "
              f"of the run phase")
    sys.stdout.flush()
    return 0
