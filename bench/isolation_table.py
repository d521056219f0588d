"""False isolation, isolation time and partial loss (docs/motor_loss.md).

See docs/motor_loss.md#isolation-under-sensor-faults-and-partial-losses.

``python bench/isolation_table.py [--seeds 1-10] [--jobs 2] [--estimator shared]
[--cases all] [--json]``: offline, default noise and model mismatch, AFTDO-FTC.

- Sensor-fault cases: scenario ``paper_b`` (motors 2 and 3 at 90 % speed at
  8.5 s) with its roll-gyro bias replaced by one sensor fault from 8.5 s to
  9.0 s: a freeze, a dropout (probability 0.5 per sample) or a bias step of
  each gyro axis (``p q r``, 0.05 rad/s), attitude axis (``roll pitch yaw``,
  0.05 rad) and velocity axis (``vx vy vz``, 0.2 m/s), each run to 11 s; and
  ``noise x4``: hover in paper_b's wind with no fault and every noise sigma x4. Counted: runs that
  isolate a motor (every motor is healthy or at 81 % thrust: any isolation is
  false) and runs that lose control.
- True losses: ``paper_a`` with each of motors 1-4 lost completely, run to 12 s: runs
  isolated, the right motor, the time to isolate (min, median, max), runs that
  keep control.
- Partial loss: ``paper_b`` without its faults and motor 1 at 70 % speed (49 %
  thrust) from 8.5 s: runs that keep control, runs switched to the
  reduced-attitude mode.
"""
import argparse
import json
import statistics
import sys
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))   # bench/, also when loaded by path
from _tables import run_all, seed_range  # noqa: E402

GYRO, ATT, VEL = ('p', 'q', 'r'), ('roll', 'pitch', 'yaw'), ('vx', 'vy', 'vz')
BIAS = {**{c: 0.05 for c in GYRO}, **{c: 0.05 for c in ATT}, **{c: 0.2 for c in VEL}}
T_F, T_END = 8.5, 9.0
#: Run lengths (s): a sensor-fault run ends 2 s after its fault, a true loss 3.5 s
#: after (the isolation and the first spin-up), a partial loss runs the full 20 s.
T_SENSOR, T_LOSS = 11.0, 12.0


def sensor_cases() -> list:
    """``(name, kind, channel)`` of every sensor-fault case."""
    return [(f'{kind} {ch}', kind, ch) for ch in GYRO + ATT + VEL
            for kind in ('freeze', 'dropout', 'bias')]


def sensor_fault(kind: str, channel: str):
    """The sensor-fault spec of a case (8.5 s to 9.0 s)."""
    from aftdo_ros.core.faults.specs import SensorBias, SensorDropout, SensorFreeze
    if kind == 'freeze':
        return SensorFreeze(channel=channel, start=T_F, end=T_END)
    if kind == 'dropout':
        return SensorDropout(channel=channel, probability=0.5, start=T_F, end=T_END)
    return SensorBias(channel=channel, value=BIAS[channel], start=T_F, end=T_END)


def build(case: str, seed: int, estimator: str):
    """The scenario of one run of ``case`` (module docstring)."""
    from aftdo_ros.core.faults.specs import Loe, MotorFailure, SensorSpec
    from aftdo_ros.core.scenario import load_scenario
    if case.startswith('loss '):
        sc = load_scenario('paper_a', seed=seed, estimator=estimator, duration=T_LOSS)
        motor = int(case.split()[1])
        faults = [replace(f, motor=motor) if isinstance(f, MotorFailure) else f
                  for f in sc.faults]
        return sc.with_overrides(faults=faults)
    if case == 'noise x4':
        sc = load_scenario('paper_b', seed=seed, estimator=estimator, noise_scale=4.0,
                           duration=T_SENSOR)
        return sc.with_overrides(faults=[])
    if case == 'partial 70%':
        sc = load_scenario('paper_b', seed=seed, estimator=estimator)
        return sc.with_overrides(faults=[Loe(motor=1, efficiency=0.7, start=T_F)])
    sc = load_scenario('paper_b', seed=seed, estimator=estimator, duration=T_SENSOR)
    kind, channel = case.split()
    faults = [f for f in sc.faults if not isinstance(f, SensorSpec)]
    return sc.with_overrides(faults=faults + [sensor_fault(kind, channel)])


