"""The training cases and the one cost of ``aftdo tune`` (docs/tuning.md#cost).

Training cases: the scenarios :data:`TRAINING_SCENARIOS` (``config/scenarios/
train_*.yaml``: a no-fault hover, one and two rotors losing effectiveness with
a gyro bias, a wind gust with a gyro bias; paper_b's noise and model
mismatch, the shared estimator), each flown with every seed of
:data:`TRAINING_SEEDS`. Scenarios and seeds are disjoint from the benchmark's
(paper_b, seeds 1-10). The scenarios are loaded without the gains files, so a
candidate's gains replace the built-in defaults only.

Cost of one flight (each term dimensionless; :data:`WEIGHTS` names them)::

    J = rms / E_RMS + response / E_RESPONSE + var / U_REF
        + P_VAR max(var / U_MAX - 1, 0) + P_SAT sat / SAT_REF
        + lost (P_LOST + P_LOST (1 - t_lost / T))

- ``rms``: RMS of the 3-D true position error from ``SETTLE_S`` (1 s) on (m; the
  first second is the start-up from a windless trim, the same for every family);
- ``response``: the largest 3-D deviation of the position error from its mean
  over the last second before the fault, over [t_f, t_f + 10 s] (m; 0 without a
  fault); an offset already there before the fault is not counted;
- ``var``: mean over ticks of ``sum_i |omega_cmd_i(k) - omega_cmd_i(k-1)|``
  (rad/s per tick, the metrics' ``control_variation_rad_s``): command noise,
  with a steep penalty above ``U_MAX``;
- ``sat``: time with any rotor command at a speed limit from ``SETTLE_S`` on (s,
  the metrics' ``saturation_time_s`` without the start-up);
- a loss of control (the simulator's rule) adds ``P_LOST`` plus up to ``P_LOST``
  more the earlier it happens (the flight stops there).

The cost of a candidate is the mean of ``J`` over the cases. The same cases,
weights and references for every family. The fault response carries the
largest weight (the benchmark scores it); ``var <= U_MAX``, ``sat <= SAT_MAX``
and no loss of control are the constraints a flight is *feasible* under
(:func:`feasible`, used by ``aftdo tune --check``).
"""
import math
import time
from dataclasses import replace
from typing import Sequence

import numpy as np

from aftdo_ros.core.errors import ConfigError
from aftdo_ros.core.scenario import load_scenario
from aftdo_ros.core.simulator import simulate

#: Training scenarios (config/scenarios/), none of them a benchmark scenario.
TRAINING_SCENARIOS = ('train_hover', 'train_loe_one', 'train_loe_two', 'train_gust')
#: Training seeds (the benchmark uses 1-10).
TRAINING_SEEDS = (101, 102)
#: The benchmark's seeds: a training seed must not be one of them.
BENCHMARK_SEEDS = tuple(range(1, 11))
#: References and penalty weights of the cost (see the module docstring).
WEIGHTS = {'E_RMS': 0.02, 'E_RESPONSE': 0.01, 'U_REF': 100.0, 'U_MAX': 40.0, 'P_VAR': 5.0,
           'SAT_REF': 0.2, 'P_SAT': 5.0, 'P_LOST': 100.0}
#: Start-up excluded from ``rms`` and ``sat`` (s).
SETTLE_S = 1.0
#: Longest saturation of a feasible flight (s; the benchmark's 0.2 s before the fault).
SAT_MAX = 0.2
#: Fault-response window after the fault (s) and pre-fault averaging window (s).
RESPONSE_WINDOW_S = 10.0
PRE_FAULT_S = 1.0


def training_cases(scenarios: Sequence[str] = TRAINING_SCENARIOS,
                   seeds: Sequence[int] = TRAINING_SEEDS, duration=None,
                   estimator: str = 'shared', noise_scale=None) -> list:
    """The training flights: one Scenario per (scenario, seed), loaded without gains files.

    ``duration`` (s) shortens every case (tests); ``estimator`` and
    ``noise_scale`` as ``load_scenario``.
    """
    bad = sorted(set(int(s) for s in seeds) & set(BENCHMARK_SEEDS))
    if bad:
        raise ConfigError(f'tune: training seeds must be disjoint from the benchmark\'s '
                          f'1-10, got {bad}')
    cases = []
    for name in scenarios:
        base = load_scenario(name, estimator=estimator, noise_scale=noise_scale,
                             shipped_gains=False)
        if duration is not None:
            base = replace(base, duration=min(float(duration), base.duration))
        for seed in seeds:
            cases.append(replace(base, seed=int(seed)))
    return cases


