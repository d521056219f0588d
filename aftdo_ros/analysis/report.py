"""Markdown report of one or more runs: metrics table, the paper's Table 3 beside ours, figures.

:func:`write_report` writes ``<out>/report.md``, ``<out>/metrics.json`` (the
list of :func:`~aftdo_ros.core.metrics.compute_metrics` dicts, exactly
the numbers in the tables) and the PNG figures of :mod:`aftdo_ros.analysis.plots`.
The table cells are the metric values formatted with :func:`fmt`, so a test
can recompute them from the bags.
"""
from __future__ import annotations

import datetime
import json
from pathlib import Path
from typing import Optional, Sequence

from aftdo_ros import diagnostics
from aftdo_ros.analysis.columns import columns
from aftdo_ros.core.metrics import compute_metrics
from aftdo_ros.analysis.paper import (CONTROLLER_NAMES, is_paper_scenario, PAPER_FAULT_TIME_S,
                                      paper_row)
from aftdo_ros.analysis.plots import make_figures, run_labels
from aftdo_ros.core.run import RunData

__all__ = ['write_report', 'metrics_table', 'table3_rows', 'table3_markdown', 'table3_text',
           'fmt', 'TABLE_COLUMNS']

#: (metric key, header, decimals) of the main table, in order (``columns``).
TABLE_COLUMNS = columns(('overshoot_pct', 'overshoot_m', 'fault_response_pct',
                         'estimation_error_pct', 'recovery_time_s', 'recovery_time_0p1_s',
                         'rms_error_m', 'max_tilt_deg', 'saturation_time_s',
                         'loss_of_control_time_s'))


def fmt(value, decimals: int = 2, none: str = 'n/a') -> str:
    """Format a metric for a table: fixed decimals, ``none`` for None."""
    if value is None:
        return none
    if isinstance(value, bool):
        return 'yes' if value else 'no'
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return f'{value:.{decimals}f}'
    return str(value)


def _none_text(key: str) -> str:
    if key.startswith('recovery'):
        return 'not recovered'
    if key == 'loss_of_control_time_s':
        return 'no'
    return 'n/a'


