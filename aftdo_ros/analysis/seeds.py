"""The multi-seed benchmark: many seeds, measured observer bandwidths, a robustness
curve, and the report sections that say what the paper comparison does and does not mean.

Everything runs offline (:func:`aftdo_ros.core.simulator.simulate`, the same
stages the node graph runs, bit for bit). Seeds are ``base, base + 1, ...,
base + N - 1``; every controller flies every seed with the same sensor-noise
sequence (common random numbers, ``core.faults.noise``).

- :func:`run_seeds`: metrics of every (controller, seed).
- :func:`run_configs`: metrics of every (configuration, seed), a configuration
  being a controller, an observer, an estimator and a noise scale (the ablation,
  ``analysis.ablation``), all in one pool of workers.
- :func:`summarise`: median and 10-90 % range of each metric per controller
  (None values left out and counted), loss-of-control count.
- :func:`robustness`: per controller, the highest noise scale of a list at
  which no seed loses control (docs/metrics.md#loss-of-control),
  scanning upwards and stopping at the first scale with a loss.
- :func:`observer_bandwidths`: the measured 63 % rise times of the observers
  of a scenario (``core.observers.bandwidth``).
- :func:`report_sections`: the markdown of all of it, plus the paper caveats.
"""
from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
import math
import multiprocessing as mp
from typing import Optional, Sequence, Tuple

import numpy as np

from aftdo_ros.analysis.columns import columns
from aftdo_ros.analysis.paper import CONTROLLER_NAMES
from aftdo_ros.core.observers import bandwidth, make_observer
from aftdo_ros.core.pipeline import observer_params
from aftdo_ros.core.scenario import load_scenario
from aftdo_ros.core.simulator import simulate

__all__ = ['SUMMARY_KEYS', 'run_seeds', 'run_configs', 'Config', 'summarise', 'robustness',
           'observer_bandwidths', 'report_sections', 'ROBUSTNESS_SCALES', 'agreement']

#: Metrics summarised over seeds, with their table headers and decimals (``columns``).
SUMMARY_KEYS = columns(('overshoot_pct', 'fault_response_pct', 'estimation_error_pct',
                        'estimation_error_transient_pct', 'estimation_peak_pct',
                        'estimation_time_90_s', 'recovery_time_s', 'max_tilt_deg'))
#: Noise scales of the robustness curve (x the scenario's sigmas).
ROBUSTNESS_SCALES = (1.0, 2.0, 3.0, 4.0, 6.0, 8.0)


def _one(job):
    scenario, controller, seed, noise_scale, model, duration, estimator, observer = job
    sc = load_scenario(scenario, seed=seed, noise_scale=noise_scale, model=model,
                       duration=duration, estimator=estimator)
    m = simulate(sc, controller, observer).metrics()
    return controller, seed, noise_scale, m


