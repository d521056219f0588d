"""Loss isolator replayed over logged runs, per setting (docs/motor_loss.md).

See docs/motor_loss.md#isolation-under-sensor-faults-and-partial-losses (how
``onset_quiet`` was chosen).

``python bench/isolation_replay.py [--seeds 31-50] [--jobs 2] [--logs DIR]
[--estimator shared] [--cases sensor losses] [--set KEY=V,KEY=V ...] [--duration S]
[--build-only] [--json]``: offline, default noise and model mismatch, AFTDO-FTC.

- Build: each run of ``--cases`` and ``--seeds`` without a log in ``--logs`` is run
  (``core.simulator.simulate``) with an isolator that never decides (``threshold``
  -10, ``onset_early`` 0) and logged to ``DIR/<case>_<seed>.npz`` (``t``, ``y`` the
  measurement, ``cmd`` the motor command, ``state`` the true state); existing logs
  are reused (``--duration``: built runs end at ``S`` s, e.g. a short test log).
- Replay: the estimator and observer stages (``core.pipeline``) over the
  logged measurements and commands, then, for each ``--set``, a fresh
  ``LossIsolator`` stepped tick by tick on their outputs (``isolation_step``,
  ``decide``) to its first decision. Until a run's first decision the isolator acts
  on nothing, and the stages' outputs do not depend on the isolator's parameters, so
  the first decision is the closed loop's (``test/test_isolation_replay.py``). A
  setting may change only the isolator's parameters, not the effectiveness
  estimator's (``tau_filter``, ``f_floor``).
- Cases: ``sensor`` the 27 sensor-fault cases and ``noise x4`` of
  ``bench/isolation_table.py`` (any decision is false); ``losses`` ``loss920 1`` to
  ``loss920 4``: paper_a at ``omega_max`` 920 rad/s with each rotor lost, run to
  9.5 s; ``partial`` motor 1 at 70 % speed; or case names.
- Printed: per setting, the false isolations of the sensor runs (which) and the true
  losses isolated with the right motor and their times (ms after the loss, with
  counts). Without ``--set``: the grid of docs/motor_loss.md (quiet test off,
  ``onset_quiet`` 0.075, 0.08, 0.12, and 0.08 with ``onset_margin`` 0.01 and 0).
"""
import argparse
from collections import Counter
import json
import os
import sys
from pathlib import Path

from numba import njit
import numpy as np

from aftdo_ros.core.diagnosis.isolation import isolation_step

sys.path.insert(0, str(Path(__file__).resolve().parent))   # bench/, also when loaded by path
from _tables import run_all, seeds_of  # noqa: E402
import isolation_table as it  # noqa: E402
import motor_loss_table as mt  # noqa: E402

#: The isolator of a logged run: it never decides.
NO_DECISION = {'threshold': -10.0, 'onset_early': 0.0}
#: The effectiveness estimator's parameters: part of the logged stages, not replayable.
NOT_REPLAYED = ('tau_filter', 'f_floor')
OMEGA_LOSS, T_LOSS = 920.0, 9.5
GRID = ['onset_quiet=0', 'onset_quiet=0.075', 'onset_quiet=0.08', 'onset_quiet=0.12',
        'onset_quiet=0.08,onset_margin=0.01', 'onset_quiet=0.08,onset_margin=0']
#: Columns of a stage-output row (``stage_rows``): y_hat 0-12, x2 13-18, a 19-24,
#: u 25-28, the command 29-32, the d_hat effectiveness 33-36, roll 37, pitch 38,
#: paired 39, t 40.
_EFF, _T = slice(33, 37), 40


def groups() -> dict:
    """The case groups of ``--cases``."""
    return {'sensor': [c[0] for c in it.sensor_cases()] + ['noise x4'],
            'losses': [f'loss920 {m}' for m in range(1, 5)], 'partial': ['partial 70%']}


def scenario(case: str, seed: int, estimator: str = 'shared', duration=None):
    """The scenario of one run of ``case`` (module docstring), to ``duration`` s when
    given (the case's run length otherwise)."""
    if case.startswith('loss920 '):
        sc = mt.scenario(int(case.split()[1]), seed, OMEGA_LOSS, 'paper_a', estimator,
                         duration or T_LOSS)
    else:
        sc = it.build(case, seed, estimator)
        if duration is not None:
            sc = sc.with_overrides(duration=float(duration))
    return sc


def without_decision(sc):
    """``sc`` with an isolator that never decides (:data:`NO_DECISION`)."""
    object.__setattr__(sc, 'isolation', {**(getattr(sc, 'isolation', None) or {}),
                                         **NO_DECISION})
    return sc


