"""compute_metrics against hand-computed answers on synthetic runs."""
import json
import math
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from aftdo_ros.core.metrics import (compute_metrics, estimation_error, METRIC_KEYS,
                                    omega_limits, recovery_time)
from aftdo_ros.core.rotation import quat_to_euler
from aftdo_ros.core.run import fault_time, RunData

DT = 0.004  # 250 Hz ticks
T_F = 8.5
Z_REF = 5.0
LOE = {'kind': 'loe', 'motor': 2, 'efficiency': 0.9, 'start': T_F}


def make_run(duration=20.0, z_err=None, d_true=None, d_hat=None, euler=None, z=None,
             motor_cmd=None, events=None, info=None, dt=DT):
    """A hovering run at (0, 0, 5) m with the given signals overridden."""
    t = np.arange(0.0, duration + dt / 2, dt)
    n = t.size
    pos = np.zeros((n, 3))
    pos[:, 2] = Z_REF
    if z_err is not None:
        pos[:, 2] = Z_REF + z_err(t)
    if z is not None:
        pos[:, 2] = z(t)
    ref = np.zeros((n, 3))
    ref[:, 2] = Z_REF
    eul = np.zeros((n, 3)) if euler is None else euler(t)
    return RunData(
        t=t, pos_true=pos, vel_true=np.zeros((n, 3)), euler_true=eul,
        pos_meas=pos.copy(), euler_meas=eul.copy(), pos_ref=ref,
        d_true=np.zeros((n, 6)) if d_true is None else d_true(t),
        d_hat=None if d_hat is None else d_hat(t),
        motor_cmd=np.full((n, 4), 400.0) if motor_cmd is None else motor_cmd(t),
        rotor_speed=np.full((n, 4), 400.0),
        fault_events=[{'t': T_F, 'faults': [LOE]}] if events is None else events,
        info={'controller': 'aftdo', 'omega_min': 0.0, 'omega_max': 800.0}
        if info is None else info)


def exp_err(a, tau):
    return lambda t: np.where(t >= T_F, a * np.exp(-(t - T_F) / tau), 0.0)


def first_tick_after(t_star, dt=DT):
    """Time after T_F of the first tick at or after T_F + t_star (hand grid)."""
    grid = np.arange(0.0, 100.0, dt)
    return float(grid[np.flatnonzero(grid >= T_F + t_star - 1e-12)[0]] - T_F)


def test_exponential_overshoot_recovery_rms():
    a, tau = 0.3, 0.5
    run = make_run(z_err=exp_err(a, tau), dt=0.001)
    m = compute_metrics(run)
    assert m['fault_time_s'] == pytest.approx(T_F)
    assert m['overshoot_pct'] == pytest.approx(a / Z_REF * 100.0)  # 6 %
    assert m['overshoot_m'] == pytest.approx(a)
    assert m['overshoot_3d_m'] == pytest.approx(a)
    # |e| = a exp(-s/tau) <= band from s* = tau ln(a/band) on.
    assert m['recovery_time_s'] == pytest.approx(tau * math.log(a / 0.05), abs=0.001)
    assert m['recovery_time_0p1_s'] == pytest.approx(tau * math.log(a / 0.1), abs=0.001)
    # RMS over the 20 s run: integral of a^2 exp(-2s/tau) over [0, 11.5] / 20.
    mean_sq = a * a * tau / 2.0 * (1.0 - math.exp(-2 * 11.5 / tau)) / 20.0
    assert m['rms_error_z_m'] == pytest.approx(math.sqrt(mean_sq), rel=0.01)
    assert m['rms_error_m'] == pytest.approx(math.sqrt(mean_sq), rel=0.01)
    post = a * a * tau / 2.0 / 11.5
    assert m['rms_error_post_fault_m'] == pytest.approx(math.sqrt(post), rel=0.01)
    assert m['loss_of_control'] is False
    assert m['loss_of_control_time_s'] is None
    assert m['estimation_error_pct'] is None  # no estimator
    assert m['estimation_note'] == 'no estimator'
    assert set(METRIC_KEYS) == set(m)
    json.dumps(m)  # JSON-able


