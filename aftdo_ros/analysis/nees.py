"""The shared state estimator replayed on recorded flights, and its consistency (NEES).

:func:`replay` runs :class:`aftdo_ros.core.estimation.StateEstimator` over a
run's measurement and command streams (the command applied over the period
ending at each measurement, the hover command before the first) and returns
the estimate and its errors against the run's true state; :func:`nees_summary`
states its consistency: the normalised estimation error squared of
``[p, v]`` (6 degrees of freedom) and of the attitude (3) per tick, its mean and
the share of ticks inside the two-sided 95 % chi-square band.

``python -m aftdo_ros.analysis.nees [SEEDS]`` prints the NEES table of
docs/estimation.md (paper_b without its faults, every family, seeds 1..SEEDS).
"""
from __future__ import annotations

import sys

import numpy as np
from scipy.stats import chi2
import yaml

from aftdo_ros.core.estimation import COV_INDEX, StateEstimator
from aftdo_ros.core.paths import config_dir
from aftdo_ros.core.rotation import quat_multiply
from aftdo_ros.core.scenario import scenario_from_dict
from aftdo_ros.core.simulator import simulate

__all__ = ['replay', 'nees_summary', 'no_fault_scenario']


def _att_error(q_est: np.ndarray, q_true: np.ndarray) -> np.ndarray:
    """Body-frame rotation vector (rad) of ``q_est^-1 (x) q_true`` (small-angle form)."""
    qe = quat_multiply(np.array([-q_est[0], -q_est[1], -q_est[2], q_est[3]]), q_true)
    return 2.0 * (1.0 if qe[3] >= 0.0 else -1.0) * qe[:3]


def replay(scenario, run, params: dict | None = None) -> dict:
    """Replay ``run`` (a RunData with ``y``, ``motor_cmd`` and ``state``) through the estimator.

    Parameters
    ----------
    scenario : Scenario
        The run's scenario: nominal parameters, control period, noise spec (R).
    run : RunData
        The recorded flight (e.g. ``core.simulator.simulate``'s result).
    params : dict, optional
        Estimator parameter overrides (``core.estimation.DEFAULTS``).

    Returns
    -------
    dict
        ``t`` (N,), ``out`` (N, 19) the estimator outputs, ``err`` (N, 9) the errors
        ``[p, v (world), attitude (body rotation vector)]`` estimate minus truth (m,
        m/s, rad), ``raw_err`` (N, 9) the same for the raw measurement, ``nees_pv``
        and ``nees_att`` (N,).
    """
    est = StateEstimator(scenario.nominal_params, scenario.control_dt, params=params,
                         noise=scenario.describe_noise()['sigma'])
    n = run.n
    out = np.zeros((n, 19))
    err = np.zeros((n, 9))
    raw = np.zeros((n, 9))
    nees_pv = np.zeros(n)
    nees_att = np.zeros(n)
    pv = np.r_[COV_INDEX['position'], COV_INDEX['velocity']]
    ia = np.r_[COV_INDEX['attitude']]
    u = np.full(4, scenario.params.hover_speed)
    for k in range(n):
        out[k] = est.step(run.y[k], u, run.t[k])
        u = run.motor_cmd[k]
        x = run.state[k]
        err[k, :6] = out[k, :6] - x[:6]
        err[k, 6:] = -_att_error(out[k, 6:10], x[6:10])
        raw[k, :6] = run.y[k, :6] - x[:6]
        raw[k, 6:] = -_att_error(run.y[k, 6:10], x[6:10])
        C = est.covariance()
        e = err[k, :6]
        nees_pv[k] = e @ np.linalg.solve(C[np.ix_(pv, pv)], e)
        nees_att[k] = err[k, 6:] @ np.linalg.solve(C[np.ix_(ia, ia)], err[k, 6:])
    return {'t': np.asarray(run.t, dtype=float), 'out': out, 'err': err, 'raw_err': raw,
            'nees_pv': nees_pv, 'nees_att': nees_att}


def nees_summary(rep: dict, t0: float = 2.0) -> dict:
    """``{'pv': {...}, 'att': {...}}``: per group the degrees of freedom, mean NEES over
    ``t >= t0`` (s), the share of ticks inside the two-sided 95 % chi-square band and
    the share above it."""
    sel = rep['t'] >= t0
    out = {}
    for key, dof in (('pv', 6), ('att', 3)):
        v = rep['nees_' + key][sel]
        lo, hi = chi2.ppf(0.025, dof), chi2.ppf(0.975, dof)
        out[key] = {'dof': dof, 'mean': float(np.mean(v)),
                    'inside': float(np.mean((v >= lo) & (v <= hi))),
                    'above': float(np.mean(v > hi)), 'band': [float(lo), float(hi)]}
    return out


def no_fault_scenario(name: str = 'paper_b', seed: int = 1, duration: float | None = None):
    """Scenario ``name`` without its ``faults`` (noise, wind and mismatch kept)."""
    data = yaml.safe_load((config_dir() / 'scenarios' / f'{name}.yaml').read_text())
    data.pop('faults', None)
    return scenario_from_dict(data, name=f'{name}_no_fault', seed=seed, duration=duration)


def main(argv=None) -> int:
    """Print the NEES table of docs/estimation.md."""
    argv = sys.argv[1:] if argv is None else argv
    seeds = int(argv[0]) if argv else 3
    print('| controller | seed | NEES p,v mean (6 dof) | inside 95 % band | above | '
          'NEES attitude mean (3 dof) | inside | above |')
    print('|---|---|---|---|---|---|---|---|')
    for controller in ('aftdo', 'smc', 'adrc', 'pid'):
        for seed in range(1, seeds + 1):
            sc = no_fault_scenario(seed=seed)
            s = nees_summary(replay(sc, simulate(sc, controller)))
            print(f'| {controller} | {seed} | {s["pv"]["mean"]:.2f} | '
                  f'{100 * s["pv"]["inside"]:.1f} % | {100 * s["pv"]["above"]:.1f} % | '
                  f'{s["att"]["mean"]:.2f} | {100 * s["att"]["inside"]:.1f} % | '
                  f'{100 * s["att"]["above"]:.1f} % |', flush=True)
    return 0


if __name__ == '__main__':  # pragma: no cover
    sys.exit(main())
