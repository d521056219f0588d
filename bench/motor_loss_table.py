"""Per-rotor survival table of a complete motor loss (docs/motor_loss.md#results-measured).

``python bench/motor_loss_table.py [--omega-max W] [--estimator shared|none]
[--motors 1 2 3 4] [--seeds 1-10] [--duration S] [--gains JSON] [--isolation JSON]
[--jobs 2] [--json]``: scenario
``paper_a`` (default noise and model mismatch, offline) with the lost motor
replaced by each of ``--motors``, the preset's ``omega_max`` by ``W`` (rad/s) and
the state estimator by ``--estimator`` (default: the scenario's), ``--gains`` a
JSON dict of overrides of the mode's ``DEFAULT_GAINS`` and ``--isolation`` of the
isolator's ``IsolationParams`` (experiments: how much the isolation delay decides,
docs/motor_loss.md#the-position-loop-in-the-mode); per rotor:
runs that keep control, altitude loss median and max, horizontal peak from t_f
(median, max), max tilt after the fault (median, max), the longest saturation of
a rotor (max over runs).
"""
import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))   # bench/, also when loaded by path
from _tables import fmt, med, run_all, seed_range, top  # noqa: E402


def scenario(motor: int, seed: int, omega_max=None, scen: str = 'paper_a',
             estimator=None, duration=None):
    """paper_a with motor ``motor`` lost (and ``omega_max`` rad/s, the estimator
    ``estimator`` and the duration ``duration`` s when given)."""
    from aftdo_ros.core.scenario import load_scenario
    sc = load_scenario(scen, seed=seed, estimator=estimator, duration=duration)
    faults = []
    for f in sc.faults:
        if f.kind == 'motor_failure':
            f = replace(f, motor=int(motor))
        faults.append(f)
    sc = sc.with_overrides(faults=faults)
    if omega_max is not None:
        sc = sc.with_overrides(params=replace(sc.params, omega_max=float(omega_max)))
    return sc


def one(job):
    """Metrics of one run (motor, seed, omega_max, scenario, estimator, duration, gains,
    isolation)."""
    motor, seed, omega_max, scen, estimator, duration, gains, iso = job
    from aftdo_ros.core import pipeline
    from aftdo_ros.core.controllers import reduced_attitude
    from aftdo_ros.core.simulator import simulate
    reduced_attitude.DEFAULT_GAINS.update(gains)
    if iso:
        base = pipeline.isolation_params
        pipeline.isolation_params = lambda cfg: base({**(cfg or {}), **iso})
    m = simulate(scenario(motor, seed, omega_max, scen, estimator, duration),
                 'aftdo').metrics()
    m['motor'], m['seed_run'] = motor, seed
    return m


def table(rows, motors) -> list:
    """One summary dict per motor."""
    out = []
    for mot in motors:
        r = [m for m in rows if m['motor'] == mot]
        sat = [max(m.get('saturation_longest_s') or [0.0]) for m in r]
        out.append({
            'motor': mot, 'runs': len(r),
            'survived': sum(not m['loss_of_control'] for m in r),
            'lost_seeds': [m['seed_run'] for m in r if m['loss_of_control']],
            'alt_loss_median_m': med([m['max_altitude_loss_m'] for m in r]),
            'alt_loss_max_m': top([m['max_altitude_loss_m'] for m in r]),
            'hpeak_median_m': med([m.get('horizontal_error_peak_m') for m in r]),
            'hpeak_max_m': top([m.get('horizontal_error_peak_m') for m in r]),
            'tilt_post_median_deg': med([m.get('max_tilt_post_fault_deg') for m in r]),
            'tilt_post_max_deg': top([m.get('max_tilt_post_fault_deg') for m in r]),
            'reentry_median_s': med([m.get('reentry_time_0p5_s') for m in r]),
            'sat_longest_max_s': top(sat)})
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--omega-max', type=float, default=None)
    p.add_argument('--motors', type=int, nargs='+', default=[1, 2, 3, 4])
    p.add_argument('--seeds', default='1-10', help='first-last')
    p.add_argument('--jobs', type=int, default=2)
    p.add_argument('--scenario', default='paper_a')
    p.add_argument('--estimator', choices=['shared', 'none'], default=None)
    p.add_argument('--duration', type=float, default=None, help='s (default: the scenario)')
    p.add_argument('--gains', default='{}', help='JSON overrides of the mode gains')
    p.add_argument('--isolation', default='{}',
                   help='JSON overrides of the isolator (IsolationParams)')
    p.add_argument('--json', action='store_true')
    a = p.parse_args(argv)
    jobs = [(mot, s, a.omega_max, a.scenario, a.estimator, a.duration,
             json.loads(a.gains), json.loads(a.isolation))
            for mot in a.motors for s in seed_range(a.seeds)]
    rows = run_all(one, jobs, a.jobs)
    tab = table(rows, a.motors)
    if a.json:
        json.dump({'rows': rows, 'table': tab}, sys.stdout, default=str)
        print()
        return 0
    print('| motor | survived | alt loss median / max (m) | horizontal peak median / max (m)'
          ' | max tilt after t_f median / max (deg) | re-entry 0.5 m median (s)'
          ' | longest saturation (s) |')
    print('| --- | --- | --- | --- | --- | --- | --- |')
    for t in tab:
        print(f"| {t['motor']} | {t['survived']}/{t['runs']} | {fmt(t['alt_loss_median_m'], 3)}"
              f" / {fmt(t['alt_loss_max_m'], 3)} | {fmt(t['hpeak_median_m'])} / "
              f"{fmt(t['hpeak_max_m'])} | {fmt(t['tilt_post_median_deg'], 1)} / "
              f"{fmt(t['tilt_post_max_deg'], 1)} | {fmt(t['reentry_median_s'])} | "
              f"{fmt(t['sat_longest_max_s'])} |")
        if t['lost_seeds']:
            print(f"  motor {t['motor']} lost control: seeds {t['lost_seeds']}",
                  file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
