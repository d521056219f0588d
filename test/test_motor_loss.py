"""Complete motor loss: effectiveness from d_hat, isolation, the reduced-attitude mode.

Closed-form checks of the estimator and the isolator, the steady spin rate
against the closed loop, the plant step at the spin rate, and the scenarios
(paper_a with the mode, paper_b and the gusts without false isolation, two
adjacent rotors reported as a loss of control with the reason).
"""
import math

import numpy as np
import pytest

from aftdo_ros.core.controllers.reduced_attitude import (recoverable, relaxed_hover,
                                                         steady_spin_rate)
from aftdo_ros.core.controllers.spin_trim import opposite
from aftdo_ros.core.diagnosis.isolation import EffectivenessEstimator, LossIsolator
from aftdo_ros.core.diagnosis.loss_metrics import motor_loss_metrics
from aftdo_ros.core.observers.model import measured_channels
from aftdo_ros.core.plant.lumped import nominal_kernel
from aftdo_ros.core.plant.quadrotor import derivative, disturbance, hover_state, pack_params
from aftdo_ros.core.plant.rotors import allocation_matrix
from aftdo_ros.core.scenario import load_scenario
from aftdo_ros.core.simulator import simulate


@pytest.fixture(scope='module')
def params():
    return load_scenario('paper_a').params


@pytest.mark.parametrize('lam', [(1.0, 0.81, 0.81, 1.0), (0.0, 1.0, 1.0, 1.0),
                                 (0.5, 1.0, 0.7, 0.9)])
def test_effectiveness_from_the_true_disturbance_is_the_thrust_fraction(params, lam):
    """Fed with the true lumped disturbance of rotors at thrust fractions ``lam``
    (level, at rest), the estimate converges to ``lam``."""
    x = hover_state(params)
    u = np.full(4, params.hover_speed)
    x[13:17] = np.sqrt(np.asarray(lam)) * u          # actual speeds: speed fraction
    d = disturbance(params, x, u)
    est = EffectivenessEstimator(params, 0.004)
    for _ in range(100):
        value = est.update(x[:13], d, u)
    np.testing.assert_allclose(value, lam, atol=1e-9)


def test_isolator_fits_a_single_rotor_deficit(params):
    """The one-step residual of a lost rotor 3 (actual accelerations minus nominal)
    gives the single-rotor fit 0 for motor 3 and isolates it after the persistence."""
    P = pack_params(params)
    x = hover_state(params)
    u = np.full(4, params.hover_speed)
    x[15] = 0.0                                      # motor 3 stopped
    acc_true = np.empty(6)
    nominal_kernel(x, x[13:17], P, acc_true)         # true = nominal of the actual speeds
    acc_nom = np.empty(6)
    nominal_kernel(x, u, P, acc_nom)
    iso = LossIsolator(params, 0.004)
    x1, x2 = np.empty(6), np.empty(6)
    measured_channels(x[:13], x1, x2)
    dt = 0.004
    decisions = []
    for k in range(10):
        decisions.append(iso.update(k * dt, x[:13], x2 + k * dt * acc_true, acc_nom, u))
        if k > 0:
            np.testing.assert_allclose(iso.fit[2], 0.0, atol=1e-9)
    dec = [d for d in decisions if d is not None]
    assert len(dec) == 1 and dec[0]['motor'] == 3 and dec[0]['motors'] == [3]
    assert dec[0]['t_detect'] == pytest.approx(iso.n_persist * dt)


def test_recoverable_cases():
    assert recoverable([1])[0] and recoverable([2, 4])[0]
    ok, reason = recoverable([1, 2])
    assert not ok and 'adjacent' in reason
    assert not recoverable([1, 2, 3])[0]
    assert [opposite(i) for i in (1, 2, 3, 4)] == [3, 4, 1, 2]


def test_steady_spin_rate_two_opposing_is_the_closed_form(params):
    """Two opposing rotors lost: ``K_r,z r = c m g`` (both rotors left push the same way)."""
    r, f_opp = steady_spin_rate(params, failed=(1, 3))
    assert f_opp == 0.0
    assert r == pytest.approx(params.c * params.weight / params.drag_rotational[2], rel=1e-6)


