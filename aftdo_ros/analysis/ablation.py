"""The ablation: law x observer x estimator x noise, over seeds, and the sentences it supports.

Every cell is a configuration ``(law, observer, estimator, noise scale)`` flown
offline over the benchmark seeds by :func:`aftdo_ros.analysis.seeds.run_configs`
(the compiled closed loop, the same run as ``aftdo sim --json`` of that
configuration). Per law the observers are its own (``registry.DEFAULT_OBSERVER``),
the AFTDO and none, without repeats (AFTDO-FTC's own is the AFTDO); each with the
shared estimator and without (``--estimator shared|none``); at noise x1 and x2 of
the scenario's sigmas. Each cell holds the median and 10-90 % range of
:data:`METRICS` and the loss-of-control count.

The report's sentences (:func:`sentences`) are generated from the medians with
one rule (docs/ablation.md): the effect of a factor is the change of the median
when that factor goes from the baseline's level to the AFTDO-FTC scheme's level
(law: the baseline's law -> AFTDO-FTC's; observer: any other -> the AFTDO;
estimator: none -> shared) with the other factors held, in percent of the
baseline's median; ``|change| <= EQUAL_PCT`` reads "within", else "lowers" or
"raises". The result (AFTDO-FTC with the shared estimator against a baseline
with its own observer and the raw measurement) is split into three steps that
sum to it exactly: estimator, then observer, then law; the component whose step
goes the result's way and is the largest carries it. The same result with the
shared estimator on both sides (the fair setting) splits into the observer and
law steps.
"""
from __future__ import annotations

import json
import math
from pathlib import Path
import time
from typing import Optional, Sequence

from aftdo_ros.analysis import seeds as bm
from aftdo_ros.analysis.columns import columns
from aftdo_ros.analysis.paper import CONTROLLER_NAMES
from aftdo_ros.core.errors import ConfigError
from aftdo_ros.core.registry import CONTROLLERS, DEFAULT_OBSERVER, OBSERVER_CHOICES

__all__ = ['METRICS', 'EQUAL_PCT', 'NOISE_SCALES', 'ESTIMATORS', 'OBSERVER_ROLES',
           'configurations', 'run_ablation', 'change', 'sentences', 'section_lines', 'to_json',
           'write_ablation_json', 'cell_id']

#: Metrics of every cell: (key, header, decimals). ``steady_error_m`` is
#: ``|final_error_z_m|`` (the mean altitude error over the last second, docs/metrics.md).
METRICS = columns(('overshoot_pct', 'fault_response_pct', 'steady_error_m',
                   'estimation_error_pct', 'estimation_error_transient_pct',
                   'control_variation_rad_s'))
#: A change of a median within this many percent of the baseline's median reads "within".
EQUAL_PCT = 10.0
#: Noise scales of the ablation (x the scenario's sigmas).
NOISE_SCALES = (1.0, 2.0)
#: Estimators of the ablation: the scheme's level first.
ESTIMATORS = ('shared', 'none')
#: Observer roles per law: its own (``registry.DEFAULT_OBSERVER``), the AFTDO, none.
OBSERVER_ROLES = ('own', 'aftdo', 'none')
#: Metrics the effect sentences speak of (the loss count and estimation have their own).
SENTENCE_METRICS = (('overshoot_pct', 'overshoot'), ('fault_response_pct', 'fault response'))
#: The scheme whose result the ablation explains: (law, observer, estimator).
SCHEME = ('aftdo', 'aftdo', 'shared')
#: Per-seed metrics kept in ablation.json.
PER_SEED_KEYS = ('seed', 'overshoot_pct', 'fault_response_pct', 'final_error_z_m',
                 'estimation_error_pct', 'estimation_error_transient_pct',
                 'control_variation_rad_s', 'loss_of_control', 'observer', 'estimator')


def _name(law: str) -> str:
    return CONTROLLER_NAMES.get(law, law)


def cell_id(cell: Sequence) -> str:
    """``law/observer/estimator/xK`` of a cell key ``(law, observer, estimator, K)``."""
    law, obs, est, k = cell
    return f'{law}/{obs}/{est}/x{float(k):g}'


