"""Per-rotor survival of a complete motor loss in hover, circling and a step (docs/motor_loss.md).

``python bench/motion_loss_table.py [--cases hover circle step] [--motors 1 2 3 4]
[--seeds 1-10] [--omega-max W] [--estimator shared] [--post-fault S] [--gains JSON]
[--jobs 2] [--json]``: AFTDO-FTC offline (``core.simulator.simulate``, the scenario's noise and
model mismatch), the scenario's lost motor replaced by each of ``--motors`` (``faults[0].motor``),
``--gains`` a JSON dict of overrides of the reduced-attitude mode's ``DEFAULT_GAINS``.
Cases: ``hover`` = ``paper_a`` (motor lost at 8.5 s with the roll-gyro bias),
``circle`` = ``motor_loss_circle`` (circle_gusts with the mismatch, lost at 10 s),
``step`` = ``motor_loss_step`` (lost 0.8 s into a 2 m step). Per case and rotor: runs
that keep control, altitude loss after t_f (median, max), horizontal peak from t_f
(median, max), max tilt after t_f (median, max), a healthy motor isolated (runs).

``--step-families``: instead, the no-fault 3.6 m step (``step``) for every family
(``aftdo, smc, smc_robust, adrc, pid``): runs that keep control, max tilt, the
horizontal distance to the target 3 s after the step's end of the shaped reference.
"""
import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))   # bench/, also when loaded by path
from _tables import fmt, med, run_all, seed_range, top  # noqa: E402

CASES = {'hover': 'paper_a', 'circle': 'motor_loss_circle', 'step': 'motor_loss_step'}
FAMILIES = ('aftdo', 'smc', 'smc_robust', 'adrc', 'pid')


def scenario(name: str, seed: int, motor=None, omega_max=None, estimator='shared',
             post_fault=None):
    """Scenario ``name`` with its actuator fault on ``motor`` (and ``omega_max`` rad/s;
    ``post_fault`` s of flight after the fault time when given)."""
    from aftdo_ros.core.scenario import load_scenario
    sc = load_scenario(name, seed=seed, estimator=estimator)
    if post_fault is not None and sc.fault_time is not None:
        sc = sc.with_overrides(duration=min(sc.duration, sc.fault_time + float(post_fault)))
    if motor is not None:
        sc = sc.with_overrides(faults=[replace(f, motor=int(motor))
                                       if f.kind in ('motor_failure', 'loe') else f
                                       for f in sc.faults])
    if omega_max is not None:
        sc = sc.with_overrides(params=replace(sc.params, omega_max=float(omega_max)))
    return sc


def one(job):
    """Metrics of one run: ``(case, scenario, controller, motor, seed, omega_max,
    estimator, post_fault[, gains])``."""
    case, name, controller, motor, seed, omega_max, estimator, post_fault = job[:8]
    from aftdo_ros.core.controllers import reduced_attitude
    from aftdo_ros.core.simulator import simulate
    reduced_attitude.DEFAULT_GAINS.update(job[8] if len(job) > 8 else {})
    m = simulate(scenario(name, seed, motor, omega_max, estimator, post_fault),
                 controller).metrics()
    keep = ('loss_of_control', 'loss_of_control_reason', 'loss_of_control_time_s',
            'max_altitude_loss_m', 'horizontal_error_peak_m', 'max_tilt_post_fault_deg',
            'max_tilt_deg', 'fault_detected_motor', 'fault_detected_motors',
            'fault_detection_delay_s', 'rms_error_m')
    out = {k: m.get(k) for k in keep}
    out.update(case=case, controller=controller, motor=motor, seed=seed)
    return out


def _false_isolation(m) -> bool:
    """True when a motor other than the lost one was isolated."""
    got = m.get('fault_detected_motors') or ([m['fault_detected_motor']]
                                             if m.get('fault_detected_motor') else [])
    return any(int(g) != int(m['motor']) for g in got) if m['motor'] else bool(got)


def loss_table(rows, cases, motors) -> list:
    """One summary dict per (case, motor)."""
    out = []
    for case in cases:
        for mot in motors:
            r = [m for m in rows if m['case'] == case and m['motor'] == mot]
            out.append({
                'case': case, 'motor': mot, 'runs': len(r),
                'survived': sum(not m['loss_of_control'] for m in r),
                'lost_seeds': [m['seed'] for m in r if m['loss_of_control']],
                'alt_loss_median_m': med([m['max_altitude_loss_m'] for m in r]),
                'alt_loss_max_m': top([m['max_altitude_loss_m'] for m in r]),
                'hpeak_median_m': med([m['horizontal_error_peak_m'] for m in r]),
                'hpeak_max_m': top([m['horizontal_error_peak_m'] for m in r]),
                'tilt_median_deg': med([m['max_tilt_post_fault_deg'] for m in r]),
                'tilt_max_deg': top([m['max_tilt_post_fault_deg'] for m in r]),
                'false_isolations': sum(_false_isolation(m) for m in r)})
    return out