def log_path(logs, case: str, seed: int) -> Path:
    """The log file of one run."""
    return Path(logs) / f"{case.replace(' ', '_').replace('%', '')}_{seed}.npz"


def build_one(job) -> str:
    """Run and log one run ``(case, seed, estimator, logs, duration)`` unless its log
    exists; the log's path."""
    case, seed, estimator, logs, duration = job
    fn = log_path(logs, case, seed)
    if not fn.exists():
        from aftdo_ros.core.simulator import simulate
        res = simulate(without_decision(scenario(case, seed, estimator, duration)), 'aftdo')
        tmp = fn.with_name(fn.stem + '.tmp.npz')
        np.savez_compressed(tmp, t=res.t, y=res.y, cmd=res.motor_cmd, state=res.state)
        os.replace(tmp, fn)
    return str(fn)


@njit(cache=True)
def next_hypothesis(s, R, k):
    """The first row ``k' >= k`` of the stage outputs ``R`` at which ``isolation_step``
    (record ``s``) returns a hypothesis, and the hypothesis; ``(-1, -1)`` at the end."""
    for kk in range(k, R.shape[0]):
        r = R[kk]
        j = isolation_step(s, r[40], r[0:13], r[13:19], r[19:25], r[25:29], r[29:33],
                           r[39] != 0.0, r[37], r[38])
        if j >= 0:
            return kk, j
    return -1, -1


def stage_rows(sc, log) -> np.ndarray:
    """The stage outputs (N, 41) of ``sc``'s logged run ``log`` (``np.load``): the
    estimator and observer stages (``pipeline.EstimatorStage``, ``ObserverStage``,
    with an isolator that never decides) over the logged measurements and commands
    (offline: the command of the previous tick, the hover speed before the first)."""
    from aftdo_ros.core import pipeline
    sc = without_decision(sc)
    est = pipeline.EstimatorStage(sc)
    obs = pipeline.ObserverStage(sc, 'aftdo')
    T = np.asarray(log['t'], dtype=float)
    Y, CMD = np.asarray(log['y'], dtype=float), np.asarray(log['cmd'], dtype=float)
    dt = float(sc.control_dt)
    out = np.zeros((len(T), 41))
    cmd_prev = np.full(4, float(sc.params.hover_speed))
    rec = obs.record
    for k, t in enumerate(T):
        y_hat = est.update(float(t), pipeline.odometry_wire(Y[k]), cmd_prev)
        obs.update(float(t), y_hat, cmd_prev)
        r = out[k]
        r[0:13] = y_hat
        r[13:19], r[19:25], r[25:29] = rec.x2, rec.a, rec.u
        r[29:33] = cmd_prev
        r[33:37] = rec.eff.norm
        r[37], r[38] = rec.x1[3], rec.x1[4]
        r[39] = k > 0 and abs(t - T[k - 1] - dt) <= 1e-3 * dt
        r[40] = t
        cmd_prev = CMD[k]
    return out


def first_decision(sc, rows: np.ndarray, setting: dict) -> dict | None:
    """The isolator's first decision (``LossIsolator.decide``) over ``rows`` with
    the parameters ``setting``, None without one."""
    from aftdo_ros.core.diagnosis.isolation import LossIsolator, isolation_params
    bad = sorted(set(setting) & set(NOT_REPLAYED))
    if bad:
        raise ValueError(f'not replayable (effectiveness estimator): {", ".join(bad)}')
    li = LossIsolator(sc.nominal_params, sc.control_dt, isolation_params(setting))
    k = 0
    while True:
        k, j = next_hypothesis(li.record, rows, k)
        if k < 0:
            return None
        dec = li.decide(j, float(rows[k, _T]), rows[k, _EFF].copy())
        if dec is not None:
            return dec
        k += 1


def t_loss(sc):
    """Time (s) of the scenario's complete motor loss, None without one."""
    return next((f.start for f in sc.faults if f.kind == 'motor_failure'), None)


def replay_one(job) -> dict:
    """``t_loss`` (s, None) and per setting ``(motor, t_detect s)`` of the first decision
    (``dec``, None: no decision) of one logged run ``(case, seed, estimator, logs,
    settings)``."""
    case, seed, estimator, logs, settings = job
    sc = scenario(case, seed, estimator)
    with np.load(log_path(logs, case, seed)) as log:
        rows = stage_rows(sc, log)
    out = []
    for setting in settings:
        d = first_decision(sc, rows, setting)
        out.append(None if d is None else (d['motor'], d['t_detect']))
    return {'t_loss': t_loss(sc), 'dec': out}