def test_recovery_on_the_tick_grid():
    a, tau = 0.3, 0.5
    run = make_run(z_err=exp_err(a, tau))
    m = compute_metrics(run)
    assert m['recovery_time_s'] == pytest.approx(first_tick_after(tau * math.log(a / 0.05)))


def test_step_error_overshoot_and_recovery():
    # 0.2 m below the reference for 2 s after the fault, then exact.
    run = make_run(z_err=lambda t: np.where((t >= T_F) & (t < T_F + 2.0), -0.2, 0.0))
    m = compute_metrics(run)
    assert m['overshoot_pct'] == pytest.approx(4.0)
    assert m['recovery_time_s'] == pytest.approx(2.0, abs=1e-9)
    assert m['recovery_time_0p1_s'] == pytest.approx(2.0, abs=1e-9)


def test_overshoot_window_is_ten_seconds():
    # A larger error 11 s after the fault is outside the window.
    run = make_run(duration=25.0, z_err=lambda t: np.where(
        (t >= T_F) & (t < T_F + 1.0), 0.1, np.where(t > T_F + 11.0, 0.5, 0.0)))
    m = compute_metrics(run)
    assert m['overshoot_m'] == pytest.approx(0.1)
    assert m['recovery_time_s'] is None  # ends 0.5 m off


def test_not_recovered_and_partial_band():
    run = make_run(z_err=lambda t: np.where(t >= T_F, 0.2, 0.0))
    m = compute_metrics(run)
    assert m['recovery_time_s'] is None
    assert m['recovery_time_0p1_s'] is None
    # Settles at 0.07 m from T_F + 3 s: inside 0.1, never inside 0.05.
    run = make_run(z_err=lambda t: np.where(t >= T_F + 3.0, 0.07,
                                            np.where(t >= T_F, 0.3, 0.0)))
    m = compute_metrics(run)
    assert m['recovery_time_s'] is None
    assert m['recovery_time_0p1_s'] == pytest.approx(3.0, abs=1e-9)


def test_output_bias_shows_as_true_vs_measured():
    """An altitude sensor bias of +0.3 m from T_F: the controller holds the measurement at
    the reference, so the true altitude ends 0.3 m low; both are reported."""
    run = make_run(z_err=lambda t: np.where(t >= T_F + 1.0, -0.3, 0.0))
    run.pos_meas[:, 2] = run.pos_true[:, 2] + np.where(run.t >= T_F, 0.3, 0.0)
    m = compute_metrics(run)
    assert m['final_error_z_m'] == pytest.approx(-0.3)
    assert m['final_meas_error_z_m'] == pytest.approx(0.0)
    assert m['recovery_time_s'] is None  # judged on the true state


def test_never_leaves_band_is_zero():
    m = compute_metrics(make_run(z_err=lambda t: 0.01 * np.sin(t)))
    assert m['recovery_time_s'] == 0.0


def test_recovery_time_function_nan_is_outside():
    t = np.arange(0.0, 1.0, 0.1)
    err = np.zeros_like(t)
    err[-1] = np.nan
    assert recovery_time(t, err, 0.0, 0.05) is None


def step_d(values_after, before=None):
    """d_true: `before` (6,) everywhere, plus the step `values_after` from T_F."""
    before = np.zeros(6) if before is None else np.asarray(before, dtype=float)

    def d(t):
        out = np.tile(before, (t.size, 1))
        out[t >= T_F] += values_after
        return out
    return d


def test_estimation_error_known_offset():
    # Fault: z channel -1.0 m/s^2, roll +0.5 rad/s^2; constant wind 0.3 on x throughout;
    # a tiny change on yaw (below 10 % of the largest) is not a faulted channel.
    d_true = step_d([0.0, 0.0, -1.0, 0.5, 0.0, 0.002], before=[0.3, 0.0, 0.0, 0.0, 0.0, 0.0])
    offset = np.array([0.0, 0.0, 0.02, 0.05, 0.0, 0.0])
    run = make_run(d_true=d_true, d_hat=lambda t: d_true(t) + offset)
    m = compute_metrics(run)
    assert m['estimation_channels'] == ['z', 'roll']
    assert m['estimation_error_pct_per_channel']['z'] == pytest.approx(2.0)
    assert m['estimation_error_pct_per_channel']['roll'] == pytest.approx(10.0)
    assert m['estimation_error_pct'] == pytest.approx(math.sqrt((2.0 ** 2 + 10.0 ** 2) / 2))