def family_table(rows) -> list:
    """One summary dict per family of the no-fault step."""
    out = []
    for fam in FAMILIES:
        r = [m for m in rows if m['controller'] == fam]
        if not r:
            continue
        out.append({'controller': fam, 'runs': len(r),
                    'survived': sum(not m['loss_of_control'] for m in r),
                    'lost_seeds': [m['seed'] for m in r if m['loss_of_control']],
                    'tilt_median_deg': med([m['max_tilt_deg'] for m in r]),
                    'tilt_max_deg': top([m['max_tilt_deg'] for m in r]),
                    'rms_median_m': med([m['rms_error_m'] for m in r]),
                    'isolations': sum(bool(m['fault_detected_motor']) for m in r)})
    return out


def print_loss(tab) -> None:
    """The per-rotor table as Markdown."""
    print('| case | motor | survived | alt loss median / max (m) | horizontal peak median /'
          ' max (m) | max tilt after t_f median / max (deg) | healthy motor isolated |')
    print('| --- | --- | --- | --- | --- | --- | --- |')
    for t in tab:
        print(f"| {t['case']} | {t['motor']} | {t['survived']}/{t['runs']} | "
              f"{fmt(t['alt_loss_median_m'], 3)} / {fmt(t['alt_loss_max_m'], 3)} | "
              f"{fmt(t['hpeak_median_m'])} / {fmt(t['hpeak_max_m'])} | "
              f"{fmt(t['tilt_median_deg'], 1)} / {fmt(t['tilt_max_deg'], 1)} | "
              f"{t['false_isolations']} |")
        if t['lost_seeds']:
            print(f"  {t['case']} motor {t['motor']} lost control: seeds {t['lost_seeds']}",
                  file=sys.stderr)


def print_families(tab) -> None:
    """The no-fault step table as Markdown."""
    print('| controller | survived | max tilt median / max (deg) | RMS error median (m) |'
          ' runs with an isolation |')
    print('| --- | --- | --- | --- | --- |')
    for t in tab:
        print(f"| {t['controller']} | {t['survived']}/{t['runs']} | "
              f"{fmt(t['tilt_median_deg'], 1)} / {fmt(t['tilt_max_deg'], 1)} | "
              f"{fmt(t['rms_median_m'], 3)} | {t['isolations']} |")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--cases', nargs='+', default=list(CASES), choices=list(CASES))
    p.add_argument('--motors', type=int, nargs='+', default=[1, 2, 3, 4])
    p.add_argument('--seeds', default='1-10', help='first-last')
    p.add_argument('--omega-max', type=float, default=None, help='rad/s (the preset\'s)')
    p.add_argument('--estimator', default='shared', choices=['shared', 'none'])
    p.add_argument('--post-fault', type=float, default=None,
                   help='s of flight after the fault (default: the scenario\'s duration)')
    p.add_argument('--step-families', action='store_true',
                   help='the no-fault 3.6 m step for every family instead')
    p.add_argument('--jobs', type=int, default=2)
    p.add_argument('--gains', default='{}', help='JSON overrides of the mode gains')
    p.add_argument('--json', action='store_true')
    a = p.parse_args(argv)
    gains = json.loads(a.gains)
    seeds = seed_range(a.seeds)
    if a.step_families:
        jobs = [('step', 'step', fam, None, s, a.omega_max, a.estimator, None)
                for fam in FAMILIES for s in seeds]
    else:
        jobs = [(case, CASES[case], 'aftdo', mot, s, a.omega_max, a.estimator, a.post_fault,
                 gains) for case in a.cases for mot in a.motors for s in seeds]
    rows = run_all(one, jobs, a.jobs)
    tab = family_table(rows) if a.step_families else loss_table(rows, a.cases, a.motors)
    if a.json:
        json.dump({'rows': rows, 'table': tab}, sys.stdout, default=str)
        print()
    elif a.step_families:
        print_families(tab)
    else:
        print_loss(tab)
    return 0


if __name__ == '__main__':
    sys.exit(main())