def parse_setting(text: str) -> dict:
    """``'onset_quiet=0.08,onset_margin=0.03'`` -> dict (``''``: the defaults)."""
    from aftdo_ros.core.diagnosis.isolation import isolation_params
    out = {}
    for part in filter(None, text.split(',')):
        key, _, val = part.partition('=')
        out[key.strip()] = float(val)
    isolation_params(out)     # refuses unknown keys
    return out


def summary(cases: list, seeds: list, results: dict, n_set: int) -> list:
    """Per setting: the false isolations and the true losses' decisions."""
    out = []
    for i in range(n_set):
        false, loss, other = [], {}, {}
        for case in cases:
            for seed in seeds:
                d = results[(case, seed)]['dec'][i]
                if case.startswith('loss920 '):
                    tf = results[(case, seed)]['t_loss']
                    right = d is not None and d[0] == int(case.split()[1])
                    loss.setdefault(case, []).append(
                        round(1e3 * (d[1] - tf)) if right else None)
                elif case in groups()['sensor']:
                    if d is not None:
                        false.append({'case': case, 'seed': seed, 'motor': d[0],
                                      't_s': round(d[1], 3)})
                else:
                    other.setdefault(case, []).append(d)
        out.append({'false': false, 'loss_ms': loss, 'other': other})
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--seeds', default='31-50', help="'first-last' or 'a,b,c' (training)")
    p.add_argument('--jobs', type=int, default=2)
    p.add_argument('--estimator', default='shared')
    p.add_argument('--logs', default='isolation_logs',
                   help='directory of the logged runs (built into, reused)')
    p.add_argument('--cases', nargs='+', default=['sensor', 'losses'],
                   help="'sensor', 'losses', 'partial', or case names")
    p.add_argument('--set', dest='sets', action='append', default=None,
                   help="a setting 'key=value,key=value' of IsolationParams "
                        "(repeat; '' the defaults)")
    p.add_argument('--duration', type=float, default=None,
                   help='run length of built logs (s; default: the case\'s)')
    p.add_argument('--build-only', action='store_true')
    p.add_argument('--json', action='store_true')
    a = p.parse_args(argv)
    seeds = seeds_of(a.seeds)
    cases = []
    for c in a.cases:
        cases += groups().get(c, [c])
    texts = GRID if a.sets is None else a.sets
    settings = [parse_setting(s) for s in texts]
    os.makedirs(a.logs, exist_ok=True)
    pairs = [(c, s) for c in cases for s in seeds]
    run_all(build_one, [(c, s, a.estimator, a.logs, a.duration) for c, s in pairs], a.jobs)
    if a.build_only:
        print(f'{len(pairs)} logs in {a.logs}')
        return 0
    res = run_all(replay_one, [(c, s, a.estimator, a.logs, settings) for c, s in pairs],
                  a.jobs)
    tab = summary(cases, seeds, dict(zip(pairs, res)), len(settings))
    if a.json:
        json.dump({'settings': texts, 'table': tab}, sys.stdout)
        print()
        return 0
    n_sensor = len([c for c in cases if c in groups()['sensor']]) * len(seeds)
    n_loss = len([c for c in cases if c.startswith('loss920 ')]) * len(seeds)
    print(f'seeds {a.seeds}, estimator {a.estimator}, logs {a.logs}, aftdo')
    print(f'| setting | false isolations (of {n_sensor}) | true losses at '
          f'{OMEGA_LOSS:.0f} rad/s (of {n_loss}): ms after the loss x runs |')
    print('| --- | --- | --- |')
    for text, t in zip(texts, tab):
        ms = [v for vs in t['loss_ms'].values() for v in vs]
        hist = ', '.join(f'{v} x{n}' for v, n in sorted(Counter(
            x for x in ms if x is not None).items()))
        missed = sum(x is None for x in ms)
        miss = f', {missed} not or wrongly isolated' if missed else ''
        which = '; '.join(f"{f['case']} seed {f['seed']} motor {f['motor']}"
                          for f in t['false'])
        print(f"| {text or 'defaults'} | {len(t['false'])}{' (' + which + ')' if which else ''}"
              f" | {hist or '-'}{miss} |")
    for text, t in zip(texts, tab):
        for case, ds in t['other'].items():
            print(f"{text or 'defaults'}: {case}: {sum(d is not None for d in ds)} of "
                  f'{len(ds)} decided')
    return 0


if __name__ == '__main__':
    sys.exit(main())