def flight_terms(res, scenario) -> dict:
    """The cost terms of one flight (``SimResult``): rms, response, var, sat, lost."""
    t = res.t
    err = res.pos_true - res.pos_ref
    n = len(t)
    late = t >= SETTLE_S
    rms = (float(np.sqrt(np.mean(np.sum(err[late] ** 2, axis=1)))) if np.any(late)
           else math.inf)
    response = 0.0
    t_f = scenario.fault_time
    if t_f is not None and n:
        pre = (t >= t_f - PRE_FAULT_S) & (t < t_f)
        e_pre = err[pre].mean(axis=0) if np.any(pre) else np.zeros(3)
        win = (t >= t_f) & (t <= t_f + RESPONSE_WINDOW_S)
        if np.any(win):
            response = float(np.max(np.linalg.norm(err[win] - e_pre, axis=1)))
    cmd = res.motor_cmd
    var = float(np.mean(np.sum(np.abs(np.diff(cmd, axis=0)), axis=1))) if n > 1 else 0.0
    p = scenario.params
    lo, hi = p.omega_min, p.omega_max
    at = np.any((cmd <= lo * (1 + 1e-6)) | (cmd >= hi * (1 - 1e-6)), axis=1)
    sat = float(np.count_nonzero(at & late) * scenario.control_dt)
    loc = res.loss_of_control or {}
    lost = bool(loc.get('lost')) or not np.all(np.isfinite(err))
    t_lost = loc.get('time_s')
    if lost and t_lost is None:
        t_lost = float(t[-1]) if n else 0.0
    return {'rms_m': rms, 'response_m': response, 'var_rad_s': var, 'sat_s': sat,
            'lost': lost, 't_lost_s': t_lost if lost else None}


def flight_cost(terms: dict, duration: float) -> float:
    """``J`` of one flight from :func:`flight_terms` (see the module docstring)."""
    w = WEIGHTS
    if terms['lost']:
        frac = 1.0 - min(max(float(terms['t_lost_s'] or 0.0) / duration, 0.0), 1.0)
        return w['P_LOST'] * (1.0 + frac)
    j = terms['rms_m'] / w['E_RMS'] + terms['response_m'] / w['E_RESPONSE']
    j += terms['var_rad_s'] / w['U_REF']
    j += w['P_VAR'] * max(terms['var_rad_s'] / w['U_MAX'] - 1.0, 0.0)
    j += w['P_SAT'] * terms['sat_s'] / w['SAT_REF']
    return float(j) if math.isfinite(j) else 2.0 * w['P_LOST']


def feasible(terms: dict) -> bool:
    """The flight keeps the constraints: no loss of control, ``var <= U_MAX``,
    ``sat <= SAT_MAX``."""
    return (not terms['lost'] and terms['var_rad_s'] <= WEIGHTS['U_MAX']
            and terms['sat_s'] <= SAT_MAX)


class Objective:
    """The cost of a candidate on the training cases (picklable: a map of workers).

    Parameters
    ----------
    family, observer : str
        The family and the observer it flies with.
    cases : list of Scenario
        :func:`training_cases`.
    base_observers : dict, optional
        Observer parameters every candidate starts from (``{observer: {key: value}}``,
        e.g. the shipped ones of another observer); a candidate's replace them.
    """

    def __init__(self, family: str, observer: str, cases: list,
                 base_observers: dict | None = None) -> None:
        self.family = family
        self.observer = observer
        self.cases = list(cases)
        self.base_observers = dict(base_observers or {})
        self.evaluations = 0
        self.sim_wall_s = 0.0

    def flights(self, gains: dict, observers: dict, metrics: bool = False) -> list:
        """Fly every case with the family's ``gains`` ``{loop: {key: v}}`` and
        ``observers``; return per case ``{'terms', 'cost'[, 'metrics']}``."""
        obs = {**self.base_observers}
        for name, kw in (observers or {}).items():
            obs[name] = {**obs.get(name, {}), **kw}
        out = []
        t0 = time.perf_counter()
        for sc in self.cases:
            run_sc = replace(sc, gains={**sc.gains, self.family: gains}, observers=obs)
            res = simulate(run_sc, self.family, observer=self.observer)
            terms = flight_terms(res, run_sc)
            row = {'scenario': sc.name, 'seed': sc.seed, 'terms': terms,
                   'cost': flight_cost(terms, sc.duration)}
            if metrics:
                row['metrics'] = res.metrics()
            out.append(row)
        self.sim_wall_s += time.perf_counter() - t0
        self.evaluations += 1
        return out

    def cost(self, gains: dict, observers: dict) -> float:
        """Mean ``J`` over the cases."""
        return float(np.mean([r['cost'] for r in self.flights(gains, observers)]))


def summary(flights: list) -> dict:
    """Mean cost, mean terms and (with metrics) mean overshoot / fault response over the
    fault cases of :meth:`Objective.flights`."""
    out = {'cost': float(np.mean([f['cost'] for f in flights])),
           'lost': int(sum(bool(f['terms']['lost']) for f in flights)),
           'feasible': all(feasible(f['terms']) for f in flights)}
    for key in ('rms_m', 'response_m', 'var_rad_s', 'sat_s'):
        out[key] = float(np.mean([f['terms'][key] for f in flights]))
    ms = [f['metrics'] for f in flights if 'metrics' in f]
    for key in ('overshoot_pct', 'fault_response_pct'):
        vals = [m[key] for m in ms if m.get(key) is not None]
        out[key] = float(np.mean(vals)) if vals else None
    return out
