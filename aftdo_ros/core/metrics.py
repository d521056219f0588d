"""The metrics of docs/metrics.md (Table 3, made reproducible) from a RunData (pure numpy).

:func:`compute_metrics` returns one flat, JSON-able dict: the schema of
``aftdo sim --json`` and ``aftdo analyze --json``. Definitions (t_f = fault
time, taken from the recorded ``fault/active`` events, never from the scenario
file; z = true altitude, z_ref = reference altitude, both per tick):

- ``overshoot_pct`` = max over [t_f, t_f + 10 s] of ``|z - z_ref| / |z_ref| * 100``;
  ``overshoot_m`` the same maximum in metres; ``overshoot_3d_m`` the maximum of
  the 3-D position error norm ``|p - p_ref|`` over the same window.
- ``fault_response_pct`` = max over [t_f, t_f + 10 s] of
  ``|e - e_pre| / |z_ref| * 100``, ``e = z - z_ref`` and ``e_pre`` the mean of
  ``e`` over [t_f - 1 s, t_f) (zero if the run has no tick before t_f): the
  overshoot referred to the pre-fault offset, so an error a controller already
  had before the fault is not counted as its response to the fault;
  ``fault_response_m`` the same maximum in metres. None without a fault.
- ``estimation_error_pct``: over [t_f + 0.5 s, t_f + 5 s], with ``d_pre`` the
  mean of the true disturbance over [t_f - 1 s, t_f) (zero if the run has no
  tick before t_f), channel c is *faulted* when its change
  ``RMS(d_true_c - d_pre_c)`` exceeds 10 % of the largest change in its group
  (translational x, y, z in m/s^2, or rotational roll, pitch, yaw in rad/s^2:
  the groups are compared separately because their units differ) and the
  absolute floor 0.05 (m/s^2 or rad/s^2; smaller changes are noise, e.g. the
  drag change after a sensor fault). Per faulted channel
  ``e_c = RMS(d_hat_c - d_true_c) / RMS(d_true_c - d_pre_c) * 100``; the
  reported figure is the RMS of the ``e_c`` (unit-free, since the channels
  mix m/s^2 and rad/s^2; it equals the plain ratio with one channel). Ticks
  where ``d_hat`` is NaN (no estimate yet) are left out. None when the run has
  no estimator (``d_hat is None``), no fault, or no disturbance change;
  ``estimation_note`` says which.
- Transient estimation metrics (same faulted channels and the same
  normaliser ``RMS(d_true_c - d_pre_c)`` over [t_f + 0.5 s, t_f + 5 s], called
  the step change ``D_c``; combined over channels as above, except the time):
  ``estimation_error_transient_pct`` = RMS(d_hat_c - d_true_c) / D_c * 100
  over [t_f, t_f + 2 s] (convergence included);
  ``estimation_peak_pct`` = max |d_hat_c - d_true_c| / D_c * 100 over
  [t_f, t_f + 5 s] from the first tick where the estimate has covered half the
  step (|d_hat_c - d_pre_c| >= D_c / 2; the unavoidable error at the step
  itself is scored by the time below), so overshoot, ringing and noise
  spikes, max over channels; ``estimation_time_90_s`` = the first time after
  t_f from which |d_hat_c - d_true_c| <= 0.1 D_c for the rest of [t_f, t_f +
  5 s], max over channels, None when some channel never settles in that band.
- ``noise`` and ``model``: the sensor noise and nominal model of the run
  (run/info; None for bags of older runs).
- ``recovery_time_s`` (0.05 m band) and ``recovery_time_0p1_s`` (0.1 m band):
  the first tick time t >= t_f after which ``|z - z_ref| <= band`` for the
  rest of the run, minus t_f (0 if it never leaves the band); None ("not
  recovered") if the last tick is outside the band.
- ``rms_error_m`` (3-D, whole run), ``rms_error_z_m``, ``rms_error_post_fault_m``
  (3-D, [t_f, end]); all against the true position.
- ``final_error_z_m``: mean of ``z - z_ref`` (true altitude) over the last
  second of the run; ``final_meas_error_z_m``: the same with the *measured*
  altitude, i.e. what the controller sees. They differ under an altitude
  sensor fault: a disturbance observer cannot see an output bias, the
  controller holds the measurement and the true altitude is off.
- ``max_tilt_deg``: max over the run of the tilt ``acos(cos(roll) cos(pitch))``
  (angle between body z and world z).
- The post-fault transient (:func:`fault_transient`; None without a fault),
  all from t_f on (the fault tick included) with the true position:
  ``horizontal_error_peak_m`` the largest horizontal distance
  ``|p_xy - p_ref,xy|`` to the reference (m), ``max_tilt_post_fault_deg`` the
  largest tilt (deg), ``reentry_time_0p5_s`` the first tick time t >= t_f after
  which the horizontal distance stays within 0.5 m for the rest of the run,
  minus t_f (0 if it never leaves the band; None if the last tick is outside).
- ``control_effort_rad2_s2``: mean over ticks of ``sum_i omega_cmd_i^2`` (is
  proportional to the mean commanded thrust); ``control_variation_rad_s``:
  mean over ticks of ``sum_i |omega_cmd_i(k) - omega_cmd_i(k-1)|`` (chattering).
- ``saturation_time_s``: time with any nominal motor command at a speed limit
  (within 1e-6 relative), the limits taken from run/info (``omega_min``,
  ``omega_max``, at top level or under ``vehicle``/``limits``/``params``);
  None when the limits are unknown.
- ``loss_of_control`` (bool), ``loss_of_control_time_s``, ``loss_of_control_reason``:
  the earliest of tilt > 90 deg, altitude below ground (z < ``ground_z``,
  default 0 m) and continuous saturation for more than ``saturation_limit_s``
  (run/info ``limits.saturation_limit_s``, default 2 s; its time is when the
  limit is exceeded). A rotor the reduced-attitude mode switched off is not
  tested, and while the mode flies a remaining rotor at its minimum is not
  counted (only the upper limit is: :mod:`aftdo_ros.core.loss`).
- ``saturation_longest_s``: per rotor (4 floats, motor 1..4) the longest
  continuous time its command sits at a limit as the loss rule counts it, s;
  None when the limits are unknown.
- ``pre_fault_saturation_s``: the longest continuous time any one rotor's
  command sits at ``omega_min`` or ``omega_max`` (as ``saturation_longest_s``
  counts it: last minus first tick of the stretch) among the ticks before t_f
  (the whole run without a fault), s; None when the limits are unknown. A
  controller that needs the speed limits to hover is not a fair baseline.
- ``command_change_mean``: mean over ticks ``k >= 1`` and the four rotors of
  ``|omega_cmd_i(k) - omega_cmd_i(k-1)|``, rad/s per tick (the command noise;
  ``control_variation_rad_s / 4``).

Without any fault event, t_f is replaced by the first tick for the windows,
``fault_time_s`` is None and ``estimation_error_pct`` is None.
"""
from __future__ import annotations