def configurations(laws: Sequence[str] = CONTROLLERS,
                   observers: Sequence[str] = OBSERVER_ROLES,
                   estimators: Sequence[str] = ESTIMATORS,
                   noise_scales: Sequence[float] = NOISE_SCALES) -> list:
    """The cell keys ``(law, observer, estimator, noise_scale)`` of the ablation.

    ``observers`` are roles (``own``: the law's default observer) or observer names;
    an observer a law already has from an earlier role is not repeated.
    """
    if not laws:
        raise ConfigError('ablation: no laws')
    out = []
    for law in laws:
        if law not in CONTROLLERS:
            raise ConfigError(f'ablation: unknown law {law!r} (one of {", ".join(CONTROLLERS)})')
        names = []
        for role in observers:
            obs = DEFAULT_OBSERVER[law] if role == 'own' else role
            if obs not in OBSERVER_CHOICES:
                raise ConfigError(f'ablation: unknown observer {role!r}')
            if obs not in names:
                names.append(obs)
        out += [(law, o, e, float(k)) for o in names for e in estimators for k in noise_scales]
    return out


def _with_steady(m: dict) -> dict:
    fe = m.get('final_error_z_m')
    return dict(m, steady_error_m=None if fe is None else abs(float(fe)))


def run_ablation(scenario: str, seeds: Sequence[int], *, laws: Sequence[str] = CONTROLLERS,
                 observers: Sequence[str] = OBSERVER_ROLES,
                 estimators: Sequence[str] = ESTIMATORS,
                 noise_scales: Sequence[float] = NOISE_SCALES, model: Optional[str] = None,
                 duration: Optional[float] = None, workers: int = 2) -> dict:
    """Fly every cell over ``seeds`` offline and summarise it.

    Returns
    -------
    dict
        ``{'cells': {cell key: summary row}, 'per_seed': {cell key: [metrics]},
        'n_runs': int, 'wall_time_s': float}``; a summary row is
        :func:`aftdo_ros.analysis.seeds.summarise`'s over :data:`METRICS`.
    """
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ConfigError('ablation: no seeds (--seeds N with N >= 1)')
    cells = configurations(laws, observers, estimators, noise_scales)
    t0 = time.monotonic()
    by = bm.run_configs(scenario, cells, seeds, model=model, duration=duration,
                        workers=workers)
    by = {c: [_with_steady(m) for m in by[c]] for c in cells}
    return {'cells': bm.summarise(by, keys=METRICS), 'per_seed': by,
            'n_runs': len(cells) * len(seeds), 'wall_time_s': time.monotonic() - t0}


def _median(cells: dict, key: tuple, metric: str):
    row = cells.get(key)
    if row is None:
        return None
    return (row.get(metric) or {}).get('median')


def change(before, after, equal_pct: float = EQUAL_PCT) -> Optional[dict]:
    """The change of a median from ``before`` (the baseline's level) to ``after``:
    ``{'rel_pct': 100 (after - before) / |before|, 'verdict': 'within' | 'lowers' |
    'raises'}`` (None when either is None; a zero ``before`` gives an infinite
    ``rel_pct`` unless ``after`` is zero too)."""
    if before is None or after is None:
        return None
    delta = float(after) - float(before)
    if abs(float(before)) > 1e-12:
        rel = 100.0 * delta / abs(float(before))
    else:
        rel = 0.0 if abs(delta) <= 1e-12 else math.copysign(math.inf, delta)
    verdict = 'within' if abs(rel) <= equal_pct + 1e-9 else ('lowers' if delta < 0 else 'raises')
    return {'before': float(before), 'after': float(after), 'rel_pct': rel,
            'verdict': verdict}


def _v(x) -> str:
    return f'{x:.3g}'


def _clause(label: str, ch: dict) -> str:
    """``lowers the overshoot by 25 % (0.4 -> 0.3)`` or ``leaves the overshoot within 3 %``."""
    span = f'({_v(ch["before"])} -> {_v(ch["after"])})'
    if ch['verdict'] == 'within':
        return f'leaves the {label} within {abs(ch["rel_pct"]):.1f} % {span}'
    return f'{ch["verdict"]} the {label} by {abs(ch["rel_pct"]):.0f} % {span}'


def _effect(cells: dict, before: tuple, after: tuple, equal_pct: float) -> list:
    """Clauses of every sentence metric for a step from cell ``before`` to ``after``."""
    out = []
    for metric, label in SENTENCE_METRICS:
        ch = change(_median(cells, before, metric), _median(cells, after, metric), equal_pct)
        if ch is not None:
            out.append(_clause(label, ch))
    return out


def _join(clauses: list) -> str:
    return ' and '.join(clauses)


def _obs_text(obs: str) -> str:
    return 'no observer' if obs == 'none' else f'the {obs.upper()} observer'