def test_faulted_channels_per_group_and_floor():
    # roll changes by 0.08 rad/s^2 (8 % of the 1.0 m/s^2 change of z): compared within
    # the rotational group it is the largest change, and above the 0.05 floor.
    d_true = step_d([0.0, 0.0, -1.0, 0.08, 0.0, 0.0])
    offset = np.array([0.0, 0.0, 0.03, 0.004, 0.0, 0.0])
    est = estimation_error(make_run(d_true=d_true, d_hat=lambda t: d_true(t) + offset), T_F)
    assert est['channels'] == ['z', 'roll']
    assert est['per_channel']['z'] == pytest.approx(3.0)
    assert est['per_channel']['roll'] == pytest.approx(5.0)
    # Changes below the floor (0.05) are not faults: no figure at all.
    d_small = step_d([0.0, 0.0, -0.04, 0.03, 0.0, 0.0])
    est = estimation_error(make_run(d_true=d_small, d_hat=d_small), T_F)
    assert est['pct'] is None and est['channels'] == []
    assert est['note'].startswith('no disturbance change')


def test_estimation_error_window_and_nan():
    # The estimate is wrong before T_F + 0.5 s (outside the window) and NaN before T_F.
    d_true = step_d([0.0, 0.0, -2.0, 0.0, 0.0, 0.0])

    def d_hat(t):
        out = d_true(t) + np.array([0, 0, 0.1, 0, 0, 0])  # 5 % of 2.0
        out[t < T_F + 0.5, 2] = 0.0
        out[t < T_F] = np.nan
        return out
    est = estimation_error(make_run(d_true=d_true, d_hat=d_hat), T_F)
    assert est['channels'] == ['z']
    assert est['pct'] == pytest.approx(5.0)


def test_estimation_error_none_without_fault_change():
    run = make_run(d_true=lambda t: np.full((t.size, 6), 0.2),
                   d_hat=lambda t: np.full((t.size, 6), 0.2))
    assert compute_metrics(run)['estimation_error_pct'] is None


def test_fault_time_from_events_not_wind():
    events = [{'t': 0.0, 'faults': [{'kind': 'constant', 'velocity': [1, 0, 0]}]},
              {'t': 3.0, 'faults': []},
              {'t': 6.0, 'faults': [LOE]}]
    assert fault_time(events) == 6.0
    assert fault_time([]) is None
    run = make_run(z_err=lambda t: np.where((t >= 6.0) & (t < 7.0), 0.2, 0.0), events=events)
    m = compute_metrics(run)
    assert m['fault_time_s'] == 6.0
    assert m['recovery_time_s'] == pytest.approx(1.0, abs=1e-9)


def test_no_fault_uses_start():
    run = make_run(z_err=lambda t: np.where(t < 1.0, 0.2, 0.0), events=[])
    m = compute_metrics(run)
    assert m['fault_time_s'] is None
    assert m['recovery_time_s'] == pytest.approx(1.0, abs=1e-9)
    assert m['estimation_error_pct'] is None and m['estimation_note'] == 'no fault'


def test_loss_of_control_tilt():
    rate = 0.5  # rad/s roll from T_F
    run = make_run(euler=lambda t: np.stack(
        [np.where(t >= T_F, rate * (t - T_F), 0.0), np.zeros_like(t), np.zeros_like(t)], 1))
    m = compute_metrics(run)
    assert m['loss_of_control'] is True
    assert m['loss_of_control_reason'].startswith('tilt')
    assert m['loss_of_control_time_s'] == pytest.approx(T_F + (math.pi / 2) / rate, abs=DT)
    assert m['max_tilt_deg'] > 90.0


def test_tilt_combines_roll_and_pitch():
    run = make_run(euler=lambda t: np.tile([0.3, 0.4, 1.0], (t.size, 1)))
    expected = math.degrees(math.acos(math.cos(0.3) * math.cos(0.4)))
    assert compute_metrics(run)['max_tilt_deg'] == pytest.approx(expected)


