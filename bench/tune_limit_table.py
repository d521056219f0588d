"""What the tuner's command-noise limit decides (issue 20, docs/controllers.md).

``python bench/tune_limit_table.py [--u-max 200] [--families ...] [--budget 200]
[--seed 0] [--seeds 1-10] [--markdown]``: tunes each family with the one
procedure of ``aftdo tune`` (same training cases, budget and seed) but with the
cost's command-noise limit ``U_MAX`` (``tuning.objective.WEIGHTS``, 40 rad/s
per tick summed over the four rotors) replaced by ``--u-max`` (200 = the
fairness limit of 50 rad/s per rotor and tick), writes no gains file, and
flies paper_b (default noise and mismatch, shared estimator, offline) on the
seeds with the shipped file and with the result, summarised as
``bench/retune_table.py`` does (admissibility with the shipped ``U_MAX``).
The limit is replaced in this process only (one worker: the tuning's
``--workers 1``).
"""
import argparse
import importlib.util
import sys
from pathlib import Path


def _retune_table():
    spec = importlib.util.spec_from_file_location(
        'retune_table', Path(__file__).resolve().parent / 'retune_table.py')
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--u-max', type=float, default=200.0,
                   help='command-noise limit of the cost, rad/s per tick summed over the '
                        'rotors (default 200; the shipped files: 40)')
    p.add_argument('--families', nargs='+', default=None)
    p.add_argument('--budget', type=int, default=200)
    p.add_argument('--seed', type=int, default=0, help='seed of the tuning')
    p.add_argument('--seeds', default='1-10', help='benchmark seeds (default 1-10)')
    p.add_argument('--markdown', action='store_true')
    a = p.parse_args(argv)
    from aftdo_ros.core import gainfiles, registry
    from aftdo_ros.tuning import objective, procedure
    rt = _retune_table()
    families = a.families or [f for f in registry.CONTROLLERS if gainfiles.shipped(f)]
    shipped_u_max = objective.WEIGHTS['U_MAX']
    rows, order = [], []
    for fam in families:
        objective.WEIGHTS['U_MAX'] = a.u_max
        try:
            content = procedure.tune_family(fam, budget=a.budget, seed=a.seed)
        finally:
            objective.WEIGHTS['U_MAX'] = shipped_u_max
        label = f'tuned, U_MAX {a.u_max:g}'
        print(f'{fam}: {label}: gains {content["gains"]}, observers {content["observers"]}',
              file=sys.stderr, flush=True)
        for var in ({'variant': 'shipped', 'observer': content['observer'], 'gains': {},
                     'observers': {}},
                    {'variant': label, 'observer': content['observer'],
                     'gains': content['gains'], 'observers': content['observers']}):
            order.append((fam, var['variant']))
            rows.extend(rt.one(('paper_b', fam, s, 'shared', var))
                        for s in rt.seeds_of(a.seeds))
    table = rt.summary(rows, order)
    if a.markdown:
        print(rt.markdown(table))
    else:
        for s in table:
            print(f'{s["family"]:<11} {s["variant"]:<20} ovs {rt.fmt(s["overshoot_median"])} '
                  f'ratio {rt.fmt(s["overshoot_ratio"])} cmd change '
                  f'{rt.fmt(s["command_change_median"], ".2f")}/'
                  f'{rt.fmt(s["command_change_max"], ".2f")} var max '
                  f'{rt.fmt(s["variation_max"], ".1f")} sat max '
                  f'{rt.fmt(s["pre_fault_saturation_max"], ".2f")} lost {s["lost"]} '
                  f'fairness limits {"kept" if s["fair"] else "broken"}, '
                  f'tuner\'s {"kept" if s["admissible"] else "broken"}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
