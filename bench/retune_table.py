"""Simple retunes of the shipped gains on the benchmark (issue 20, docs/controllers.md).

``python bench/retune_table.py [--scenario paper_b] [--seeds 1-10]
[--families aftdo smc smc_robust adrc pid] [--estimator shared] [--jobs 2]
[--variants N] [--json | --markdown]``: offline runs (default noise and model mismatch, the
compiled loop) of every family over the seeds with its shipped gains file
(``config/gains/<family>.yaml``) and with each *simple retune* of it: each
parameter the tuner tunes (``tuning.space``: the family's own gains per loop
and, for a law that uses an observer, its observer's bandwidth per channel
group) at 0.7 and at 1.3 times its shipped value, one at a time (the moves of
``aftdo tune --check``), and, for a family that uses an observer, the law with
each other observer of ``registry.OBSERVERS`` (its parameters: the shipped
ones).

Per variant, over the seeds: the median overshoot (``overshoot_pct``) and its
ratio to the shipped gains' median, the median and maximum of
``command_change_mean`` (rad/s per rotor and tick, the fairness metric), the
maximum of ``control_variation_rad_s`` (rad/s per tick summed over the four
rotors: the tuner's ``var``), the maximum of ``pre_fault_saturation_s`` (s), the
number of runs that lose control, and whether the variant is *admissible*: in
every run ``control_variation_rad_s <= U_MAX`` (the tuner's 40 rad/s per tick,
``tuning.objective.WEIGHTS``), ``command_change_mean < 50`` (the fairness
limit), ``pre_fault_saturation_s <= 0.2`` s and no loss of control. A variant
*beats* the shipped gains when it is admissible and its median overshoot is
below 0.9 times theirs. ``beats_fairness_only`` (the last column) applies
the fairness limits alone (no loss of control, ``command_change_mean <
50``, ``pre_fault_saturation_s <= 0.2``) without the tuner's ``U_MAX``, which
counts the four rotors together and so is about 10 rad/s per rotor.
``--variants N`` keeps the first N variants of each family (the shipped gains
first; tests). Exit 1 when a variant beats the shipped gains.
"""
import argparse
import json
import multiprocessing as mp
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))   # bench/, also when loaded by path
from _tables import med, merge, seeds_of, top  # noqa: E402

#: The fairness limits (issue 20, "Must show") and the beating margin on overshoot.
SAT_LIMIT_S = 0.2
CHANGE_LIMIT = 50.0
BEAT_RATIO = 0.9
#: Metrics kept per run.
KEYS = ('overshoot_pct', 'fault_response_pct', 'command_change_mean',
        'control_variation_rad_s', 'pre_fault_saturation_s')


def variants(family: str, scenario: str = 'paper_b', estimator: str = 'shared') -> list:
    """The shipped gains and the simple retunes of ``family``.

    Returns
    -------
    list of dict
        ``{'variant', 'observer', 'gains', 'observers'}``: a label, the observer
        flown, and the sections merged into the scenario's ``gains[family]`` and
        ``observers`` (empty for the shipped gains and the other observers).
    """
    from aftdo_ros.core import gainfiles, registry
    from aftdo_ros.core.scenario import load_scenario
    from aftdo_ros.tuning.optimiser import STEPS
    from aftdo_ros.tuning.space import USES_ESTIMATE, Space, rounded
    data = gainfiles.shipped(family)
    if data is None:
        raise SystemExit(f'retune_table: no shipped gains file for {family!r}')
    observer = data['observer']
    sc = load_scenario(scenario, estimator=estimator)
    if family not in sc.gains_files:
        raise SystemExit(f'retune_table: {scenario} with estimator {estimator} does not fly '
                         f'the gains file of {family!r} (another preset or estimator)')
    space = Space(family, observer, sc)
    values = space.from_sections(data['gains'], data['observers'])
    out = [{'variant': 'shipped', 'observer': observer, 'gains': {}, 'observers': {}}]
    for i, p in enumerate(space.params):
        for step in STEPS:
            vals = values.copy()
            vals[i] = rounded(values[i] * step)
            g, o = space.sections(vals)
            out.append({'variant': f'{p.name} x{step:g}', 'observer': observer,
                        'gains': g, 'observers': o})
    if family in USES_ESTIMATE:
        for other in registry.OBSERVERS:
            if other != observer:
                out.append({'variant': f'observer {other}', 'observer': other,
                            'gains': {}, 'observers': {}})
    return out


def scenario_of(scenario: str, family: str, seed: int, estimator: str, var: dict):
    """The benchmark scenario of one seed with the variant's sections merged in."""
    from aftdo_ros.core.scenario import load_scenario
    sc = load_scenario(scenario, seed=seed, estimator=estimator)
    if var['gains'] or var['observers']:
        sc = sc.with_overrides(gains=merge(sc.gains, {family: var['gains']}),
                               observers=merge(sc.observers, var['observers']))
    return sc


def one(job):
    """Metrics of one run: ``(scenario, family, seed, estimator, variant dict)``."""
    scenario, family, seed, estimator, var = job
    from aftdo_ros.core.simulator import simulate
    sc = scenario_of(scenario, family, seed, estimator, var)
    m = simulate(sc, family, observer=var['observer']).metrics()
    return {'family': family, 'variant': var['variant'], 'seed': seed,
            **{k: m.get(k) for k in KEYS}, 'loss_of_control': bool(m['loss_of_control'])}