@pytest.mark.parametrize('failed', [(1,), (2,), (1, 3)])
def test_relaxed_hover_is_an_equilibrium_of_the_plant(params, failed):
    """Closed form: at the fixed point of ``relaxed_hover`` the plant's own ODE has no
    angular acceleration (every body torque balanced by the spin) and, with the
    primary axis vertical, no vertical acceleration; the primary-axis tilt is the
    trim's (0.245 rad for one rotor lost, 0 for two opposing)."""
    h = relaxed_hover(params, failed)
    w, n_B = h['rates'], h['n_B']
    np.testing.assert_allclose(np.sign(w[2]) * w / np.linalg.norm(w), n_B, atol=1e-9)
    assert np.sign(w[2]) == (1.0 if failed[0] in (1, 3) else -1.0)   # spin direction
    assert h['thrusts'][[m - 1 for m in failed]].tolist() == [0.0] * len(failed)
    assert np.all(h['speeds'] <= params.omega_max)
    # attitude: body n_B along world z (rotation about the axis n_B x e3)
    ax = np.cross(n_B, [0.0, 0.0, 1.0])
    s_, c_ = np.linalg.norm(ax), n_B[2]
    q = (np.r_[ax / s_ * math.sin(0.5 * math.atan2(s_, c_)), math.cos(0.5 * math.atan2(s_, c_))]
         if s_ > 1e-12 else np.array([0.0, 0.0, 0.0, 1.0]))
    x = np.concatenate([[0.0, 0.0, 5.0], np.zeros(3), q, w, h['speeds']])
    xd = derivative(params, x, h['speeds'])
    np.testing.assert_allclose(xd[10:13], 0.0, atol=1e-6)          # w' = 0 (rad/s^2)
    assert abs(xd[5]) < 1e-9                                        # z'' = 0 (m/s^2)
    np.testing.assert_allclose(xd[13:17], 0.0, atol=1e-9)           # rotors at trim
    if len(failed) == 1:
        assert h['tilt'] == pytest.approx(math.atan2(math.hypot(w[0], w[1]), abs(w[2])), rel=1e-9)
        assert 0.2 < h['tilt'] <= 0.25 and 0.0 < h['f_opp'] < 0.25 * params.weight
    else:
        assert h['tilt'] == 0.0 and h['f_opp'] == 0.0


def test_steady_spin_rate_is_the_closed_loop_one(params):
    """One rotor lost: the fixed point of the docstring matches the closed loop's spin
    (median body z rate once the altitude is back, scenario A) within 5 %."""
    r_pred, f_opp = steady_spin_rate(params, failed=(1,))
    assert 0.0 < f_opp < 0.25 * params.weight
    yaw = allocation_matrix(params)[3]
    # the yaw balance of the fixed point itself
    F_pair = (params.weight / math.cos(0.25) - f_opp) / 2.0
    assert r_pred == pytest.approx((yaw[1] + yaw[3]) * F_pair / params.drag_rotational[2]
                                   + yaw[2] * f_opp / params.drag_rotational[2], rel=0.03)
    # idealized (no sensor noise, exact model): the fixed point is the plant's own
    res = simulate(load_scenario('paper_a', duration=20.0, noise_scale=0.0, model='exact'),
                   'aftdo')
    late = res.t >= 16.0
    r_sim = float(np.median(res.state[late, 12]))
    print(f'steady spin: predicted {r_pred:.2f} rad/s, closed loop {r_sim:.2f} rad/s')
    assert r_sim == pytest.approx(r_pred, rel=0.05)
    # the primary-axis tilt (angle of the body rate vector from body z) is the trim's
    w = res.state[late, 10:13]
    tilt_sim = float(np.median(np.arctan2(np.hypot(w[:, 0], w[:, 1]), w[:, 2])))
    tilt_pred = relaxed_hover(params, (1,))['tilt']
    print(f'primary axis tilt: predicted {tilt_pred:.3f} rad, closed loop {tilt_sim:.3f} rad')
    assert tilt_sim == pytest.approx(tilt_pred, rel=0.1)
    # idealized, the mode keeps the altitude (was 1.5 m lost with 2 F_max < m g)
    m = res.metrics()
    assert m['loss_of_control'] is False
    assert m['max_altitude_loss_m'] < 0.1 and m['horizontal_error_max_m'] < 0.3