def _map(jobs, workers: int):
    if workers <= 1 or len(jobs) <= 1:
        return [_one(j) for j in jobs]
    ctx = mp.get_context('spawn')
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as ex:
        return list(ex.map(_one, jobs, chunksize=max(1, len(jobs) // (4 * workers))))


def run_seeds(scenario: str, controllers: Sequence[str], seeds: Sequence[int], *,
              noise_scale: Optional[float] = None, model: Optional[str] = None,
              duration: Optional[float] = None, estimator: Optional[str] = None,
              workers: int = 2) -> dict:
    """``{controller: [metrics of seed s, ...]}`` (seed order) of the offline runs
    (``estimator``: ``shared`` or ``none``, None: the scenario's)."""
    by = run_configs(scenario, [(c, None, estimator, noise_scale) for c in controllers],
                     seeds, model=model, duration=duration, workers=workers)
    return {c: by[(c, None, estimator, noise_scale)] for c in controllers}


#: One configuration of :func:`run_configs`: ``(controller, observer, estimator,
#: noise_scale)``; observer None: the family's default, estimator None: the scenario's,
#: noise_scale None: the scenario's.
Config = Tuple[str, Optional[str], Optional[str], Optional[float]]


def run_configs(scenario: str, configs: Sequence[Config], seeds: Sequence[int], *,
                model: Optional[str] = None, duration: Optional[float] = None,
                workers: int = 2) -> dict:
    """``{config: [metrics of seed s, ...]}`` (seed order) of the offline runs of every
    configuration (:data:`Config`) over ``seeds``, in one pool of ``workers`` processes."""
    configs = [tuple(c) for c in configs]
    jobs = [(scenario, c, int(s), k, model, duration, e, o)
            for (c, o, e, k) in configs for s in seeds]
    results = _map(jobs, workers)
    return {cfg: [m for _c, _s, _k, m in results[i * len(seeds):(i + 1) * len(seeds)]]
            for i, cfg in enumerate(configs)}


def _stats(values) -> dict:
    vals = [float(v) for v in values if v is not None and math.isfinite(float(v))]
    if not vals:
        return {'median': None, 'p10': None, 'p90': None, 'n': 0}
    a = np.asarray(vals)
    return {'median': float(np.median(a)), 'p10': float(np.percentile(a, 10)),
            'p90': float(np.percentile(a, 90)), 'n': int(a.size)}


def summarise(by_controller: dict, keys=SUMMARY_KEYS) -> dict:
    """Per controller (or any key): ``{metric: {median, p10, p90, n}}`` for the metrics of
    ``keys`` (``(key, header, decimals)`` rows), ``runs``, ``loss_of_control``."""
    out = {}
    for c, ms in by_controller.items():
        row = {key: _stats([m.get(key) for m in ms]) for key, _h, _d in keys}
        row['runs'] = len(ms)
        row['loss_of_control'] = int(sum(bool(m.get('loss_of_control')) for m in ms))
        row['seeds'] = [m.get('seed') for m in ms]
        out[c] = row
    return out


def robustness(scenario: str, controllers: Sequence[str], seeds: Sequence[int], *,
               scales: Sequence[float] = ROBUSTNESS_SCALES, model: Optional[str] = None,
               duration: Optional[float] = None, estimator: Optional[str] = None,
               workers: int = 2) -> dict:
    """Per controller: ``{'survived': highest scale with no loss over the seeds (0.0 if
    none), 'first_loss': scale of the first loss or None, 'losses': {scale: n}}``."""
    out = {c: {'survived': 0.0, 'first_loss': None, 'losses': {}} for c in controllers}
    alive = list(controllers)
    for k in scales:
        if not alive:
            break
        jobs = [(scenario, c, int(s), float(k), model, duration, estimator, None)
                for c in alive for s in seeds]
        lost = {c: 0 for c in alive}
        for c, _s, _k, m in _map(jobs, workers):
            lost[c] += int(bool(m.get('loss_of_control')))
        for c in list(alive):
            out[c]['losses'][float(k)] = lost[c]
            if lost[c]:
                out[c]['first_loss'] = float(k)
                alive.remove(c)
            else:
                out[c]['survived'] = float(k)
    return out


def observer_bandwidths(scenario) -> dict:
    """``{observer: {'t63_s': [6], 'bandwidth_rad_s': [6], 'params': {...}}}`` measured on
    the observers of the comparison (``pipeline.observer_params`` of
    ``scenario.comparison_observers()``: the scenario's own ``observers:``, no gains
    file, so the ESO's and NDO's bandwidths are matched to the AFTDO's,
    docs/observers.md#equal-bandwidths; each family flies its tuned observer)."""
    scenario = scenario.comparison_observers()
    out = {}
    for name in ('aftdo', 'eso', 'ndo'):
        p = observer_params(scenario, name)
        r = bandwidth.measure(name, p, scenario.control_dt)
        used = make_observer(name, p).params
        r['params'] = {k: np.asarray(v, dtype=float).round(6).tolist() for k, v in used.items()}
        out[name] = r
    return out


def agreement(graph: dict, offline: dict, keys=None) -> dict:
    """Relative differences (fraction) of the graph run's metrics to the offline run of the
    same seed: ``{key: rel}`` for every numeric key both have (None where both None)."""
    keys = keys or [k for k, _h, _d in SUMMARY_KEYS] + ['rms_error_m', 'overshoot_m']
    out = {}
    for k in keys:
        a, b = graph.get(k), offline.get(k)
        if a is None and b is None:
            out[k] = None
            continue
        if a is None or b is None:
            out[k] = math.inf
            continue
        out[k] = abs(float(a) - float(b)) / max(abs(float(b)), 1e-12)
    return out


def _cell(st: dict, d: int) -> str:
    if st['median'] is None:
        return 'n/a'
    txt = f'{st["median"]:.{d}f} [{st["p10"]:.{d}f}, {st["p90"]:.{d}f}]'
    return txt


def report_sections(scenario_name: str, summary: dict, *, seeds: Sequence[int],
                    noise: dict, model: dict, bandwidths: Optional[dict] = None,
                    robust: Optional[dict] = None, graph_agreement: Optional[dict] = None,
                    paper: bool = False) -> list:
    """Markdown lines: the multi-seed table, bandwidths, robustness curve, caveats."""
    lines = [f'## Benchmark over {len(seeds)} seeds (offline)', '',
             f'Scenario `{scenario_name}`, seeds {seeds[0]}..{seeds[-1]}, every controller on '
             f'the same noise sequence per seed. Sensor noise scale {noise.get("scale")} x '
             f'(1 sigma: position {noise["sigma"]["position"]} m, velocity '
             f'{noise["sigma"]["velocity"]} m/s, attitude {noise["sigma"]["attitude"]} rad, '
             f'body rate {noise["sigma"]["body_rate"]} rad/s); nominal model '
             + ('exact' if model.get('exact') else
                ', '.join(f'{k} x{v:g}' for k, v in model['factors'].items() if v != 1.0))
             + '. Cells: median [10 %, 90 %] over the seeds (n/a where undefined: no '
             'estimator, or never settled for the 90 % time).', '']
    head = ['controller', 'runs', 'lost'] + [h for _k, h, _d in SUMMARY_KEYS]
    lines += ['| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)]
    for c, row in summary.items():
        cells = [CONTROLLER_NAMES.get(c, c), str(row['runs']), str(row['loss_of_control'])]
        cells += [_cell(row[k], d) for k, _h, d in SUMMARY_KEYS]
        lines.append('| ' + ' | '.join(cells) + ' |')
    lines.append('')
    if graph_agreement:
        worst = {c: max((v for v in a.values() if v is not None), default=0.0)
                 for c, a in graph_agreement.items()}
        lines += ['Graph run vs the offline run of the same seed (largest relative '
                  'difference over the metrics above): '
                  + ', '.join(f'{c} {100 * w:.3g} %' for c, w in worst.items()) + '.', '']
    if bandwidths:
        lines += ['## Observer bandwidths (measured)', '',
                  'Small-signal 63 % rise time of the disturbance estimate to a 1e-3 step '
                  '(no noise, `observers/bandwidth.py`) and the bandwidth 1/t63. The ESO\'s '
                  'w_o and the NDO\'s l are tuned per channel to the AFTDO\'s rise time '
                  '(equal bandwidths: any advantage of the AFTDO comes from its nonlinear '
                  'and adaptive terms, which act on larger errors).', '',
                  '| observer | t63 x y z (ms) | t63 roll pitch yaw (ms) | bandwidth '
                  'translation / rotation (rad/s) |', '|---|---|---|---|']
        for name, r in bandwidths.items():
            t = [1e3 * v for v in r['t63_s']]
            b = r['bandwidth_rad_s']
            lines.append(f'| {name} | {t[0]:.0f} {t[1]:.0f} {t[2]:.0f} | {t[3]:.0f} {t[4]:.0f} '
                         f'{t[5]:.0f} | {b[0]:.2f} / {b[3]:.2f} |')
        lines.append('')
    if robust:
        lines += ['## Robustness to sensor noise', '',
                  'Highest noise scale (x the sigmas above) at which no seed loses control '
                  '(tilt > 90 deg, ground, or rotor saturation for over 2 s), scanning '
                  + ', '.join(f'{k:g}' for k in sorted({k for r in robust.values()
                                                       for k in r['losses']})) + ':', '',
                  '| controller | survived scale | first scale with a loss (lost seeds) |',
                  '|---|---|---|']
        for c, r in robust.items():
            fl = r['first_loss']
            lost = f'{fl:g} ({r["losses"][fl]} of {len(seeds)})' if fl is not None else \
                'none up to the largest scale'
            lines.append(f'| {CONTROLLER_NAMES.get(c, c)} | {r["survived"]:g} | {lost} |')
        lines.append('')
    if paper:
        lines += ['## What the paper comparison does not mean', '',
                  '- Vehicle: the realistic preset (2 kg, inertia 0.025/0.025/0.045 kg m^2), '
                  'about 50x smaller inertia than Table 1\'s 1.25/2.5 kg m^2, which is '
                  'physically implausible for 2 kg on 0.2 m arms.',
                  '- Gains: the attitude loop is not Table 2\'s (k = 60, delta = 15 saturate '
                  'these motors); all families share one linear bandwidth per loop.',
                  '- Noise and mismatch: this benchmark adds sensor noise and a model '
                  'mismatch (above); the paper states neither. Its figures are for one '
                  'noise-free run.',
                  '- Observers: tuned to equal measured small-signal bandwidths (table '
                  'above); the paper does not give its observer gains.',
                  '- Metric definitions: the paper\'s Table 3 made reproducible (windows, '
                  'faulted channels, the true lumped disturbance against the controllers\' '
                  'nominal model with the nominal motor lag, docs/metrics.md); the paper '
                  'gives none. Its recovery times read as absolute times (1.9 / 3.1 / 2.3 s '
                  'after t_f).',
                  '- "0.00" recovery means the altitude never left the 0.05 m band, not an '
                  'instantaneous recovery.',
                  '- The sensor fault (+0.05 rad/s roll-gyro bias) is our choice; the paper '
                  'does not say which.', '']
    return lines
