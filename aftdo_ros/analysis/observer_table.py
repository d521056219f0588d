"""Observers compared on common data: one recorded flight replayed through every observer.

The benchmark's estimation errors depend on the flight (each controller's
own command noise enters ``d_true``, docs/estimation.md), so observers are
compared here on the same data: the measurement and command streams of one
recorded flight (by default AFTDO-FTC's paper_b flight, seed 1), replayed
through each observer with the public :class:`aftdo_ros.core.pipeline.ObserverStage`
and scored against that flight's ``d_true``. Every observer runs with its
documented equal-bandwidth defaults and the scenario's own ``observers:``
(``Scenario.comparison_observers``, no gains file; docs/observers.md#equal-bandwidths),
not the tuned observer its family flies:

- ``steady_pct``, ``transient_pct``, ``peak_pct``, ``time_90_s``: the
  estimation metrics of docs/metrics.md (``core.metrics.estimation_error``) of
  the replayed estimate;
- ``t63_s``: the small-signal 63 % rise time per channel (noise-free step,
  ``core.observers.bandwidth``);
- ``noise_std``: per channel, the std over ``[min(2 s, t_f / 2), t_f)`` (None
  when that holds fewer than two ticks) of the estimate from
  the recorded (noisy) measurement minus the estimate from the noise-free one
  (the flight's true state, no sensor fault before t_f; for the estimated
  input both go through the estimator): the part of ``d_hat`` the benchmark
  noise alone causes, m/s^2 and rad/s^2.

``input='raw'`` feeds the measurement ``y`` (what the observers see in the
benchmark today); ``input='estimated'`` feeds the output of the shared state
estimator (``core.estimation``) in the same layout.
"""
from __future__ import annotations

from dataclasses import replace
import json
from pathlib import Path
import sys
from typing import Optional, Sequence

import numpy as np

from aftdo_ros.core.estimation import StateEstimator
from aftdo_ros.core.metrics import CHANNELS, estimation_error
from aftdo_ros.core.observers import bandwidth
from aftdo_ros.core.pipeline import ObserverStage, observer_params, odometry_wire
from aftdo_ros.core.registry import OBSERVERS
from aftdo_ros.core.scenario import load_scenario
from aftdo_ros.core.simulator import simulate

__all__ = ['replay_observer', 'observer_table', 'table_lines', 'write_observers_json',
           'INPUTS']

#: Inputs the observers can be fed: the raw measurement or the shared estimate.
INPUTS = ('raw', 'estimated')


def _estimated(scenario, y: np.ndarray, run) -> np.ndarray:
    """The shared estimator's output (N, 13) in the measurement layout, fed ``y``
    (N, 13) as estimator_node decodes it (``pipeline.odometry_wire``) and ``run``'s
    commands: what estimator_node publishes."""
    est = StateEstimator(scenario.nominal_params, scenario.control_dt,
                         noise=scenario.describe_noise()['sigma'])
    u = np.full(4, scenario.params.hover_speed)
    out = np.zeros((run.n, 13))
    for k in range(run.n):
        est.step(odometry_wire(y[k]), u, run.t[k])
        out[k] = est.measurement()
        u = run.motor_cmd[k]
    return out


def replay_observer(scenario, name: str, t: np.ndarray, y: np.ndarray,
                    cmd: np.ndarray) -> np.ndarray:
    """``d_hat`` (N, 6) of observer ``name`` fed ``y`` (N, 13; as observer_node decodes
    it from its odometry, ``pipeline.odometry_wire``) and, at tick k, the command of
    tick k-1 (``cmd`` (N, 4) rad/s; the hover command before the first)."""
    stage = ObserverStage(scenario, name)
    u = np.full(4, scenario.params.hover_speed)
    out = np.zeros((len(t), 6))
    for k in range(len(t)):
        out[k] = stage.update(float(t[k]), odometry_wire(y[k]), u)
        u = cmd[k]
    return out