import math
from typing import Optional

import numpy as np

from aftdo_ros.core import loss
from aftdo_ros.core.run import RunData
from aftdo_ros.core.diagnosis.loss_metrics import motor_loss_metrics

__all__ = ['compute_metrics', 'omega_limits', 'recovery_time', 'fault_response',
           'estimation_error',
           'tilt_deg', 'loss_of_control', 'CHANNELS', 'METRIC_KEYS']

#: Names of the six disturbance channels, in ``d`` order.
CHANNELS = ('x', 'y', 'z', 'roll', 'pitch', 'yaw')

#: Keys every compute_metrics dict has (the ``--json`` schema), in table order.
METRIC_KEYS = (
    'label', 'controller', 'observer', 'scenario', 'preset', 'seed', 'source',
    'duration_s', 'n_ticks', 'fault_time_s', 'z_ref_m',
    'overshoot_pct', 'overshoot_m', 'overshoot_3d_m', 'fault_response_pct', 'fault_response_m',
    'estimation_error_pct', 'estimation_channels', 'estimation_error_pct_per_channel',
    'estimation_note', 'estimation_error_transient_pct', 'estimation_peak_pct',
    'estimation_time_90_s', 'noise', 'model', 'estimator',
    'recovery_time_s', 'recovery_time_0p1_s',
    'rms_error_m', 'rms_error_z_m', 'rms_error_post_fault_m',
    'final_error_z_m', 'final_meas_error_z_m', 'max_tilt_deg',
    'horizontal_error_peak_m', 'max_tilt_post_fault_deg', 'reentry_time_0p5_s',
    'control_effort_rad2_s2', 'control_variation_rad_s', 'saturation_time_s',
    'loss_of_control', 'loss_of_control_time_s', 'loss_of_control_reason',
    'saturation_longest_s', 'pre_fault_saturation_s', 'command_change_mean',
    'max_altitude_loss_m', 'horizontal_error_max_m', 'spin_rate_rad_s',
    'fault_detected_motor', 'fault_detected_motors', 'fault_detection_delay_s',
    'fault_mode_switch_s', 'fault_mode_recoverable', 'fault_mode_reason',
    'effectiveness_final')