def test_loss_of_control_ground():
    # Falls at 1 m/s from T_F: z = 0 at T_F + 5 s.
    run = make_run(z=lambda t: np.where(t >= T_F, Z_REF - (t - T_F), Z_REF))
    m = compute_metrics(run)
    assert m['loss_of_control'] is True
    assert 'ground' in m['loss_of_control_reason']
    assert m['loss_of_control_time_s'] == pytest.approx(T_F + 5.0, abs=DT)
    assert m['recovery_time_s'] is None


def test_loss_of_control_saturation():
    def cmd(t):
        out = np.full((t.size, 4), 400.0)
        out[(t >= 9.0), 0] = 800.0               # motor 1 at omega_max from 9 s on
        out[(t >= 2.0) & (t < 3.0), 1] = 0.0     # 1 s at omega_min: not a loss
        return out
    run = make_run(motor_cmd=cmd)
    m = compute_metrics(run)
    assert m['loss_of_control'] is True
    assert 'saturation' in m['loss_of_control_reason']
    assert m['loss_of_control_time_s'] == pytest.approx(11.0, abs=1.5 * DT)
    assert m['saturation_time_s'] == pytest.approx(1.0 + 11.0, abs=3 * DT)
    # The limit comes from run/info when given there: 1.5 s -> lost at 9 + 1.5 s; 20 s -> never.
    run.info = {'controller': 'aftdo', 'omega_max': 800.0, 'limits': {'saturation_limit_s': 1.5}}
    m = compute_metrics(run)
    assert m['loss_of_control_time_s'] == pytest.approx(10.5, abs=1.5 * DT)
    run.info['limits']['saturation_limit_s'] = 20.0
    assert compute_metrics(run)['loss_of_control'] is False
    # Unknown limits: no saturation figures, no saturation loss.
    run.info = {'controller': 'smc'}
    m = compute_metrics(run)
    assert m['saturation_time_s'] is None
    assert m['loss_of_control'] is False


def test_control_effort_and_variation():
    def cmd(t):
        out = np.full((t.size, 4), 400.0)
        out[1::2, 0] = 410.0   # a 10 rad/s square wave on motor 1, every tick
        return out
    run = make_run(motor_cmd=cmd)
    m = compute_metrics(run)
    n = run.n
    n_odd = n // 2
    assert m['control_variation_rad_s'] == pytest.approx(10.0)
    expected = (4 * 400.0 ** 2 * n + (410.0 ** 2 - 400.0 ** 2) * n_odd) / n
    assert m['control_effort_rad2_s2'] == pytest.approx(expected)


def test_omega_limits_lookup():
    assert omega_limits({'omega_min': 10, 'omega_max': 900}) == (10.0, 900.0)
    assert omega_limits({'vehicle': {'omega_max': 900}}) == (0.0, 900.0)
    assert omega_limits({'limits': {'omega_min': 1.0, 'omega_max': 2.0}}) == (1.0, 2.0)
    assert omega_limits({}) is None
    assert omega_limits({'omega_max': 'x'}) is None


def test_from_records_matches_independent_conversion():
    rng = np.random.default_rng(3)
    recs = []
    quats = Rotation.from_euler('ZYX', rng.uniform(-0.5, 0.5, (5, 3))).as_quat()
    for k in range(5):
        state = np.concatenate([rng.normal(size=3), rng.normal(size=3), quats[k],
                                rng.normal(size=3), rng.uniform(300, 500, 4)])
        recs.append(SimpleNamespace(
            t=k * DT, state=state, d_true=rng.normal(size=6), y=state[:13] + 0.01,
            d_hat=None if k == 0 else rng.normal(size=6), pos_ref=[0, 0, 5], yaw_ref=0.1,
            q_d=[0, 0, 0, 1], thrust_sp=19.6, position_tick=True,
            motor_cmd=rng.uniform(300, 500, 4), motor_applied=rng.uniform(300, 500, 4),
            wind=[1, 0, 0], fault_active={'t': 0.0, 'faults': [LOE]} if k == 2 else None))
    run = RunData.from_records(recs, info={'controller': 'aftdo'})
    # scipy's intrinsic 'ZYX' returns [yaw, pitch, roll].
    expected = Rotation.from_quat(quats).as_euler('ZYX')[:, ::-1]
    np.testing.assert_allclose(run.euler_true, expected, atol=1e-12)
    np.testing.assert_allclose(quat_to_euler(quats), expected, atol=1e-12)
    assert np.all(np.isnan(run.d_hat[0])) and np.all(np.isfinite(run.d_hat[1:]))
    assert run.fault_events == [{'t': 0.0, 'faults': [LOE]}]
    np.testing.assert_allclose(run.rotor_speed, [r.state[13:17] for r in recs])
    assert run.label == 'aftdo'