def test_scenario_a_one_seed_with_noise_meets_the_targets():
    """Scenario A with the defaults (sensor noise, model mismatch, seed 1): motor 1
    isolated within 100 ms, no loss of control, altitude loss below the paper's 0.4 m
    and the horizontal error from t_f + 3 s below 0.5 m (issue 10's targets; the
    10-seed medians are in docs/motor_loss.md). Seed 1 measures 0.058 m and 0.22 m
    (0.067 m and 0.35 m without the mode's ``opp_torque_weight``), isolated after 16 ms
    by the isolator's onset rule; isolated after 20 ms (the persistence alone, before
    that weight) it lost 0.298 m and its horizontal error was 1.06 m."""
    m = simulate(load_scenario('paper_a', seed=1), 'aftdo').metrics()
    print({k: m[k] for k in ('max_altitude_loss_m', 'horizontal_error_max_m',
                             'spin_rate_rad_s', 'fault_detection_delay_s')})
    assert m['fault_detected_motors'] == [1] and m['fault_detection_delay_s'] < 0.1
    assert m['loss_of_control'] is False, m['loss_of_control_events']
    assert m['max_altitude_loss_m'] < 0.4
    assert m['horizontal_error_max_m'] < 0.5


def test_plant_step_is_adequate_at_the_spin_rate():
    """RK4 at 1 kHz against 4 kHz through the switch and the spin-up (scenario A,
    AFTDO-FTC): the trajectories agree to well below a millimetre."""
    sc = load_scenario('paper_a', duration=11.0)
    a = simulate(sc, 'aftdo')
    b = simulate(sc.with_overrides(plant_dt=0.00025), 'aftdo')
    assert a.mode_events and b.mode_events
    assert a.state[-1, 12] > 5.0                     # spinning
    assert np.abs(a.state[:, 0:3] - b.state[:, 0:3]).max() < 1e-6
    assert np.abs(a.state[:, 10:13] - b.state[:, 10:13]).max() < 1e-5


def test_paper_b_effectiveness_and_no_isolation():
    """Two motors at 90 % speed (idealized: no noise, exact model): their thrust
    effectiveness settles at 0.81 (within 5 %), the healthy ones at 1, and nothing is
    isolated."""
    res = simulate(load_scenario('paper_b', noise_scale=0.0, model='exact'), 'aftdo')
    assert res.isolation_events == [] and res.mode_events == []
    late = res.t >= res.t[-1] - 2.0
    eff = res.effectiveness[late].mean(axis=0)
    np.testing.assert_allclose(eff[[1, 2]], 0.81, rtol=0.05)
    np.testing.assert_allclose(eff[[0, 3]], 1.0, rtol=0.05)


def test_gusts_no_isolation():
    res = simulate(load_scenario('circle_gusts'), 'aftdo')
    assert res.isolation_events == []


def test_two_adjacent_rotors_loss_of_control_with_reason():
    res = simulate(load_scenario('motor_loss_adjacent'), 'aftdo')
    m = res.metrics()
    assert m['loss_of_control'] is True and 8.5 < m['loss_of_control_time_s'] < 10.0
    assert m['fault_detected_motors'] == [1, 2]
    assert m['fault_mode_recoverable'] is False and 'adjacent' in m['fault_mode_reason']


def test_two_opposing_rotors_isolated_together():
    res = simulate(load_scenario('motor_loss_opposing', duration=9.0), 'aftdo')
    assert len(res.isolation_events) == 1
    assert res.isolation_events[0]['motors'] == [1, 3]
    assert res.isolation_events[0]['t_detect'] - 8.5 < 0.1
    assert res.mode_events[0]['motors'] == [1, 3] and res.mode_events[0]['recoverable']