def _num(x) -> Optional[float]:
    """Plain float for JSON, None for None/NaN/inf."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def omega_limits(info: dict) -> Optional[tuple]:
    """Rotor speed limits ``(omega_min, omega_max)`` in rad/s from a run/info dict.

    Looks for ``omega_min``/``omega_max`` at the top level, then under
    ``vehicle``, ``limits`` and ``params``; returns None when absent.
    """
    for d in (info, info.get('vehicle'), info.get('limits'), info.get('params')):
        if isinstance(d, dict) and 'omega_max' in d:
            try:
                hi = float(d['omega_max'])
                lo = float(d.get('omega_min', 0.0) or 0.0)
            except (TypeError, ValueError):
                continue
            if math.isfinite(hi) and math.isfinite(lo) and hi > lo:
                return lo, hi
    return None


def saturation_limit(info: dict, default: float = loss.SATURATION_LIMIT_S) -> float:
    """``limits.saturation_limit_s`` (or top-level ``saturation_limit_s``) of run/info, s."""
    for d in (info.get('limits'), info):
        if isinstance(d, dict) and d.get('saturation_limit_s') is not None:
            try:
                value = float(d['saturation_limit_s'])
            except (TypeError, ValueError):
                continue
            if math.isfinite(value) and value > 0:
                return value
    return default


def tilt_deg(euler: np.ndarray) -> np.ndarray:
    """Tilt angle (deg) between body z and world z for ZYX Euler angles (N, 3) in rad."""
    euler = np.asarray(euler, dtype=float)
    c = np.clip(np.cos(euler[:, 0]) * np.cos(euler[:, 1]), -1.0, 1.0)
    return np.degrees(np.arccos(c))


def recovery_time(t: np.ndarray, err: np.ndarray, t_f: float, band: float) -> Optional[float]:
    """Recovery time into a band (s after t_f), None if the run ends outside it.

    Parameters
    ----------
    t : ndarray (N,)
        Tick times, s.
    err : ndarray (N,)
        Absolute error, m.
    t_f : float
        Fault time, s.
    band : float
        Band half-width, m.
    """
    sel = t >= t_f
    if not np.any(sel):
        return None
    ts, es = t[sel], err[sel]
    out = ~(es <= band)  # NaN counts as outside
    if not np.any(out):
        return 0.0
    last = int(np.flatnonzero(out)[-1])
    if last == ts.size - 1:
        return None
    return float(ts[last + 1] - t_f)


def fault_transient(t: np.ndarray, pos_true: np.ndarray, pos_ref: np.ndarray,
                    euler_true: np.ndarray, t_f: Optional[float],
                    band: float = 0.5) -> dict:
    """The post-fault transient of the module docstring, every window from ``t_f`` on.

    Parameters
    ----------
    t : (N,) s;  pos_true, pos_ref : (N, 3) world m;  euler_true : (N, 3) rad (ZYX).
    t_f : float or None
        Fault time, s (None: every figure None).
    band : float
        Horizontal re-entry band, m.

    Returns
    -------
    dict
        ``horizontal_error_peak_m`` (m), ``max_tilt_post_fault_deg`` (deg),
        ``reentry_time_0p5_s`` (s after t_f).
    """
    out = {'horizontal_error_peak_m': None, 'max_tilt_post_fault_deg': None,
           'reentry_time_0p5_s': None}
    t = np.asarray(t, dtype=float)
    if t_f is None or not np.any(t >= t_f):
        return out
    post = t >= t_f
    e = np.asarray(pos_true, dtype=float)[:, 0:2] - np.asarray(pos_ref, dtype=float)[:, 0:2]
    h = np.hypot(e[:, 0], e[:, 1])
    out['horizontal_error_peak_m'] = float(np.max(h[post]))
    out['max_tilt_post_fault_deg'] = float(np.max(tilt_deg(np.asarray(euler_true)[post])))
    out['reentry_time_0p5_s'] = recovery_time(t, h, float(t_f), band)
    return out


def fault_response(t: np.ndarray, err: np.ndarray, z_ref: np.ndarray, t_f: float, *,
                   window: float = 10.0, pre: float = 1.0) -> tuple:
    """Largest deviation after the fault from the pre-fault mean error.

    Parameters
    ----------
    t : ndarray (N,)
        Tick times, s.
    err : ndarray (N,)
        Signed altitude error ``z - z_ref``, m.
    z_ref : ndarray (N,)
        Reference altitude per tick, m.
    t_f : float
        Fault time, s.
    window : float
        Length of the window after t_f, s.
    pre : float
        Length of the pre-fault window ``[t_f - pre, t_f)``, s.

    Returns
    -------
    tuple
        ``(pct, metres)``: ``max |err - e_pre| / |z_ref| * 100`` and
        ``max |err - e_pre|`` over ``[t_f, t_f + window]``, with ``e_pre`` the
        mean of ``err`` over the pre-fault window (0 when it holds no tick);
        ``pct`` None when ``|z_ref|`` is ~0 in the window, both None when the
        window holds no tick.
    """
    t = np.asarray(t, dtype=float)
    err = np.asarray(err, dtype=float)
    pre_sel = (t >= t_f - pre) & (t < t_f)
    e_pre = float(np.mean(err[pre_sel])) if np.any(pre_sel) else 0.0
    win = (t >= t_f) & (t <= t_f + window)
    if not np.any(win):
        return None, None
    dev = np.abs(err[win] - e_pre)
    zr = np.abs(np.asarray(z_ref, dtype=float)[win])
    pct = float(np.max(dev / zr) * 100.0) if np.all(zr > 1e-6) else None
    return pct, float(np.max(dev))


def estimation_error(run: RunData, t_f: float, *, start: float = 0.5, end: float = 5.0,
                     pre: float = 1.0, significance: float = 0.1,
                     floor: float = 0.05) -> dict:
    """Fault estimation error of docs/metrics.md#estimation-error (see the module docstring).

    Returns
    -------
    dict
        ``{'pct': float | None, 'channels': [names], 'per_channel': {name: pct},
        'note': why pct is None, or None}``.
    """
    def empty(note):
        return {'pct': None, 'channels': [], 'per_channel': {}, 'note': note,
                'transient_pct': None, 'peak_pct': None, 'time_90_s': None}

    if run.d_hat is None:
        return empty('no estimator')
    t = run.t
    pre_sel = (t >= t_f - pre) & (t < t_f)
    d_pre = run.d_true[pre_sel].mean(axis=0) if np.any(pre_sel) else np.zeros(6)
    win = (t >= t_f + start) & (t <= t_f + end)
    win &= np.all(np.isfinite(run.d_hat), axis=1)
    if not np.any(win):
        return empty('no estimate in the window (run ended before it?)')
    dev = run.d_true[win] - d_pre
    err = run.d_hat[win] - run.d_true[win]
    rms_dev = np.sqrt(np.mean(dev ** 2, axis=0))
    rms_err = np.sqrt(np.mean(err ** 2, axis=0))
    faulted = []
    for group in (slice(0, 3), slice(3, 6)):
        top = float(np.max(rms_dev[group]))
        idx = np.arange(6)[group]
        faulted += [int(c) for c in idx
                    if rms_dev[c] > significance * top and rms_dev[c] > floor]
    if not faulted:
        return empty(f'no disturbance change above {floor:g} (m/s^2, rad/s^2)')
    per = {CHANNELS[c]: float(rms_err[c] / rms_dev[c] * 100.0) for c in faulted}
    pct = float(np.sqrt(np.mean(np.square(list(per.values())))))
    out = {'pct': pct, 'channels': [CHANNELS[c] for c in faulted], 'per_channel': per,
           'note': None}
    out.update(transient_estimation(run, t_f, faulted, d_pre, rms_dev, end=end))
    return out


def transient_estimation(run: RunData, t_f: float, channels, d_pre: np.ndarray,
                         step: np.ndarray, *, transient: float = 2.0,
                         end: float = 5.0) -> dict:
    """Transient estimation metrics of the module docstring.

    Parameters
    ----------
    run : RunData
    t_f : float
        Fault time, s.
    channels : list of int
        Faulted channel indices (0..5).
    d_pre : (6,) pre-fault mean of d_true;  step : (6,) the step changes ``D_c``.
    transient, end : float
        Window lengths after t_f, s (2 and 5).

    Returns
    -------
    dict
        ``transient_pct``, ``peak_pct``, ``time_90_s`` (None where undefined).
    """
    t = run.t
    ok = np.all(np.isfinite(run.d_hat), axis=1)
    w2 = (t >= t_f) & (t <= t_f + transient) & ok
    w5 = (t >= t_f) & (t <= t_f + end) & ok
    if not np.any(w2):
        return {'transient_pct': None, 'peak_pct': None, 'time_90_s': None}
    err = run.d_hat - run.d_true
    tr, peaks, times = [], [], []
    t5 = t[w5]
    for c in channels:
        tr.append(np.sqrt(np.mean(err[w2, c] ** 2)) / step[c] * 100.0)
        e5 = np.abs(err[w5, c]) / step[c]
        moved = np.abs(run.d_hat[w5, c] - d_pre[c]) >= 0.5 * step[c]
        k0 = int(np.argmax(moved)) if np.any(moved) else 0
        peaks.append(float(np.max(e5[k0:])) * 100.0)
        outside = np.flatnonzero(e5 > 0.1)
        if outside.size == 0:
            times.append(0.0)
        elif outside[-1] == e5.size - 1:
            times.append(None)
        else:
            times.append(float(t5[outside[-1] + 1] - t_f))
    return {'transient_pct': float(np.sqrt(np.mean(np.square(tr)))),
            'peak_pct': float(max(peaks)),
            'time_90_s': None if any(x is None for x in times) else float(max(times))}


def loss_of_control(run: RunData, *, limits: Optional[tuple] = None, ground_z: float = 0.0,
                    saturation_limit_s: float = loss.SATURATION_LIMIT_S) -> tuple:
    """Loss of control of a recorded run (the rule of :mod:`aftdo_ros.core.loss`).

    Returns ``(lost, time_s | None, reason | None)``: the earliest of tilt above
    90 deg, true altitude below ``ground_z`` (m) and a motor command at a speed
    limit continuously for more than ``saturation_limit_s`` (s).
    """
    eul = np.asarray(run.euler_true, dtype=float)
    return loss.loss_of_control(run.t, np.cos(eul[:, 0]) * np.cos(eul[:, 1]),
                                run.pos_true[:, 2], run.motor_cmd, limits=limits,
                                ground_z=ground_z, saturation_limit_s=saturation_limit_s,
                                off=loss.off_mask(run.t, run.mode_events),
                                mode=loss.mode_mask(run.t, run.mode_events))


def compute_metrics(run: RunData, *, band: float = 0.05, band2: float = 0.1,
                    overshoot_window_s: float = 10.0,
                    saturation_limit_s: Optional[float] = None,
                    ground_z: float = 0.0) -> dict:
    """Compute the Table 3 metrics and the extra figures of one run.

    Parameters
    ----------
    run : RunData
        The run (the offline simulator's result, :func:`aftdo_ros.analysis.rundata.load_run`
        or :meth:`RunData.from_records`).
    band, band2 : float
        Recovery bands, m (0.05 and 0.1).
    overshoot_window_s : float
        Length of the overshoot window after t_f, s.
    saturation_limit_s : float, optional
        Continuous saturation longer than this is a loss of control, s; default
        run/info ``limits.saturation_limit_s``, else 2 s.
    ground_z : float
        Ground altitude, m (world z).

    Returns
    -------
    dict
        Keys :data:`METRIC_KEYS`, JSON-able (floats, None, bool, str, lists);
        definitions in the module docstring.
    """
    t = run.t
    info = run.info
    if saturation_limit_s is None:
        saturation_limit_s = saturation_limit(info)
    t_f = run.fault_time
    t_ref = t_f if t_f is not None else float(t[0])

    z, z_ref = run.pos_true[:, 2], run.pos_ref[:, 2]
    err_z = np.abs(z - z_ref)
    err_3d = np.linalg.norm(run.pos_true - run.pos_ref, axis=1)

    win = (t >= t_ref) & (t <= t_ref + overshoot_window_s)
    overshoot_pct = overshoot_m = overshoot_3d = z_ref_m = None
    if np.any(win):
        overshoot_m = float(np.max(err_z[win]))
        overshoot_3d = float(np.max(err_3d[win]))
        z_ref_m = float(np.median(z_ref[win]))
        zr = np.abs(z_ref[win])
        if np.all(zr > 1e-6):
            overshoot_pct = float(np.max(err_z[win] / zr) * 100.0)

    response = (fault_response(t, z - z_ref, z_ref, t_f, window=overshoot_window_s)
                if t_f is not None else (None, None))

    est = (estimation_error(run, t_f) if t_f is not None
           else {'pct': None, 'channels': [], 'per_channel': {}, 'note': 'no fault',
                 'transient_pct': None, 'peak_pct': None, 'time_90_s': None})

    post = t >= t_ref
    last = t >= t[-1] - 1.0
    limits = omega_limits(info)
    off, mode = loss.off_mask(t, run.mode_events), loss.mode_mask(t, run.mode_events)
    sat = loss.saturated(run.motor_cmd, limits, off, mode)
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    lost, t_loc, reason = loss_of_control(run, limits=limits, ground_z=ground_z,
                                          saturation_limit_s=saturation_limit_s)
    cmd = run.motor_cmd
    variation = (float(np.mean(np.sum(np.abs(np.diff(cmd, axis=0)), axis=1)))
                 if cmd.shape[0] > 1 else 0.0)
    pre = t < t_f if t_f is not None else np.ones(t.shape, dtype=bool)
    pre_sat = (None if limits is None else
               max(loss.longest_saturation(t[pre], cmd[pre], limits,
                                           None if off is None else off[pre],
                                           None if mode is None else mode[pre]) or [0.0]))

    out = {
        'label': run.label,
        'controller': info.get('controller'),
        'observer': info.get('observer'),
        'scenario': info.get('scenario'),
        'preset': info.get('preset'),
        'seed': info.get('seed'),
        'source': run.source,
        'duration_s': float(t[-1] - t[0]),
        'n_ticks': run.n,
        'fault_time_s': _num(t_f),
        'z_ref_m': _num(z_ref_m),
        'overshoot_pct': _num(overshoot_pct),
        'overshoot_m': _num(overshoot_m),
        'overshoot_3d_m': _num(overshoot_3d),
        'fault_response_pct': _num(response[0]),
        'fault_response_m': _num(response[1]),
        'estimation_error_pct': _num(est['pct']),
        'estimation_channels': list(est['channels']),
        'estimation_error_pct_per_channel': {k: _num(v) for k, v in est['per_channel'].items()},
        'estimation_note': est['note'],
        'estimation_error_transient_pct': _num(est['transient_pct']),
        'estimation_peak_pct': _num(est['peak_pct']),
        'estimation_time_90_s': _num(est['time_90_s']),
        'noise': info.get('noise'),
        'model': info.get('model'),
        'estimator': info.get('estimator', 'none'),
        'recovery_time_s': _num(recovery_time(t, err_z, t_ref, band)),
        'recovery_time_0p1_s': _num(recovery_time(t, err_z, t_ref, band2)),
        'rms_error_m': _num(np.sqrt(np.mean(err_3d ** 2))),
        'rms_error_z_m': _num(np.sqrt(np.mean(err_z ** 2))),
        'rms_error_post_fault_m': _num(np.sqrt(np.mean(err_3d[post] ** 2))
                                       if np.any(post) else None),
        'final_error_z_m': _num(np.mean((z - z_ref)[last])),
        'final_meas_error_z_m': _num(np.mean((run.pos_meas[:, 2] - z_ref)[last])),
        'max_tilt_deg': _num(np.max(tilt_deg(run.euler_true))),
        **{k: _num(v) for k, v in fault_transient(t, run.pos_true, run.pos_ref,
                                                  run.euler_true, t_f).items()},
        'control_effort_rad2_s2': _num(np.mean(np.sum(cmd ** 2, axis=1))),
        'control_variation_rad_s': _num(variation),
        'saturation_time_s': None if sat is None else float(np.count_nonzero(sat) * dt),
        'loss_of_control': bool(lost),
        'loss_of_control_time_s': _num(t_loc),
        'loss_of_control_reason': reason,
        'saturation_longest_s': loss.longest_saturation(t, cmd, limits, off, mode),
        'pre_fault_saturation_s': _num(pre_sat),
        'command_change_mean': _num(variation / 4.0),
    }
    # complete motor loss (diagnosis.loss_metrics.motor_loss_metrics): altitude loss after t_f,
    # horizontal error from t_f + 3 s, spin rate, isolation and the mode switch
    out.update(motor_loss_metrics(
        t, run.pos_true, run.pos_ref, None if run.state is None else run.state[:, 12],
        t_f, run.isolation_events, run.mode_events, run.effectiveness))
    return out