def metrics_table(metrics: Sequence[dict], labels: Optional[Sequence[str]] = None) -> str:
    """Markdown table of the main metrics, one row per run."""
    labels = list(labels) if labels is not None else [m.get('label') or '?' for m in metrics]
    head = ['run', 'controller', 'observer'] + [h for _, h, _ in TABLE_COLUMNS]
    lines = ['| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)]
    for lab, m in zip(labels, metrics):
        cells = [lab, fmt(m.get('controller')), fmt(m.get('observer'))]
        cells += [fmt(m.get(k), d, _none_text(k)) for k, _, d in TABLE_COLUMNS]
        lines.append('| ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def table3_rows(metrics: Sequence[dict], labels: Optional[Sequence[str]] = None) -> list:
    """Rows of the Table 3 comparison: ours beside the paper's, per run.

    Each row is a dict with ``label``, ``name`` (display name of the controller
    family), ``ours`` ({overshoot_pct, estimation_error_pct, recovery_time_s})
    and ``paper`` (the Table 3 row, None for a family the paper does not list).
    """
    labels = list(labels) if labels is not None else [m.get('label') or '?' for m in metrics]
    rows = []
    for lab, m in zip(labels, metrics):
        ctrl = m.get('controller') or lab
        rows.append({
            'label': lab,
            'name': CONTROLLER_NAMES.get(str(ctrl).lower(), str(ctrl)),
            'ours': {k: m.get(k) for k in ('overshoot_pct', 'estimation_error_pct',
                                           'recovery_time_s', 'fault_time_s',
                                           'loss_of_control_time_s')},
            'paper': paper_row(ctrl),
        })
    return rows


def _t3_cells(row: dict) -> list:
    ours, paper = row['ours'], row['paper'] or {}
    rec = ours['recovery_time_s']
    rec_txt = fmt(rec, 2, 'not recovered')
    if rec is None and ours.get('loss_of_control_time_s') is not None:
        rec_txt = f'lost control at {ours["loss_of_control_time_s"]:.2f} s'
    p_rec = paper.get('recovery_after_fault_s')
    return [row['label'], row['name'],
            fmt(ours['overshoot_pct'], 2), fmt(paper.get('overshoot_pct'), 0, '-'),
            fmt(ours['estimation_error_pct'], 2), fmt(paper.get('estimation_error_pct'), 0, '-'),
            rec_txt,
            '-' if p_rec is None else f'{p_rec:.1f} ({paper["recovery_time_abs_s"]:.1f} abs.)']


_T3_HEAD = ['run', 'controller', 'overshoot % (ours)', 'overshoot % (paper)',
            'est. error % (ours)', 'est. error % (paper)',
            'recovery s after t_f (ours, 0.05 m)', 'recovery s after t_f (paper)']


def table3_markdown(metrics: Sequence[dict], labels: Optional[Sequence[str]] = None) -> str:
    """Markdown Table 3 comparison (our rows beside the paper's)."""
    lines = ['| ' + ' | '.join(_T3_HEAD) + ' |', '|' + '---|' * len(_T3_HEAD)]
    for row in table3_rows(metrics, labels):
        lines.append('| ' + ' | '.join(_t3_cells(row)) + ' |')
    return '\n'.join(lines)


def table3_text(metrics: Sequence[dict], labels: Optional[Sequence[str]] = None) -> str:
    """Plain-text Table 3 comparison for a terminal (aligned columns)."""
    head = ['run', 'controller', 'overshoot %', '(paper)', 'est. err %', '(paper)',
            'recovery s', '(paper)']
    rows = [head] + [_t3_cells(r) for r in table3_rows(metrics, labels)]
    widths = [max(len(str(r[i])) for r in rows) for i in range(len(head))]
    return '\n'.join('  '.join(str(c).ljust(w) for c, w in zip(r, widths)).rstrip()
                     for r in rows)


def diagnostics_section(runs: Sequence[RunData], labels: Sequence[str]) -> list:
    """Return the "Graph health" section: the recorded ``/diagnostics`` per run and node.

    Empty when no run's bag holds ``/diagnostics`` (offline runs).
    """
    summaries = {}
    for lab, run in zip(labels, runs):
        src = str(run.source or '')
        if not src or src == 'offline' or not Path(src).exists():
            continue
        arrays = diagnostics.read_bag(src)
        if arrays:
            summaries[lab] = diagnostics.summarise(arrays)
    if not summaries:
        return []
    return ['## Graph health (/diagnostics)', '',
            'What every node reported once per second of wall time while the run was '
            'recorded: WARN when inputs were rejected, an input went stale or timed out, or '
            '(realtime) a stream fell more than 5 % below what its inputs allowed; median rate '
            'over the windows that published (partial first and last left out) with the '
            'nominal rate in brackets (in lockstep the wall rate is the real-time factor '
            'times the nominal rate).', '',
            *diagnostics.markdown_summary(summaries), '',
            *([*rt, ''] if (rt := diagnostics.real_time_lines(summaries)) else [])]


def motor_loss_section(runs: Sequence[RunData], labels: Sequence[str],
                       metrics: Sequence[dict]) -> list:
    """Markdown lines on complete motor losses (isolation, mode switch, paper's claims)."""
    if not any(m.get('fault_detected_motors') or r.mode_events
               for r, m in zip(runs, metrics)):
        return []
    lines = ['## Complete motor loss', '',
             '| run | isolated motors | detection delay s | mode switch s | '
             'max altitude loss m | horizontal error max m (from t_f + 3 s) | spin rate rad/s | '
             'loss of control |', '|---|---|---|---|---|---|---|---|']
    for lab, m in zip(labels, metrics):
        loc = (f'{fmt(m.get("loss_of_control_time_s"), 2)} s '
               f'({m.get("loss_of_control_reason")})' if m.get('loss_of_control') else 'no')
        lines.append('| ' + ' | '.join([
            lab, ', '.join(str(i) for i in m.get('fault_detected_motors') or []) or 'none',
            fmt(m.get('fault_detection_delay_s'), 3),
            fmt(m.get('fault_mode_switch_s'), 3, 'no switch'),
            fmt(m.get('max_altitude_loss_m'), 2), fmt(m.get('horizontal_error_max_m'), 2),
            fmt(m.get('spin_rate_rad_s'), 1), loc]) + ' |')
    lines += ['', 'The paper (scenario A) claims that AFTDO-FTC recovers altitude within 1 s '
              'with about 0.4 m lost. A quadrotor with full attitude control cannot survive '
              'a lost rotor (docs/faults.md#actuator-faults): where a run survives here, it '
              'is because '
              'AFTDO-FTC switched to the reduced-attitude mode (yaw given up, spin about the '
              'primary axis, docs/motor_loss.md), not because of the observer alone; the '
              'families without the mode (SMC, ADRC, PID) keep full attitude control.', '']
    for lab, m in zip(labels, metrics):
        if m.get('fault_mode_reason'):
            lines.append(f'- {lab}: {m["fault_mode_reason"]}.')
    return lines + ['']


def write_report(runs: Sequence[RunData], out_dir: 'str | Path', *,
                 metrics: Optional[Sequence[dict]] = None, title: Optional[str] = None,
                 extra_sections: Optional[Sequence[str]] = None) -> Path:
    """Write ``report.md``, ``metrics.json`` and the figures into ``out_dir``.

    Parameters
    ----------
    runs : sequence of RunData
        The runs, in table/legend order (typically one per controller).
    out_dir : str or Path
        Output folder (created).
    metrics : sequence of dict, optional
        Precomputed :func:`compute_metrics` dicts of ``runs`` (computed if absent).
    title : str, optional
        Report title.
    extra_sections : list of str, optional
        Markdown lines inserted after the Table 3 section (the multi-seed benchmark of
        ``analysis.seeds``).

    Returns
    -------
    Path
        The path of ``report.md``.
    """
    runs = list(runs)
    if not runs:
        raise ValueError('write_report: no runs')
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    metrics = list(metrics) if metrics is not None else [compute_metrics(r) for r in runs]
    labels = run_labels(runs)
    figures = make_figures(runs, out, metrics)
    (out / 'metrics.json').write_text(json.dumps(metrics, indent=2) + '\n')

    scen = sorted({str(m.get('scenario')) for m in metrics if m.get('scenario')})
    lines = [f'# {title or "Run report: " + (", ".join(scen) or "runs")}', '',
             f'Generated by `aftdo report` on '
             f'{datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC.', '',
             '## Runs', '',
             '| run | source | scenario | preset | controller | observer | estimator | seed | '
             'duration s | fault time t_f s |', '|---|---|---|---|---|---|---|---|---|---|']
    for lab, m in zip(labels, metrics):
        lines.append('| ' + ' | '.join([
            lab, f'`{m.get("source") or "-"}`', fmt(m.get('scenario')), fmt(m.get('preset')),
            fmt(m.get('controller')), fmt(m.get('observer')), fmt(m.get('estimator')),
            fmt(m.get('seed')), fmt(m.get('duration_s'), 2),
            fmt(m.get('fault_time_s'), 3, 'no fault')]) + ' |')
    lines += ['', 'Estimator: `shared`, the controllers and the observer read the shared '
              'state estimate (docs/estimation.md); `none`, the raw measurement (the '
              'ablation).']
    lines += ['', '## Metrics', '', metrics_table(metrics, labels), '']
    for lab, m in zip(labels, metrics):
        ez, em = m.get('final_error_z_m'), m.get('final_meas_error_z_m')
        if ez is not None and em is not None and abs(ez - em) > 0.01:
            lines.append(f'- **{lab}: measured and true altitude disagree** at the end of the '
                         f'run: the controller sees z - z_ref = {em:+.3f} m, the true error is '
                         f'{ez:+.3f} m (a sensor fault on the output: a disturbance observer '
                         'cannot see it; errors in this report use the true state).')
    lost = [(lab, m) for lab, m in zip(labels, metrics) if m.get('loss_of_control')]
    for lab, m in lost:
        lines.append(f'- **{lab}: loss of control** at {fmt(m["loss_of_control_time_s"], 2)} s'
                     f' ({m.get("loss_of_control_reason")}).')
    if lost:
        lines.append('')
    notes = [(lab, m['estimation_note']) for lab, m in zip(labels, metrics)
             if m.get('estimation_note')]
    if notes:
        lines.append('Estimation error n/a: ' + '; '.join(f'{lab}: {n}' for lab, n in notes)
                     + '.')
        lines.append('')
    per = [(lab, m) for lab, m in zip(labels, metrics)
           if m.get('estimation_error_pct_per_channel')]
    if per:
        lines.append('Fault estimation error per faulted channel (%):')
        lines.append('')
        for lab, m in per:
            parts = ', '.join(f'{c} {fmt(v, 2)}'
                              for c, v in m['estimation_error_pct_per_channel'].items())
            lines.append(f'- {lab}: {parts}')
        lines.append('')

    lines += diagnostics_section(runs, labels)

    if any(is_paper_scenario(m.get('scenario')) for m in metrics):
        tfs = sorted({round(m['fault_time_s'], 3) for m in metrics
                      if m.get('fault_time_s') is not None})
        lines += ['## Table 3: ours beside the paper', '',
                  table3_markdown(metrics, labels), '',
                  f'The paper reports one scenario with the fault at t_f = '
                  f'{PAPER_FAULT_TIME_S} s (ours: '
                  f'{", ".join(f"{t:g}" for t in tfs) or "no fault recorded"} s). '
                  'Its recovery times (AFTDO-FTC 10.4 s, SMC 11.6 s, ADRC 10.8 s) look like '
                  'absolute times, i.e. 1.9 / 3.1 / 2.3 s after the fault; they are compared '
                  'as such. The paper lists an estimation error for SMC, which has no '
                  'estimator: runs without an estimator show n/a.', '']

    lines += list(extra_sections or [])
    lines += motor_loss_section(runs, labels, metrics)

    lines += ['## Figures', '']
    captions = {
        'disturbance': 'Lumped disturbance: estimate (colour) vs truth (black), one row '
                       'per faulted channel, one column per run.',
        'position': 'Position x, y, z (true) and the reference (dotted).',
        'altitude': 'Altitude error with the 0.05 m and 0.1 m recovery bands.',
        'attitude': 'Roll, pitch, yaw (true solid, desired dotted).',
        'errors': 'Attitude errors (true - desired) and position errors (true - reference).',
        'motors': 'Rotor speeds (solid) and nominal commands (dotted).',
        'effectiveness': 'Per-motor thrust effectiveness estimated from d_hat and the '
                         'allocation matrix (1 healthy, 0 lost); isolation decisions dotted.',
        'motor_loss': 'Complete motor loss: altitude error, horizontal error, tilt of the '
                      'rotation (primary) axis from vertical and the spin rate.',
    }
    for name, path in figures.items():
        lines += [f'![{name}]({Path(path).name})', '', captions[name], '']

    lines += ['## Definitions', '',
              '- t_f: time of the first recorded `fault/active` event with a (non-wind) '
              'fault.',
              '- Overshoot: max over [t_f, t_f + 10 s] of |z - z_ref| / z_ref x 100 (and in m): '
              'absolute, so an altitude offset the controller already had before the fault '
              'counts in it.',
              '- Fault response: max over [t_f, t_f + 10 s] of |e - e_pre| / z_ref x 100, '
              'e = z - z_ref and e_pre its mean over [t_f - 1 s, t_f): the deviation caused '
              'by the fault, referred to the pre-fault offset (equal to the overshoot when '
              'the controller held the reference before the fault).',
              '- Estimation error: RMS(d_hat - d_true) / RMS(d_true - d_pre) x 100 over '
              '[t_f + 0.5 s, t_f + 5 s] per faulted channel (RMS change above 10 % of the '
              'largest of its group, translational or rotational, and above 0.05 m/s^2 or '
              'rad/s^2), d_pre the mean of d_true over the second before t_f; the figure is '
              'the RMS over the faulted channels; n/a without an estimator.',
              '- Recovery: first time after which |z - z_ref| stays within the band for the '
              'rest of the run, minus t_f (0 = never left the band); "not recovered" if the run '
              'ends outside it.',
              '- Loss of control: tilt > 90 deg, altitude below ground, or rotor saturation '
              'for over 2 s.',
              '- All errors use the true state (not the measurement).', '']
    path = out / 'report.md'
    path.write_text('\n'.join(lines))
    return path