def _carry(cells: dict, law: str, k: float, metric: str, label: str, equal_pct: float,
           fair: bool = False) -> Optional[str]:
    """The result on ``metric`` against ``law`` with its own observer, split into steps that
    sum to it: estimator (from the raw measurement), observer, law; ``fair``: both with the
    shared estimator, observer and law steps only. None when a median is missing."""
    own = DEFAULT_OBSERVER[law]
    names = ('estimator', 'observer', 'law')
    path = [(law, own, 'none', k), (law, own, 'shared', k), (law, 'aftdo', 'shared', k),
            SCHEME + (k,)]
    if fair:
        names, path = names[1:], path[1:]
    vals = [_median(cells, c, metric) for c in path]
    if any(v is None for v in vals):
        return None
    total = change(vals[0], vals[-1], equal_pct)
    own_text = 'no observer' if own == 'none' else f'its {own.upper()} observer'
    base = (f'AFTDO-FTC against {_name(law)} with {own_text}, both with the shared estimator'
            if fair else f'AFTDO-FTC with the shared estimator against {_name(law)} with '
            f'{own_text} and the raw measurement')
    lost = [(c, cells[c]) for c in (path[0], path[-1]) if cells[c].get('loss_of_control')]
    note = ''.join(f' ({_name(c[0])} with {_obs_text(c[1])} and estimator {c[2]} lost '
                   f'control in {r["loss_of_control"]} of {r["runs"]} runs)' for c, r in lost)
    if total['verdict'] == 'within':
        return (f'{base}: the {label} is within {abs(total["rel_pct"]):.1f} % '
                f'({_v(vals[0])} -> {_v(vals[-1])}){note}; no component carries a '
                'difference.')
    gap = vals[-1] - vals[0]
    steps = {n: b - a for n, a, b in zip(names, vals[:-1], vals[1:])}
    carrier = max(steps, key=lambda n: steps[n] * math.copysign(1.0, gap))
    shares = ', '.join(f'the {n} {round(100.0 * d / gap) or 0:d} %' for n, d in steps.items())
    return (f'{base}: the scheme {_clause(label, total)}{note}; of that change {shares}: '
            f'the {carrier} carries it.')


def _same_runs(cells, a: tuple, b: tuple) -> bool:
    """Whether cells ``a`` and ``b`` have the same medians of every metric of
    :data:`METRICS` but the estimation errors (the runs flew alike)."""
    keys = [k for k, _h, _d in METRICS if not k.startswith('estimation')]
    pairs = [(_median(cells, a, k), _median(cells, b, k)) for k in keys]
    return (all(x is not None and x == y for x, y in pairs[:2])
            and all(x == y for x, y in pairs))


def _step_sentences(cells, steps, equal_pct) -> list:
    """One sentence per step ``(before cell, after cell, opening words)`` with a clause per
    sentence metric; steps with no medians give none. An observer step between cells that
    flew alike says that the law does not act on the estimate."""
    out = []
    for before, after, opening in steps:
        cl = _effect(cells, before, after, equal_pct)
        if not cl:
            continue
        tail = ''
        if before[1] != after[1] and _same_runs(cells, before, after):
            tail = (f': the same medians of every metric of the flight, {_name(before[0])}\'s '
                    'law does not act on the estimate')
        out.append(f'{opening} {_join(cl)}{tail}.')
    return out


def _factor_steps(cells, laws, k) -> list:
    """The law, observer and estimator steps of the module docstring at noise ``k``."""
    scheme = SCHEME + (k,)
    law_steps, obs_steps, est_steps = [], [], []
    for law in laws:
        if law != SCHEME[0]:
            law_steps.append(((law, 'aftdo', 'shared', k), scheme,
                              'Law: with the same observer (AFTDO) and estimator (shared), '
                              f'AFTDO-FTC\'s law in place of {_name(law)}\'s'))
        for obs in [c[1] for c in cells if c[0] == law and c[2] == 'shared' and c[3] == k
                    and c[1] != 'aftdo']:
            obs_steps.append(((law, obs, 'shared', k), (law, 'aftdo', 'shared', k),
                              f'Observer: with {_name(law)}\'s law and the shared estimator, '
                              f'the AFTDO observer in place of {_obs_text(obs)}'))
        own = DEFAULT_OBSERVER[law]
        est_steps.append(((law, own, 'none', k), (law, own, 'shared', k),
                          f'Estimator: with {_name(law)}\'s law and {_obs_text(own)}, the '
                          'shared estimator in place of the raw measurement'))
    return law_steps + obs_steps + est_steps