def test_two_opposing_rotors_with_noise_hold_position():
    """Motors 1 and 3 lost, default noise, seed 1: the pair (2, 4) holds the altitude
    (< 0.4 m) and the position (< 0.5 m from t_f + 3 s) with no loss of control; with
    the one-rotor gains and a design that assumed a pitch torque the pair cannot give,
    the position spiralled out (7.7 m) and the pair saturated."""
    res = simulate(load_scenario('motor_loss_opposing', seed=1), 'aftdo')
    m = res.metrics()
    print({k: m[k] for k in ('max_altitude_loss_m', 'horizontal_error_max_m',
                             'spin_rate_rad_s', 'fault_detection_delay_s')})
    assert m['fault_detected_motors'] == [1, 3]
    assert m['loss_of_control'] is False, m['loss_of_control_events']
    assert m['max_altitude_loss_m'] < 0.4
    assert m['horizontal_error_max_m'] < 0.5
    # the spin approaches c m g / K_r,z with the time constant Iz / K_r,z = 3.2 s:
    # 11.5 s after the fault it is within 5 % of the closed form
    r_end = float(np.median(res.state[res.t >= 19.0, 12]))
    r_pred = relaxed_hover(load_scenario('motor_loss_opposing').params, (1, 3))['spin']
    assert r_end == pytest.approx(r_pred, rel=0.05)


def test_metrics_fields():
    t = np.arange(0.0, 10.0, 0.5)
    state = np.zeros((t.size, 17))
    state[:, 2] = 5.0
    state[t >= 2.0, 2] = 4.7
    state[:, 0] = np.where(t >= 5.0, 0.3, 1.0)
    state[:, 12] = 12.0
    p_ref = np.zeros((t.size, 3))
    p_ref[:, 2] = 5.0
    iso = [{'motor': 2, 't_detect': 1.05, 'motors': [2]}]
    mode = [{'t': 1.1, 'mode': 'reduced_attitude', 'motors': [2], 'recoverable': True,
             'reason': 'r'}]
    m = motor_loss_metrics(t, state[:, 0:3], p_ref, state[:, 12], 1.0, iso, mode)
    assert m['max_altitude_loss_m'] == pytest.approx(0.3)
    assert m['horizontal_error_max_m'] == pytest.approx(1.0)     # from t_f + 3 = 4 s
    assert m['spin_rate_rad_s'] == pytest.approx(12.0)
    assert m['fault_detected_motor'] == 2 and m['fault_detected_motors'] == [2]
    assert m['fault_detection_delay_s'] == pytest.approx(0.05)
    assert m['fault_mode_switch_s'] == pytest.approx(1.1)


def test_paper_preset_mode_runs_and_reports():
    """Paper preset (no yaw drag, Iz = 2.5 kg m^2), without sensor noise: the mode's
    Riccati design holds at zero yaw drag (motor 1 isolated after t_f, the mode on);
    the spin builds up too slowly and the loss of control is reported. With the
    benchmark noise this heavy vehicle already loses control before the fault, like
    every family (docs/results.md), so that case cannot show the mode."""
    sc = load_scenario('paper_a', preset='paper', noise_scale=0.0)
    res = simulate(sc, 'aftdo')
    assert [e['motor'] for e in res.isolation_events][:1] == [1]
    assert res.isolation_events[0]['t_detect'] > sc.fault_time
    assert res.mode_events and res.mode_events[0]['t'] > sc.fault_time
    assert res.loss_of_control['lost']
    assert any('ground' in reason for _t, reason in res.loss_of_control['events'])


def test_bag_round_trip_motor_loss_fields(tmp_path):
    """An offline bag holds the effectiveness, the isolation and the switch; its metrics
    equal the offline run's."""
    from aftdo_ros.analysis.rundata import load_run
    from aftdo_ros.recording.offline import OfflineBagRecorder
    from aftdo_ros.core.metrics import compute_metrics
    sc = load_scenario('paper_a', duration=12.0)
    res = simulate(sc, 'aftdo')
    from aftdo_ros.core.simulator import run_info
    with OfflineBagRecorder(tmp_path / 'bag', info=run_info(sc, 'aftdo', 'aftdo')) as rec:
        simulate(sc, 'aftdo', sink=rec)
    run = load_run(tmp_path / 'bag')
    assert run.isolation_events == res.isolation_events
    assert run.mode_events == res.mode_events
    np.testing.assert_allclose(run.effectiveness, res.effectiveness, atol=1e-12)
    a, b = compute_metrics(run), res.metrics()
    for key in ('max_altitude_loss_m', 'horizontal_error_max_m', 'spin_rate_rad_s',
                'fault_detected_motors', 'fault_detection_delay_s', 'fault_mode_switch_s'):
        assert a[key] == pytest.approx(b[key], abs=1e-9), key


