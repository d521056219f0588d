"""Fairness table of the control laws (issue 20, docs/controllers.md#fairness-measured).

``python bench/fairness_table.py [--scenario paper_b] [--seeds 1-10]
[--families aftdo smc adrc pid] [--estimator shared] [--noise-scale 1] [--jobs 2]
[--gains FILE.yaml] [--json]``: offline runs (default noise and model mismatch) of
every family over the seeds; per family the runs that keep control and the
median and maximum over seeds of ``pre_fault_saturation_s`` (longest run of a
rotor at a speed limit before t_f, s), ``command_change_mean`` (mean |delta
omega_cmd| per rotor and tick, rad/s), ``overshoot_pct`` and
``fault_response_pct``. ``--gains`` merges a ``gains:`` mapping (the scenario
format) into the scenario's. Exit 1 when a family breaks the limits of the
fairness check: a loss of control, ``pre_fault_saturation_s > 0.2`` or
``command_change_mean >= 50``.
"""
import argparse
import json
import statistics
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))   # bench/, also when loaded by path
from _tables import merge, seeds_of  # noqa: E402

#: The fairness limits (issue 20, "Must show").
SAT_LIMIT_S = 0.2
CHANGE_LIMIT = 50.0
KEYS = ('pre_fault_saturation_s', 'command_change_mean', 'overshoot_pct',
        'fault_response_pct')


def one(job):
    """Metrics of one run: (scenario, family, seed, estimator, noise scale, gains)."""
    scen, family, seed, estimator, noise, gains = job
    from aftdo_ros.core.scenario import load_scenario
    from aftdo_ros.core.simulator import simulate
    sc = load_scenario(scen, seed=seed, estimator=estimator, noise_scale=noise)
    if gains:
        sc = sc.with_overrides(gains=merge(sc.gains, gains))
    m = simulate(sc, family).metrics()
    return {'family': family, 'seed': seed, **{k: m.get(k) for k in KEYS},
            'loss_of_control': bool(m['loss_of_control'])}


def summary(rows, families) -> list:
    """Per family: runs, runs in control, median and max of :data:`KEYS`, and ``ok``."""
    out = []
    for fam in families:
        r = [m for m in rows if m['family'] == fam]
        s = {'family': fam, 'runs': len(r),
             'in_control': sum(not m['loss_of_control'] for m in r)}
        for k in KEYS:
            xs = [m[k] for m in r if m[k] is not None]
            s[k + '_median'] = statistics.median(xs) if xs else None
            s[k + '_max'] = max(xs) if xs else None
        s['ok'] = (s['in_control'] == s['runs']
                   and (s['pre_fault_saturation_s_max'] or 0.0) <= SAT_LIMIT_S
                   and (s['command_change_mean_max'] or 0.0) < CHANGE_LIMIT)
        out.append(s)
    return out


def fmt(v, spec='.3f'):
    """A number or '-'."""
    return '-' if v is None else format(v, spec)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--scenario', default='paper_b')
    p.add_argument('--seeds', default='1-10')
    p.add_argument('--families', nargs='+', default=None)
    p.add_argument('--estimator', default='shared', choices=('shared', 'none'))
    p.add_argument('--noise-scale', type=float, default=None)
    p.add_argument('--gains', default=None, help='YAML file with a gains: mapping')
    p.add_argument('--jobs', type=int, default=2)
    p.add_argument('--json', action='store_true')
    a = p.parse_args(argv)
    from aftdo_ros.core.registry import CONTROLLERS
    families = a.families or list(CONTROLLERS)
    gains = None
    if a.gains:
        import yaml
        with open(a.gains) as f:
            gains = (yaml.safe_load(f) or {}).get('gains')
    jobs = [(a.scenario, fam, s, a.estimator, a.noise_scale, gains)
            for fam in families for s in seeds_of(a.seeds)]
    with ProcessPoolExecutor(max_workers=max(1, a.jobs)) as ex:
        rows = list(ex.map(one, jobs))
    table = summary(rows, families)
    if a.json:
        print(json.dumps({'rows': rows, 'summary': table}))
    else:
        print(f'{a.scenario}, seeds {a.seeds}, estimator {a.estimator}, noise x'
              f'{a.noise_scale if a.noise_scale is not None else 1}: median / max over seeds')
        print(f'{"family":<11} {"control":>7} {"pre-fault sat s":>17} {"cmd change rad/s":>17}'
              f' {"overshoot %":>15} {"fault resp %":>15}  ok')
        for s in table:
            cells = [f'{fmt(s[k + "_median"])}/{fmt(s[k + "_max"])}' for k in KEYS]
            print(f'{s["family"]:<11} {s["in_control"]:>3}/{s["runs"]:<3} {cells[0]:>17} '
                  f'{cells[1]:>17} {cells[2]:>15} {cells[3]:>15}  {"yes" if s["ok"] else "NO"}')
    return 0 if all(s['ok'] for s in table) else 1


if __name__ == '__main__':
    sys.exit(main())