def observer_table(scenario, run, observers: Sequence[str] = OBSERVERS,
                   inputs: Sequence[str] = ('raw',), noise_from: float = 2.0) -> dict:
    """The observer table of one recorded flight (see the module docstring).

    Parameters
    ----------
    scenario : Scenario
        The flight's scenario (nominal model, noise; the observers of
        ``scenario.comparison_observers()``: its own ``observers:``, no gains file).
    run : RunData
        The recorded flight with ``y``, ``motor_cmd``, ``state`` and a fault.
    observers : sequence of str
        Observer names (default all).
    inputs : sequence of str
        Of :data:`INPUTS`.
    noise_from : float
        Start of the noise window, s (the window ends at t_f; it starts at t_f / 2
        when that is earlier).

    Returns
    -------
    dict
        ``{'flight': {...}, 'rows': [{'observer', 'input', 'steady_pct', ...}]}``.
    """
    t_f = run.fault_time
    if t_f is None:
        raise ValueError('observer_table: the flight has no fault')
    scenario = scenario.comparison_observers()
    clean = np.asarray(run.state[:, :13], dtype=float)
    streams = {'raw': (np.asarray(run.y, dtype=float), clean)}
    if 'estimated' in inputs:
        streams['estimated'] = (_estimated(scenario, run.y, run),
                                _estimated(scenario, clean, run))
    noise_from = min(float(noise_from), 0.5 * float(t_f))
    pre = (run.t >= noise_from) & (run.t < t_f)
    rows = []
    for name in observers:
        bw = bandwidth.measure(name, observer_params(scenario, name), scenario.control_dt)
        for inp in inputs:
            y, y_clean = streams[inp]
            d_hat = replay_observer(scenario, name, run.t, y, run.motor_cmd)
            d_clean = replay_observer(scenario, name, run.t, y_clean, run.motor_cmd)
            est = estimation_error(replace(run, d_hat=d_hat), t_f)
            noise = (np.std(d_hat[pre] - d_clean[pre], axis=0) if np.count_nonzero(pre) > 1
                     else None)
            rows.append({
                'observer': name, 'input': inp, 'steady_pct': est['pct'],
                'transient_pct': est['transient_pct'], 'peak_pct': est['peak_pct'],
                'time_90_s': est['time_90_s'], 'channels': est['channels'],
                't63_s': bw['t63_s'],
                'noise_std': (None if noise is None
                              else {c: float(v) for c, v in zip(CHANNELS, noise)})})
    info = run.info or {}
    return {'flight': {'scenario': info.get('scenario'), 'controller': info.get('controller'),
                       'seed': info.get('seed'), 'fault_time_s': float(t_f),
                       'noise': info.get('noise')},
            'noise_window_s': [float(noise_from), float(t_f)], 'rows': rows}


def _f(v, d: int) -> str:
    return 'n/a' if v is None else f'{v:.{d}f}'


def _g(v) -> str:
    return 'n/a' if v is None else f'{v:.3g}'


def table_lines(table: dict) -> list:
    """Markdown lines of the observer table."""
    fl = table['flight']
    lines = ['## Observers on common data', '',
             f'Every observer replayed on the measurement and command streams of one '
             f'recorded flight ({fl["controller"]}, `{fl["scenario"]}`, seed {fl["seed"]}) '
             'and scored against that flight\'s d_true, so the command noise of the '
             'controller that flew it is the same for every observer. t63: small-signal '
             '63 % rise time (noise-free step). Noise std: std of the estimate from the '
             'benchmark noise alone (recorded minus noise-free measurement, over '
             f'[{table["noise_window_s"][0]:g} s, t_f)).', '',
             '| observer | input | steady % | transient % | peak % | 90 % time s | '
             't63 z / roll ms | noise std z (m/s^2) | noise std roll (rad/s^2) |',
             '|---|---|---|---|---|---|---|---|---|']
    for r in table['rows']:
        ns = r['noise_std'] or {}
        lines.append(f'| {r["observer"]} | {r["input"]} | {_f(r["steady_pct"], 2)} | '
                     f'{_f(r["transient_pct"], 1)} | {_f(r["peak_pct"], 0)} | '
                     f'{_f(r["time_90_s"], 2)} | {1e3 * r["t63_s"][2]:.0f} / '
                     f'{1e3 * r["t63_s"][3]:.0f} | {_g(ns.get("z"))} | '
                     f'{_g(ns.get("roll"))} |')
    return lines + ['']


def write_observers_json(table: dict, out_dir: 'str | Path') -> Path:
    """Write ``observers.json`` into ``out_dir``; return its path."""
    path = Path(out_dir) / 'observers.json'
    path.write_text(json.dumps(table, indent=1) + '\n')
    return path


def main(argv: Optional[Sequence[str]] = None) -> int:
    """``python -m aftdo_ros.analysis.observer_table [OUT_DIR]``: the table of paper_b, seed 1,
    AFTDO-FTC's flight, raw and estimated inputs; prints it, writes observers.json."""
    argv = sys.argv[1:] if argv is None else list(argv)
    sc = load_scenario('paper_b')
    table = observer_table(sc, simulate(sc, 'aftdo'), inputs=INPUTS)
    print('\n'.join(table_lines(table)))
    if argv:
        Path(argv[0]).mkdir(parents=True, exist_ok=True)
        print(write_observers_json(table, argv[0]))
    return 0


if __name__ == '__main__':  # pragma: no cover
    raise SystemExit(main())