def test_mode_uses_only_its_inputs_and_the_nominal_model(monkeypatch):
    """The reduced-attitude controller is a function of what the pipeline hands it
    (measured or estimated state, observer estimate, position-loop demand) and of the
    nominal model: replayed on those inputs alone, a fresh controller built from
    ``nominal_params`` gives the run's commands bit for bit; built from the plant's
    truth it does not (so the replay sees the model used), and the state it was handed
    is not the plant's (sensor noise, model mismatch: paper_a's defaults)."""
    from aftdo_ros.core.controllers import reduced_attitude as ra
    calls = []
    orig = ra.ReducedAttitudeController.update

    def spy(self, dt, y, d_hat, n_des, f_des):
        out = orig(self, dt, y, d_hat, n_des, f_des)
        calls.append((dt, np.array(y, dtype=float), None if d_hat is None else np.array(d_hat),
                      np.array(n_des, dtype=float), float(f_des), out.copy()))
        return out

    monkeypatch.setattr(ra.ReducedAttitudeController, 'update', spy)
    sc = load_scenario('paper_a', duration=9.3)
    res = simulate(sc, 'aftdo')
    assert res.mode_events and len(calls) > 150

    def replay(params):
        ctl = ra.ReducedAttitudeController(params, res.mode_events[0]['motors'])
        return np.array([orig(ctl, dt, y, d, n, f) for dt, y, d, n, f, _ in calls])

    logged = np.array([c[-1] for c in calls])
    np.testing.assert_array_equal(replay(sc.nominal_params), logged)
    assert np.abs(replay(sc.params) - logged).max() > 1.0          # rad/s
    t_mode = res.mode_events[0]['t'] + sc.control_dt * np.arange(len(calls))
    k = np.searchsorted(res.t, t_mode - 1e-9)
    truth = res.state[k, 0:13]
    y = np.array([c[1] for c in calls])
    assert np.all(np.abs(y - truth).max(axis=1) > 1e-6)


@pytest.mark.parametrize('motor, seed', [(1, 1), (2, 1), (3, 6), (4, 7)])
def test_every_rotor_lost_keeps_control_with_margin(motor, seed):
    """paper_a with each rotor lost (defaults: noise, mismatch, shared estimator), to
    t_f + 2.5 s (past the 2 s saturation rule's first chance at t_f + 2.03 s): control
    kept, the altitude loss below 0.4 m, and no rotor held at ``omega_max``, counted
    as the rule does (any rotor), for more than 1.7 s on end. Measured 1.38-1.45 s;
    without the mode's vertical priority and climb-back reserve 1.40-2.27 s (seed 6
    of motor 3 tripped the rule, seeds 7, 8 of motor 4 1.93 s). The 40-run tables:
    ``bench/motor_loss_table.py`` (docs/motor_loss.md#every-rotor-issue-21)."""
    from dataclasses import replace
    from aftdo_ros.core import loss
    sc = load_scenario('paper_a', seed=seed, duration=11.0, estimator='shared')
    sc = sc.with_overrides(faults=[replace(f, motor=motor) if f.kind == 'motor_failure'
                                   else f for f in sc.faults])
    res = simulate(sc, 'aftdo')
    m = res.metrics()
    assert m['fault_detected_motors'] == [motor]
    assert m['loss_of_control'] is False, m['loss_of_control_events']
    assert m['max_altitude_loss_m'] < 0.4
    sat = loss.saturated(res.motor_cmd, (sc.params.omega_min, sc.params.omega_max),
                         loss.off_mask(res.t, res.mode_events),
                         loss.mode_mask(res.t, res.mode_events))
    longest = loss.longest_run_s(res.t, sat)
    print(f'motor {motor} seed {seed}: altitude loss {m["max_altitude_loss_m"]:.3f} m, '
          f'longest saturation (any rotor) {longest:.3f} s')
    assert longest < 1.7
