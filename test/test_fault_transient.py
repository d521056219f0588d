"""The motor-loss rule (a rotor the mode commands to its minimum is not saturated) and the
post-fault transient metrics (horizontal peak, tilt after the fault, 0.5 m re-entry),
on synthetic runs with a known answer."""
import numpy as np
import pytest

from aftdo_ros.core import loss
from aftdo_ros.core.metrics import compute_metrics, fault_transient, METRIC_KEYS
from aftdo_ros.core.rotation import euler_to_quat, tilt_cos
from aftdo_ros.core.run import RunData

DT = 0.004
T_F = 8.5
MOTOR_LOSS = {'kind': 'motor_failure', 'motor': 1, 'start': T_F}
MODE = {'t': T_F + 0.02, 'mode': 'reduced_attitude', 'motors': [1], 'recoverable': True,
        'reason': 'one rotor lost'}


def make_run(motor_cmd=None, horizontal=None, euler=None, mode=True, duration=20.0):
    """Hover at (0, 0, 5) m; ``horizontal(t)`` the x error (m), ``euler(t)`` (N, 3) rad."""
    t = np.arange(0.0, duration + DT / 2, DT)
    n = t.size
    pos = np.zeros((n, 3))
    pos[:, 2] = 5.0
    if horizontal is not None:
        pos[:, 0] = horizontal(t)
    ref = np.zeros((n, 3))
    ref[:, 2] = 5.0
    eul = np.zeros((n, 3)) if euler is None else euler(t)
    run = RunData(
        t=t, pos_true=pos, vel_true=np.zeros((n, 3)), euler_true=eul,
        pos_meas=pos.copy(), euler_meas=eul.copy(), pos_ref=ref,
        d_true=np.zeros((n, 6)), d_hat=None,
        motor_cmd=np.full((n, 4), 500.0) if motor_cmd is None else motor_cmd(t),
        rotor_speed=np.full((n, 4), 500.0),
        fault_events=[{'t': T_F, 'faults': [MOTOR_LOSS]}],
        info={'controller': 'aftdo', 'omega_min': 0.0, 'omega_max': 900.0})
    run.mode_events = [dict(MODE)] if mode else []
    return run


def mode_cmd(t, pair_top_s=0.0):
    """The mode's commands: motor 1 off, motor 3 (opposite) at zero for 5 s after the
    switch, the pair at 880 rad/s, and motor 2 at omega_max for ``pair_top_s``."""
    out = np.full((t.size, 4), 640.0)
    on = t >= MODE['t'] - 1e-9
    out[on, 0] = 0.0
    out[on & (t < MODE['t'] + 5.0), 2] = 0.0
    out[on, 1] = out[on, 3] = 880.0
    out[on & (t < MODE['t'] + pair_top_s), 1] = 900.0
    return out


def test_rotor_the_mode_commands_to_its_minimum_is_not_saturated():
    run = make_run(motor_cmd=mode_cmd)
    m = compute_metrics(run)
    assert m['loss_of_control'] is False
    assert m['saturation_longest_s'] == [0.0, 0.0, 0.0, 0.0]
    # the same commands without the mode: motor 3 at omega_min for 5 s is a saturation
    # (and motor 1 too: it is no longer switched off by the mode)
    m = compute_metrics(make_run(motor_cmd=mode_cmd, mode=False))
    assert m['loss_of_control'] is True and 'saturation' in m['loss_of_control_reason']
    assert m['saturation_longest_s'][2] == pytest.approx(5.0 - DT, abs=1.5 * DT)
    assert m['loss_of_control_time_s'] == pytest.approx(MODE['t'] + 2.0, abs=1.5 * DT)


def test_upper_limit_still_counts_in_the_mode():
    run = make_run(motor_cmd=lambda t: mode_cmd(t, pair_top_s=3.0))
    m = compute_metrics(run)
    assert m['loss_of_control'] is True
    assert m['loss_of_control_time_s'] == pytest.approx(MODE['t'] + 2.0, abs=1.5 * DT)
    sat = m['saturation_longest_s']
    assert sat[1] == pytest.approx(3.0, abs=1.5 * DT)
    assert sat[0] == sat[2] == sat[3] == 0.0
    run = make_run(motor_cmd=lambda t: mode_cmd(t, pair_top_s=1.5))
    m = compute_metrics(run)
    assert m['loss_of_control'] is False
    assert m['saturation_longest_s'][1] == pytest.approx(1.5, abs=1.5 * DT)