def test_rundata_checks_shapes():
    run = make_run(duration=1.0)
    with pytest.raises(ValueError, match='d_true'):
        RunData(t=run.t, pos_true=run.pos_true, vel_true=run.vel_true,
                euler_true=run.euler_true, pos_meas=run.pos_meas, euler_meas=run.euler_meas,
                pos_ref=run.pos_ref, d_true=run.d_true[:, :3], d_hat=None,
                motor_cmd=run.motor_cmd, rotor_speed=run.rotor_speed)


@pytest.mark.parametrize('case', ['tilt', 'ground', 'saturation', 'none'])
def test_loss_rule_tick_and_run_forms_agree(case):
    """core.loss: LossMonitor (per tick: simulator, sim_node) and loss_of_control (whole
    run: metrics) find the same first event with the same reason."""
    from aftdo_ros.core import loss
    from aftdo_ros.core.rotation import euler_to_quat, tilt_cos
    n = 2000
    t = np.arange(n) * DT
    eul = np.zeros((n, 3))
    z = np.full(n, 5.0)
    cmd = np.full((n, 4), 400.0)
    if case == 'tilt':
        eul[:, 0] = np.linspace(0.0, 2.0, n)          # roll passes 90 deg
    elif case == 'ground':
        z = np.linspace(1.0, -1.0, n)
    elif case == 'saturation':
        cmd[300:500, 2] = 800.0                        # 0.8 s at the limit: no loss
        cmd[900:, 1] = 0.0                             # from 3.6 s on at omega_min
    x = np.zeros((n, 17))
    x[:, 2] = z
    x[:, 6:10] = euler_to_quat(eul)
    mon = loss.LossMonitor(0.0, 800.0, saturation_limit_s=2.0, ground_z=0.0,
                           stop_on_crash=False)
    for k in range(n):
        mon.check(float(t[k]), x[k], cmd[k])
    tick = mon.summary()
    lost, t_loc, reason = loss.loss_of_control(t, tilt_cos(x[:, 6:10]), z, cmd,
                                               limits=(0.0, 800.0), saturation_limit_s=2.0)
    assert tick['lost'] is lost is (case != 'none')
    assert tick['time_s'] == t_loc and tick['reason'] == reason
    if case == 'saturation':
        assert reason == loss.reason_saturation(2.0) and t_loc > 3.6 + 2.0


def test_fault_response_closed_form():
    """e = z - z_ref: 0 before the fault, then a damped oscillation
    0.2 exp(-(t - t_f)) cos(2 pi (t - t_f)); its largest |e| in [t_f, t_f + 10 s] is
    0.2 at t_f, so fault_response = 0.2 / 5 * 100 = 4 %, equal to the overshoot."""
    def err(t):
        s = t - T_F
        return np.where(s >= 0, 0.2 * np.exp(-np.maximum(s, 0)) * np.cos(2 * np.pi * s), 0.0)
    m = compute_metrics(make_run(z_err=err, dt=0.001))
    assert m['fault_response_pct'] == pytest.approx(4.0)
    assert m['fault_response_m'] == pytest.approx(0.2)
    assert m['fault_response_pct'] == pytest.approx(m['overshoot_pct'])