def one(job) -> dict:
    """Metrics of one run ``(case, seed, estimator)``."""
    case, seed, estimator = job
    from aftdo_ros.core.simulator import simulate
    m = simulate(build(case, seed, estimator), 'aftdo').metrics()
    return {'case': case, 'seed': seed, 'motor': m.get('fault_detected_motor'),
            'delay_s': m.get('fault_detection_delay_s'),
            'mode_s': m.get('fault_mode_switch_s'), 'loss': bool(m['loss_of_control']),
            'loss_reason': m.get('loss_of_control_reason')}


def summary(rows: list, cases: list) -> list:
    """One dict per case."""
    out = []
    for case in cases:
        r = [x for x in rows if x['case'] == case]
        iso = [x for x in r if x['motor'] is not None]
        d = {'case': case, 'runs': len(r), 'isolated': len(iso),
             'isolated_seeds': [x['seed'] for x in iso],
             'mode': sum(x['mode_s'] is not None for x in r),
             'lost_control': sum(x['loss'] for x in r)}
        if case.startswith('loss '):
            want = int(case.split()[1])
            dl = [x['delay_s'] for x in iso if x['motor'] == want]
            d['right_motor'] = len(dl)
            d['delay_ms'] = ([1e3 * min(dl), 1e3 * statistics.median(dl), 1e3 * max(dl)]
                             if dl else None)
        out.append(d)
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--seeds', default='1-10', help='first-last')
    p.add_argument('--jobs', type=int, default=2)
    p.add_argument('--estimator', default='shared')
    p.add_argument('--cases', nargs='+', default=['all'],
                   help="'all', 'sensor', 'losses', 'partial', or case names")
    p.add_argument('--json', action='store_true')
    a = p.parse_args(argv)
    seeds = seed_range(a.seeds)
    groups = {'sensor': [c[0] for c in sensor_cases()] + ['noise x4'],
              'losses': [f'loss {i}' for i in range(1, 5)], 'partial': ['partial 70%']}
    cases = []
    for c in a.cases:
        if c == 'all':
            cases += groups['sensor'] + groups['losses'] + groups['partial']
        else:
            cases += groups.get(c, [c])
    jobs = [(c, s, a.estimator) for c in cases for s in seeds]
    rows = run_all(one, jobs, a.jobs)
    tab = summary(rows, cases)
    if a.json:
        json.dump({'rows': rows, 'table': tab}, sys.stdout)
        print()
        return 0
    n = len(seeds)
    print(f'seeds {seeds[0]}-{seeds[-1]}, estimator {a.estimator}, default noise and '
          'mismatch, aftdo')
    print('| case | healthy motor isolated | lost control |')
    print('| --- | --- | --- |')
    for t in tab:
        if t['case'].startswith(('loss ', 'partial')):
            continue
        which = f" (seeds {t['isolated_seeds']})" if t['isolated'] else ''
        print(f"| {t['case']} | {t['isolated']}/{n}{which} | {t['lost_control']}/{n} |")
    print()
    print('| true loss | isolated (right motor) | time to isolate min / median / max (ms)'
          ' | kept control |')
    print('| --- | --- | --- | --- |')
    for t in tab:
        if t['case'].startswith('loss '):
            dl = '-' if t['delay_ms'] is None else ' / '.join(f'{v:.0f}' for v in t['delay_ms'])
            mot = t['case'].split()[1]
            print(f"| motor {mot} | {t['right_motor']}/{n} | {dl} | "
                  f"{n - t['lost_control']}/{n} |")
    for t in tab:
        if t['case'].startswith('partial'):
            print()
            print('| partial loss | kept control | reduced-attitude mode |')
            print('| --- | --- | --- |')
            print(f"| motor 1 at 70 % speed | {n - t['lost_control']}/{n} | {t['mode']}/{n} |")
    return 0


if __name__ == '__main__':
    sys.exit(main())