def test_tick_form_agrees_with_run_form_in_the_mode():
    """LossMonitor (simulator) with ``mode_on`` from the switch: the same verdict."""
    for top in (0.0, 3.0):
        run = make_run(motor_cmd=lambda t: mode_cmd(t, pair_top_s=top))
        x = np.zeros((run.n, 17))
        x[:, 2] = 5.0
        x[:, 6:10] = euler_to_quat(run.euler_true)
        mon = loss.LossMonitor(0.0, 900.0, stop_on_crash=False)
        off = np.array([True, False, False, False])
        for k in range(run.n):
            on = run.t[k] >= MODE['t'] - 1e-9
            mon.check(float(run.t[k]), x[k], run.motor_cmd[k], off if on else None, on)
        tick = mon.summary()
        lost, t_loc, reason = loss.loss_of_control(
            run.t, tilt_cos(x[:, 6:10]), x[:, 2], run.motor_cmd, limits=(0.0, 900.0),
            off=loss.off_mask(run.t, run.mode_events),
            mode=loss.mode_mask(run.t, run.mode_events))
        assert tick['lost'] is lost is (top > 2.0)
        assert tick['time_s'] == t_loc and tick['reason'] == reason


def swing(t):
    """Horizontal error (m): 0 before t_f, up to 2 m at t_f + 1 s, linearly down to 0.3 m at
    t_f + 3 s (0.5 m reached at t_f + 1 + 1.5 / 0.85 s), then 0.3 m."""
    s = t - T_F
    return np.where(s < 0.0, 0.0, np.where(s < 1.0, 2.0 * s,
                    np.where(s < 3.0, 2.0 - 0.85 * (s - 1.0), 0.3)))


def tilts(t):
    """Roll (rad): 50 deg at 2 s (before the fault), 38 deg at t_f + 0.5 s, 20 deg at
    t_f + 5 s, zero elsewhere."""
    e = np.zeros((t.size, 3))
    for t0, deg in ((2.0, 50.0), (T_F + 0.5, 38.0), (T_F + 5.0, 20.0)):
        e[np.abs(t - t0) < DT / 2, 0] = np.radians(deg)
    return e


def test_transient_from_the_fault_time():
    run = make_run(horizontal=swing, euler=tilts)
    m = compute_metrics(run)
    for key in ('horizontal_error_peak_m', 'max_tilt_post_fault_deg', 'reentry_time_0p5_s'):
        assert key in METRIC_KEYS
    assert m['horizontal_error_peak_m'] == pytest.approx(2.0, abs=1e-9)
    assert m['max_tilt_post_fault_deg'] == pytest.approx(38.0, abs=1e-9)
    assert m['max_tilt_deg'] == pytest.approx(50.0, abs=1e-9)   # whole run, kept
    grid = run.t[run.t >= T_F]
    expect = float(grid[np.flatnonzero(swing(grid) > 0.5)[-1] + 1] - T_F)
    assert expect == pytest.approx(1.0 + 1.5 / 0.85, abs=DT)
    assert m['reentry_time_0p5_s'] == pytest.approx(expect, abs=1e-9)
    # horizontal_error_max_m keeps its window from t_f + 3 s
    assert m['horizontal_error_max_m'] == pytest.approx(0.3, abs=1e-9)


def test_window_starting_at_tf_plus_3_would_differ():
    """The same figures from t_f + 3 s are 0.3 m, 20 deg and 0 s: the metric must not be
    computed from that window."""
    run = make_run(horizontal=swing, euler=tilts)
    late = fault_transient(run.t, run.pos_true, run.pos_ref, run.euler_true, T_F + 3.0)
    assert late['horizontal_error_peak_m'] == pytest.approx(0.3, abs=1e-9)
    assert late['max_tilt_post_fault_deg'] == pytest.approx(20.0, abs=1e-9)
    assert late['reentry_time_0p5_s'] == 0.0
    m = compute_metrics(run)
    assert m['horizontal_error_peak_m'] != pytest.approx(late['horizontal_error_peak_m'])
    assert m['max_tilt_post_fault_deg'] != pytest.approx(late['max_tilt_post_fault_deg'])
    assert m['reentry_time_0p5_s'] > 2.7


def test_transient_not_recovered_and_no_fault():
    run = make_run(horizontal=lambda t: np.where(t >= T_F, 0.6, 0.0))
    m = compute_metrics(run)
    assert m['reentry_time_0p5_s'] is None
    assert m['horizontal_error_peak_m'] == pytest.approx(0.6)
    run.fault_events = []
    out = fault_transient(run.t, run.pos_true, run.pos_ref, run.euler_true, None)
    assert out == {'horizontal_error_peak_m': None, 'max_tilt_post_fault_deg': None,
                   'reentry_time_0p5_s': None}