def test_fault_response_ignores_pre_fault_offset():
    """A constant -0.1 m offset before and after the fault plus a +0.15 m step in
    [t_f, t_f + 1 s): the overshoot counts the offset (|-0.1 + 0.15| = 0.05 vs the
    offset 0.1 -> 2 %), the fault response only the step (0.15 / 5 = 3 %); with the
    offset alone the response is 0 and the overshoot still 2 %."""
    step = lambda t: -0.1 + np.where((t >= T_F) & (t < T_F + 1.0), 0.15, 0.0)  # noqa: E731
    m = compute_metrics(make_run(z_err=step))
    assert m['overshoot_pct'] == pytest.approx(2.0)
    assert m['fault_response_pct'] == pytest.approx(3.0)
    assert m['fault_response_m'] == pytest.approx(0.15)
    m0 = compute_metrics(make_run(z_err=lambda t: np.full_like(t, -0.1)))
    assert m0['overshoot_pct'] == pytest.approx(2.0)
    assert m0['fault_response_pct'] == pytest.approx(0.0, abs=1e-9)


def test_fault_response_window_and_no_fault():
    """A 0.5 m excursion 11 s after the fault is outside the 10 s window; no fault: None;
    the pure function agrees with a hand computation on a 3-tick trace."""
    from aftdo_ros.core.metrics import fault_response
    run = make_run(duration=25.0, z_err=lambda t: np.where(
        (t >= T_F) & (t < T_F + 1.0), 0.1, np.where(t > T_F + 11.0, 0.5, 0.0)))
    assert compute_metrics(run)['fault_response_m'] == pytest.approx(0.1)
    none = compute_metrics(make_run(events=[]))
    assert none['fault_response_pct'] is None and none['fault_response_m'] is None
    t = np.array([0.0, 0.5, 1.0, 1.5])
    pct, metres = fault_response(t, np.array([0.2, 0.4, 0.1, 0.6]), np.full(4, 2.0), 1.0)
    # e_pre = mean(0.2, 0.4) = 0.3; deviations 0.2, 0.3 -> 0.3 m, 15 %
    assert metres == pytest.approx(0.3) and pct == pytest.approx(15.0)


def test_pre_fault_saturation_and_command_change_closed_form():
    """pre_fault_saturation_s: the longest stretch of one rotor at a limit among the ticks
    before t_f (last minus first tick of the stretch, as saturation_longest_s counts it);
    stretches from t_f on do not count. command_change_mean: mean |delta omega| per rotor
    and tick."""
    def cmd(t):
        out = np.full((t.size, 4), 400.0)
        out[(t >= 2.0) & (t < 2.5), 1] = 0.0          # 0.5 s at omega_min before t_f
        out[(t >= 3.0) & (t < 3.3), 2] = 800.0        # 0.3 s at omega_max before t_f
        out[(t >= T_F) & (t < T_F + 1.5), 0] = 800.0  # 1.5 s after t_f: not counted
        out[1::2, 3] = 420.0                          # a 20 rad/s square wave on motor 4
        return out
    run = make_run(motor_cmd=cmd)
    m = compute_metrics(run)
    t = run.t
    first = t[t >= 2.0][0]
    last = t[t < 2.5][-1]
    assert m['pre_fault_saturation_s'] == pytest.approx(last - first, abs=1e-9)
    assert m['pre_fault_saturation_s'] == pytest.approx(0.5 - DT, abs=1.01 * DT)
    assert max(m['saturation_longest_s']) == pytest.approx(1.5 - DT, abs=1.01 * DT)
    c = cmd(t)
    expected = np.mean(np.abs(np.diff(c, axis=0)))
    assert m['command_change_mean'] == pytest.approx(expected, rel=1e-12)
    # closed form: motor 4 changes by 20 every tick; each limit stretch adds 2 x its jump
    n = t.size
    closed = (20.0 * (n - 1) + 2 * 400.0 * 3) / (4 * (n - 1))
    assert m['command_change_mean'] == pytest.approx(closed, rel=1e-12)
    assert m['command_change_mean'] == pytest.approx(m['control_variation_rad_s'] / 4)
    # no fault: the whole run counts; unknown limits: None
    run.fault_events = []
    whole = compute_metrics(run)['pre_fault_saturation_s']
    assert whole == pytest.approx(1.5 - DT, abs=1.01 * DT)
    run.info = {'controller': 'smc'}
    assert compute_metrics(run)['pre_fault_saturation_s'] is None