def _loss_sentence(cells, k) -> str:
    at = [(c, r) for c, r in cells.items() if c[3] == k]
    runs = sum(int(r.get('runs', 0)) for _c, r in at)
    lost = [(c, r) for c, r in at if r.get('loss_of_control')]
    if not lost:
        return f'Loss of control: none in the {runs} runs at noise x{k:g}.'
    parts = [f'{_name(c[0])} with {_obs_text(c[1])} and estimator {c[2]} '
             f'{r["loss_of_control"]} of {r["runs"]}' for c, r in lost]
    return (f'Loss of control at noise x{k:g}: {"; ".join(parts)} '
            f'({sum(r["loss_of_control"] for _c, r in lost)} of {runs} runs).')


def _estimation_sentences(cells, laws, k, equal_pct) -> list:
    out = []
    vals = {law: _median(cells, (law, 'aftdo', 'shared', k), 'estimation_error_pct')
            for law in laws}
    vals = {law: v for law, v in vals.items() if v is not None}
    if len(vals) > 1:
        lo, hi = min(vals, key=vals.get), max(vals, key=vals.get)
        ch = change(vals[lo], vals[hi], equal_pct)
        text = (f'Estimation: with the shared estimator, the same AFTDO observer scores '
                f'{_v(vals[lo])} % steady estimation error on {_name(lo)}\'s flights and '
                f'{_v(vals[hi])} % on {_name(hi)}\'s')
        if ch['verdict'] == 'within':
            text += f' (within {abs(ch["rel_pct"]):.1f} %).'
        else:
            text += (': the flight, not the observer, makes that difference (each law\'s '
                     'commands enter d_true, docs/estimation.md); the observers on one '
                     'flight are compared in observers.json.')
        out.append(text)
    for law in laws:
        for obs in [c[1] for c in cells if c[0] == law and c[2] == 'shared' and c[3] == k
                    and c[1] not in ('aftdo', 'none')]:
            ch = change(_median(cells, (law, obs, 'shared', k), 'estimation_error_pct'),
                        _median(cells, (law, 'aftdo', 'shared', k), 'estimation_error_pct'),
                        equal_pct)
            if ch is not None:
                out.append(f'Estimation: on {_name(law)}\'s flights (shared estimator), the '
                           f'AFTDO observer in place of {_obs_text(obs)} '
                           f'{_clause("steady estimation error", ch)}.')
    return out


def _observer_table_sentence(table: Optional[dict]) -> list:
    if not table:
        return []
    fl = table.get('flight') or {}
    by_input = {}
    for r in table.get('rows', []):
        if r.get('steady_pct') is not None:
            by_input.setdefault(r['input'], []).append(f'{r["observer"]} '
                                                       f'{_v(r["steady_pct"])} %')
    if not by_input:
        return []
    parts = '; '.join(f'{inp} input: {", ".join(v)}' for inp, v in by_input.items())
    return [f'On common data (observers.json: every observer replayed on '
            f'{_name(str(fl.get("controller")))}\'s flight, seed {fl.get("seed")}), the steady '
            f'estimation errors are {parts}.']


def sentences(cells: dict, laws: Sequence[str], noise_scales: Sequence[float], *,
              observer_table: Optional[dict] = None, equal_pct: float = EQUAL_PCT) -> dict:
    """The report's sentences, generated from the cell medians (module docstring).

    Parameters
    ----------
    cells : dict
        ``{(law, observer, estimator, K): row}``, a row holding ``{metric: {'median':
        ...}}`` for the metrics of :data:`METRICS`, ``runs`` and ``loss_of_control``.
    laws, noise_scales : sequence
        The laws and noise scales to speak of.
    observer_table : dict, optional
        The observer table on common data (``observers.json``).
    equal_pct : float
        The "within" threshold, percent.

    Returns
    -------
    dict
        ``{'x1': [sentence, ...], ..., 'common': [...]}``.
    """
    out = {}
    for k in noise_scales:
        k = float(k)
        lines = []
        for law in laws:
            if law == SCHEME[0]:
                continue
            for metric, label in SENTENCE_METRICS:
                for fair, head in ((True, 'Result (same estimate)'), (False, 'Result')):
                    s = _carry(cells, law, k, metric, label, equal_pct, fair=fair)
                    if s:
                        lines.append(f'{head}: {s}')
        lines += _step_sentences(cells, _factor_steps(cells, laws, k), equal_pct)
        lines += _estimation_sentences(cells, laws, k, equal_pct)
        lines.append(_loss_sentence(cells, k))
        out[f'x{k:g}'] = lines
    out['common'] = _observer_table_sentence(observer_table)
    return out


