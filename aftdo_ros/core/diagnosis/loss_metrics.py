"""The motor-loss fields of a run's metrics (docs/metrics.md#complete-motor-loss): altitude
and horizontal excursion after the fault, the spin rate, and what the isolator and
the reduced-attitude mode decided (their event lists)."""
import numpy as np


def motor_loss_metrics(t, pos_true, p_ref, rate_z, t_fault, isolation_events, mode_events,
                       effectiveness=None) -> dict:
    """Motor-loss fields of ``aftdo sim --json`` and ``aftdo analyze`` (docs/metrics.md).

    Parameters
    ----------
    t : (N,) s;  pos_true : (N, 3) true position, world m;  p_ref : (N, 3) world m.
    rate_z : (N,) or None
        True body z rate (rad/s), for the spin rate.
    t_fault : float or None
        Fault time ``t_f`` (s).
    isolation_events, mode_events : lists of dicts (``LossIsolator``, ``AttitudeStage``).
    effectiveness : (N, 4) or None
        Thrust-effectiveness estimates.

    Returns
    -------
    dict
        ``max_altitude_loss_m`` (largest ``z_ref - z`` after ``t_f``, m),
        ``horizontal_error_max_m`` (largest horizontal distance to the reference
        from ``t_f + 3 s`` to the end, m), ``spin_rate_rad_s`` (median body z rate
        over the same window, rad/s), ``fault_detected_motor``,
        ``fault_detected_motors``, ``fault_detection_delay_s``,
        ``fault_mode_switch_s`` (time of the switch to the reduced-attitude mode),
        ``fault_mode_recoverable``, ``fault_mode_reason``,
        ``effectiveness_final`` (mean estimate per motor over the last 2 s).
        ``None`` where not defined (no fault, no detection, run too short).
    """
    t = np.asarray(t, dtype=float)
    out = {'max_altitude_loss_m': None, 'horizontal_error_max_m': None,
           'spin_rate_rad_s': None, 'fault_detected_motor': None,
           'fault_detected_motors': [], 'fault_detection_delay_s': None,
           'fault_mode_switch_s': None, 'fault_mode_recoverable': None,
           'fault_mode_reason': None, 'effectiveness_final': None}
    if t.size == 0:
        return out
    if t_fault is not None:
        m = t >= float(t_fault)
        if m.any():
            out['max_altitude_loss_m'] = float(max(0.0, np.max(p_ref[m, 2] - pos_true[m, 2])))
        m3 = t >= float(t_fault) + 3.0
        if m3.any():
            e = pos_true[m3, 0:2] - p_ref[m3, 0:2]
            out['horizontal_error_max_m'] = float(np.max(np.hypot(e[:, 0], e[:, 1])))
            if rate_z is not None:
                out['spin_rate_rad_s'] = float(np.median(np.asarray(rate_z)[m3]))
    if isolation_events:
        first = isolation_events[0]
        out['fault_detected_motor'] = int(first['motor'])
        out['fault_detected_motors'] = [int(i) for i in isolation_events[-1]['motors']]
        if t_fault is not None:
            out['fault_detection_delay_s'] = float(first['t_detect']) - float(t_fault)
    if mode_events:
        out['fault_mode_switch_s'] = float(mode_events[0]['t'])
        out['fault_mode_recoverable'] = bool(mode_events[-1]['recoverable'])
        out['fault_mode_reason'] = str(mode_events[-1]['reason'])
    if effectiveness is not None and len(effectiveness):
        m = t >= t[-1] - 2.0
        out['effectiveness_final'] = [float(v) for v in np.mean(effectiveness[m], axis=0)]
    return out