def summary(rows: list, order: list) -> list:
    """Per (family, variant) of ``order``: the statistics of the module docstring."""
    from aftdo_ros.tuning.objective import WEIGHTS
    u_max = WEIGHTS['U_MAX']
    out = []
    base = {}
    for fam, name in order:
        r = [m for m in rows if m['family'] == fam and m['variant'] == name]
        s = {'family': fam, 'variant': name, 'runs': len(r),
             'lost': sum(m['loss_of_control'] for m in r),
             'overshoot_median': med(m['overshoot_pct'] for m in r),
             'fault_response_median': med(m['fault_response_pct'] for m in r),
             'command_change_median': med(m['command_change_mean'] for m in r),
             'command_change_max': top(m['command_change_mean'] for m in r),
             'variation_max': top(m['control_variation_rad_s'] for m in r),
             'pre_fault_saturation_max': top(m['pre_fault_saturation_s'] for m in r)}
        fair = bool(s['runs'] and s['lost'] == 0
                    and all(m['command_change_mean'] is not None
                            and m['command_change_mean'] < CHANGE_LIMIT
                            and (m['pre_fault_saturation_s'] or 0.0) <= SAT_LIMIT_S
                            for m in r))
        s['fair'] = fair
        s['admissible'] = bool(fair and all(m['control_variation_rad_s'] <= u_max for m in r))
        if name == 'shipped':
            base[fam] = s['overshoot_median']
        b = base.get(fam)
        s['overshoot_ratio'] = (None if not b or s['overshoot_median'] is None
                                else s['overshoot_median'] / b)
        better = s['overshoot_ratio'] is not None and s['overshoot_ratio'] < BEAT_RATIO
        s['beats'] = bool(s['admissible'] and better)
        s['beats_fairness_only'] = bool(fair and better)
        out.append(s)
    return out


def fmt(v, spec='.3f'):
    """A number or '-'."""
    return '-' if v is None else format(v, spec)


def markdown(table: list) -> str:
    """The table as markdown rows (docs/controllers.md#simple-retunes-measured)."""
    lines = ['| family | variant | overshoot % median | ratio to shipped '
             '| command change per rotor median / max | var (4 rotors) max '
             '| pre-fault saturation max s | lost | admissible | beats, fairness limits only |',
             '| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |']
    for s in table:
        adm = 'yes' if s['admissible'] else 'no'
        if s['beats']:
            adm += ', **beats**'
        lines.append(f'| {s["family"]} | {s["variant"]} | {fmt(s["overshoot_median"])} '
                     f'| {fmt(s["overshoot_ratio"])} | {fmt(s["command_change_median"], ".2f")}'
                     f' / {fmt(s["command_change_max"], ".2f")} '
                     f'| {fmt(s["variation_max"], ".1f")} '
                     f'| {fmt(s["pre_fault_saturation_max"], ".2f")} | {s["lost"]} | {adm} '
                     f'| {"yes" if s["beats_fairness_only"] else "no"} |')
    return '\n'.join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--scenario', default='paper_b')
    p.add_argument('--seeds', default='1-10', help='e.g. 1-10 or 1,3,5 (default 1-10)')
    p.add_argument('--families', nargs='+', default=None,
                   help='default: every family with a shipped gains file')
    p.add_argument('--estimator', default='shared', choices=('shared', 'none'))
    p.add_argument('--jobs', type=int, default=2, help='worker processes (default 2)')
    p.add_argument('--variants', type=int, default=None,
                   help='keep the first N variants per family (shipped first)')
    p.add_argument('--json', action='store_true', help='rows and summary as JSON')
    p.add_argument('--markdown', action='store_true', help='the summary as a markdown table')
    a = p.parse_args(argv)
    from aftdo_ros.core import gainfiles, registry
    families = a.families or [f for f in registry.CONTROLLERS if gainfiles.shipped(f)]
    seeds = seeds_of(a.seeds)
    order, jobs = [], []
    for fam in families:
        vs = variants(fam, a.scenario, a.estimator)[:a.variants]
        for v in vs:
            order.append((fam, v['variant']))
            jobs.extend((a.scenario, fam, s, a.estimator, v) for s in seeds)
    if a.jobs > 1:
        with ProcessPoolExecutor(max_workers=a.jobs, mp_context=mp.get_context('spawn')) as ex:
            rows = list(ex.map(one, jobs, chunksize=max(1, len(jobs) // (8 * a.jobs))))
    else:
        rows = [one(j) for j in jobs]
    table = summary(rows, order)
    if a.json:
        print(json.dumps({'rows': rows, 'summary': table}))
    elif a.markdown:
        print(markdown(table))
    else:
        print(f'{a.scenario}, seeds {a.seeds}, estimator {a.estimator}: median / max over '
              'seeds; var = command change summed over the rotors (the tuner\'s)')
        print(f'{"family":<11} {"variant":<28} {"ovs %":>7} {"ratio":>6} {"cmd chg med/max":>15}'
              f' {"var max":>7} {"sat max":>7} {"lost":>4}  admissible (fair)')
        for s in table:
            adm = (('yes' if s['admissible'] else 'no') + (' BEATS' if s['beats'] else '')
                   + (' (beats)' if s['beats_fairness_only'] else ''))
            cc = f'{fmt(s["command_change_median"], ".2f")}/{fmt(s["command_change_max"], ".2f")}'
            print(f'{s["family"]:<11} {s["variant"]:<28} {fmt(s["overshoot_median"]):>7} '
                  f'{fmt(s["overshoot_ratio"]):>6} {cc:>15} {fmt(s["variation_max"], ".1f"):>7}'
                  f' {fmt(s["pre_fault_saturation_max"], ".2f"):>7} {s["lost"]:>4}  {adm}')
    return 1 if any(s['beats'] for s in table) else 0


if __name__ == '__main__':
    sys.exit(main())