def _cell_text(st: dict, d: int) -> str:
    if not st or st.get('median') is None:
        return 'n/a'
    return f'{st["median"]:.{d}f} [{st["p10"]:.{d}f}, {st["p90"]:.{d}f}]'


def section_lines(data: dict) -> list:
    """Markdown lines of the ablation section of the report (``data``: ablation.json's)."""
    seeds = data['seeds']
    lines = ['## Ablation: law x observer x estimator', '',
             f'Scenario `{data["scenario"]}`, seeds {seeds[0]}..{seeds[-1]}, noise '
             + ' and '.join(f'x{k:g}' for k in data['noise_scales'])
             + f' of the scenario\'s sigmas; {data["n_runs"]} offline runs in '
             f'{data["wall_time_s"]:.0f} s wall. Every law with its own observer, the AFTDO '
             'observer and none, each with the shared estimator and without. Cells: median '
             '[10 %, 90 %] over the seeds; steady error: |mean altitude error over the last '
             'second|. The sentences below are generated from these medians by the rule of '
             f'docs/ablation.md (a change within {data["equal_pct"]:g} % of the baseline\'s '
             'median reads "within"). Observers on common data: `observers.json`'
             + ('' if data.get('observer_table') else ' (not written: the scenario has no '
                'fault)') + '.', '']
    head = ['law', 'observer', 'estimator', 'noise', 'runs', 'lost'] + [h for _k, h, _d
                                                                        in METRICS]
    lines += ['| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)]
    for row in data['cells']:
        lines.append('| ' + ' | '.join(
            [_name(row['law']), row['observer'], row['estimator'], f'x{row["noise_scale"]:g}',
             str(row['runs']), str(row['loss_of_control'])]
            + [_cell_text(row['metrics'].get(k), d) for k, _h, d in METRICS]) + ' |')
    lines.append('')
    for key, text in data['sentences'].items():
        if not text:
            continue
        lines += [f'### {"Observers on common data" if key == "common" else "Noise " + key}',
                  ''] + [f'- {s}' for s in text] + ['']
    return lines


def to_json(result: dict, *, scenario: str, seeds: Sequence[int], laws: Sequence[str],
            noise_scales: Sequence[float], model: Optional[dict] = None,
            observer_table: Optional[dict] = None, equal_pct: float = EQUAL_PCT) -> dict:
    """ablation.json's content of a :func:`run_ablation` result (cells, sentences, per seed)."""
    cells = result['cells']
    rows = [{'id': cell_id(c), 'law': c[0], 'observer': c[1], 'estimator': c[2],
             'noise_scale': c[3], 'runs': r['runs'], 'loss_of_control': r['loss_of_control'],
             'metrics': {k: r[k] for k, _h, _d in METRICS}} for c, r in cells.items()]
    table = None
    if observer_table:
        table = {'file': 'observers.json', 'flight': observer_table.get('flight'),
                 'rows': [{k: r.get(k) for k in ('observer', 'input', 'steady_pct',
                                                 'transient_pct')}
                          for r in observer_table.get('rows', [])]}
    return {'scenario': scenario, 'seeds': [int(s) for s in seeds], 'laws': list(laws),
            'observer_roles': list(OBSERVER_ROLES), 'estimators': list(ESTIMATORS),
            'noise_scales': [float(k) for k in noise_scales], 'model': model,
            'equal_pct': equal_pct, 'n_runs': result['n_runs'],
            'wall_time_s': result['wall_time_s'], 'cells': rows,
            'sentences': sentences(cells, laws, noise_scales, observer_table=observer_table,
                                   equal_pct=equal_pct),
            'observer_table': table,
            'per_seed': {cell_id(c): [{k: m.get(k) for k in PER_SEED_KEYS} for m in ms]
                         for c, ms in result['per_seed'].items()}}


def write_ablation_json(data: dict, out_dir: 'str | Path') -> Path:
    """Write ``ablation.json`` into ``out_dir``; return its path."""
    path = Path(out_dir) / 'ablation.json'
    path.write_text(json.dumps(data, indent=1, default=str) + '\n')
    return path
