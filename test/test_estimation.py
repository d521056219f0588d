"""The shared state estimator (core.estimation) against closed-form answers and its
consistency (NEES) on a recorded no-fault paper_b flight."""
from pathlib import Path
import re
import subprocess
import sys

import numpy as np
import pytest
import yaml
from scipy.linalg import solve_discrete_are
from scipy.stats import chi2

from aftdo_ros.core.estimation import COV_INDEX, DEFAULTS, StateEstimator
from aftdo_ros.core.estimation.translation import axis_model, kf_axis_step, steady_state_gain
from aftdo_ros.core.paths import config_dir
from aftdo_ros.core.plant.params import load_preset
from aftdo_ros.core.rotation import quat_multiply
from aftdo_ros.core.scenario import scenario_from_dict
from aftdo_ros.core.simulator import simulate

T = 0.004
SP, SV = 0.005, 0.010


def test_constant_velocity_gain_equals_the_dare():
    """With no bias walk and no initial bias uncertainty the axis filter is the
    constant-velocity Kalman filter: its converged posterior covariance and gain equal
    those of scipy's discrete algebraic Riccati solution (gain K = P+ H' R^-1)."""
    sa = 0.5
    F, B, Q = axis_model(T, sa, 0.0)
    s, P = np.zeros(3), np.diag([SP ** 2, SV ** 2, 0.0])
    for _ in range(4000):
        kf_axis_step(s, P, 0.0, 0.0, 0.0, F, B, Q, SP ** 2, SV ** 2)
    F2, Q2, H, R = F[:2, :2], Q[:2, :2], np.eye(2), np.diag([SP ** 2, SV ** 2])
    Pprior = solve_discrete_are(F2.T, H.T, Q2, R)
    K = Pprior @ H.T @ np.linalg.inv(H @ Pprior @ H.T + R)
    Ppost = (np.eye(2) - K @ H) @ Pprior
    np.testing.assert_allclose(P[:2, :2], Ppost, rtol=1e-6)
    np.testing.assert_allclose(P[:2, :2] @ np.linalg.inv(R), K, rtol=1e-6)
    assert P[2, 2] == 0.0
    # the helper gives the same gain for the full model
    K3, _P3 = steady_state_gain(F, Q + np.diag([0, 0, 1e-12]), np.eye(3)[:2], R)
    np.testing.assert_allclose(K3[:2], K, rtol=1e-3)


def test_acceleration_bias_step_is_tracked():
    """Truth: a constant 0.4 m/s^2 acceleration the model does not know, from rest;
    noisy p, v measurements. The bias state converges to 0.4 (within 3 sigma of its
    own covariance, and 0.02 m/s^2) and the velocity estimate is unbiased."""
    rng = np.random.default_rng(3)
    F, B, Q = axis_model(T, DEFAULTS['sigma_accel'], DEFAULTS['sigma_accel_bias'])
    s, P = np.zeros(3), np.diag([SP ** 2, SV ** 2, 4.0])
    x = np.zeros(3)
    ve = []
    for k in range(20000):                                # 80 s
        x = F @ x + B * 0.4
        kf_axis_step(s, P, 0.0, x[0] + SP * rng.standard_normal(),
                     x[1] + SV * rng.standard_normal(), F, B, Q, SP ** 2, SV ** 2)
        if k > 15000:
            ve.append(x[1] - s[1])
    assert abs(s[2] - 0.4) < max(3 * np.sqrt(P[2, 2]), 1e-3) and abs(s[2] - 0.4) < 0.02
    assert abs(np.mean(ve)) < 1e-3 and np.std(ve) < SV


def _hover_measurements(n, rng, bias=(0.0, 0.0, 0.0)):
    p = np.array([1.0, -2.0, 5.0])
    y = np.zeros((n, 13))
    y[:, 0:3] = p + SP * rng.standard_normal((n, 3))
    y[:, 3:6] = SV * rng.standard_normal((n, 3))
    for k in range(n):
        h = 0.5 * 0.002 * rng.standard_normal(3)
        q = np.array([h[0], h[1], h[2], 1.0])
        y[k, 6:10] = q / np.linalg.norm(q)
    y[:, 10:13] = np.asarray(bias) + 0.003 * rng.standard_normal((n, 3))
    return p, y


def test_stationary_vehicle_converges_and_finds_a_gyro_bias():
    """A vehicle at rest, level, at the nominal hover command (nominal thrust = weight):
    position, velocity and attitude converge to the truth within 3 sigma, the
    acceleration bias stays ~0, and a constant 0.01 rad/s roll-gyro bias is found."""
    nominal = load_preset('realistic')
    est = StateEstimator(nominal, T)
    rng = np.random.default_rng(7)
    p, y = _hover_measurements(5000, rng, bias=(0.01, 0.0, 0.0))
    u = np.full(4, nominal.hover_speed)
    for k in range(y.shape[0]):
        est.step(y[k], u, k * T)
    C = est.covariance()
    sd = np.sqrt(np.diag(C))
    assert np.all(np.abs(est.position - p) < 3 * sd[COV_INDEX['position']])
    assert np.all(np.abs(est.velocity) < 3 * sd[COV_INDEX['velocity']])
    assert np.all(np.abs(est.accel_bias) < 0.05)
    q = est.attitude
    assert 2 * np.linalg.norm(q[:3]) < 1e-3        # within 1 mrad of level (raw: 2 mrad)
    np.testing.assert_allclose(est.gyro_bias, [0.01, 0.0, 0.0], atol=1e-3)
    assert np.all(np.abs(est.body_rates) < 0.012)
    np.testing.assert_allclose(C, C.T, atol=1e-15)
    assert np.all(np.linalg.eigvalsh(C) > 0)
    # a second call at the same time changes nothing
    before = est.state.out.copy()
    est.step(y[0] + 1.0, u, (y.shape[0] - 1) * T)
    np.testing.assert_array_equal(est.state.out, before)
    assert est.measurement().shape == (13,)


def test_noise_spec_sets_r():
    """R comes from the scenario's noise spec (scaled); zero sigmas keep the default."""
    nominal = load_preset('realistic')
    est = StateEstimator(nominal, T, noise={'position': 0.005, 'velocity': 0.01,
                                            'attitude': 0.0, 'body_rate': 0.003, 'scale': 2.0})
    assert est.params['sigma_position'] == pytest.approx(0.01)
    assert est.params['sigma_velocity'] == pytest.approx(0.02)
    assert est.params['sigma_attitude'] == DEFAULTS['sigma_attitude']
    with pytest.raises(ValueError):
        StateEstimator(nominal, T, params={'sigma_nope': 1.0})


def no_fault_flight(controller='aftdo', seed=1, duration=20.0):
    """A recorded paper_b flight without its faults (default noise and mismatch)."""
    data = yaml.safe_load((config_dir() / 'scenarios' / 'paper_b.yaml').read_text())
    data.pop('faults')
    sc = scenario_from_dict(data, name='paper_b_no_fault', seed=seed, duration=duration)
    return sc, simulate(sc, controller)


def replay_nees(sc, run, t0=2.0):
    """Replay ``run``'s measurements and commands through the estimator; NEES per tick
    of ``[p, v]`` (6 dof) and of the attitude (3 dof) after ``t0``."""
    est = StateEstimator(sc.nominal_params, sc.control_dt, noise=sc.describe_noise()['sigma'])
    cmd_prev = np.full(4, sc.params.hover_speed)
    it = list(range(6))
    ia = list(range(9, 12))
    nt, na = [], []
    for k in range(run.n):
        est.step(run.y[k], cmd_prev, run.t[k])
        cmd_prev = run.motor_cmd[k]
        if run.t[k] < t0:
            continue
        C = est.covariance()
        x = run.state[k]
        e = np.concatenate([x[0:3] - est.position, x[3:6] - est.velocity])
        nt.append(e @ np.linalg.solve(C[np.ix_(it, it)], e))
        qh = est.attitude
        qe = quat_multiply(np.array([-qh[0], -qh[1], -qh[2], qh[3]]), x[6:10])
        ea = 2.0 * np.sign(qe[3]) * qe[:3]
        na.append(ea @ np.linalg.solve(C[np.ix_(ia, ia)], ea))
    return np.array(nt), np.array(na)


@pytest.mark.parametrize('controller', ['aftdo', 'adrc'])
def test_nees_inside_its_95_percent_band_on_a_no_fault_flight(controller):
    """Consistency on a recorded no-fault paper_b flight (the quiet AFTDO-FTC and the
    noisy ADRC): at least 90 % of the ticks have their NEES inside the two-sided 95 %
    chi-square band of its degrees of freedom, at most 5 % above it, and the mean
    NEES is between 0.5 and 1.2 times the degrees of freedom."""
    sc, run = no_fault_flight(controller)
    assert not run.loss_of_control.get('lost')
    for nees, dof in zip(replay_nees(sc, run), (6, 3)):
        lo, hi = chi2.ppf(0.025, dof), chi2.ppf(0.975, dof)
        inside = np.mean((nees >= lo) & (nees <= hi))
        above = np.mean(nees > hi)
        assert inside >= 0.90, (dof, inside)
        assert above <= 0.05, (dof, above)
        assert 0.5 * dof <= np.mean(nees) <= 1.2 * dof, (dof, np.mean(nees))


def test_odometry_covariance_is_the_rotated_blocks_of_the_covariance():
    """The compiled Odometry covariances equal the blocks of ``covariance()`` rotated by
    the attitude's R (pose attitude ``R C_a R'``, twist velocity ``R' C_v R``) for
    random covariances and attitudes."""
    from aftdo_ros.core.rotation import quat_to_rot
    est = StateEstimator(load_preset('realistic'), T)
    rng = np.random.default_rng(5)
    p, v = COV_INDEX['position'], COV_INDEX['velocity']
    a, w = COV_INDEX['attitude'], COV_INDEX['body_rate']
    for _ in range(20):
        A = rng.standard_normal((3, 3, 3))
        est.state.Ps[:] = A @ A.transpose(0, 2, 1)
        B = rng.standard_normal((6, 6))
        est.state.Pa[:] = B @ B.T
        q = rng.standard_normal(4)
        est.state.q[:] = q / np.linalg.norm(q)
        C, R = est.covariance(), quat_to_rot(est.state.q)
        pose, twist = est.odometry_covariance()
        np.testing.assert_allclose(pose[:3, :3], C[p, p], rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(pose[3:, 3:], R @ C[a, a] @ R.T, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(twist[:3, :3], R.T @ C[v, v] @ R, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(twist[3:, 3:], C[w, w], rtol=1e-12, atol=1e-14)
        assert np.all(pose[:3, 3:] == 0.0) and np.all(pose[3:, :3] == 0.0)
        assert np.all(twist[:3, 3:] == 0.0) and np.all(twist[3:, :3] == 0.0)


def test_odometry_covariance_frames():
    """Odometry covariances: position and attitude blocks as the filter's (level vehicle);
    with a 90 deg yaw the body-frame velocity variances are the world y and x ones."""
    nominal = load_preset('realistic')
    est = StateEstimator(nominal, T, params={'sigma_accel': [0.2, 1.0, 0.5]})
    rng = np.random.default_rng(2)
    _p, y = _hover_measurements(400, rng)
    u = np.full(4, nominal.hover_speed)
    for k in range(y.shape[0]):
        est.step(y[k], u, k * T)
    C = est.covariance()
    pose, twist = est.odometry_covariance()
    np.testing.assert_allclose(pose[:3, :3], C[:3, :3])
    np.testing.assert_allclose(pose[3:, 3:], C[9:12, 9:12], rtol=1e-3, atol=1e-15)
    assert np.all(pose[:3, 3:] == 0.0) and np.all(twist[:3, 3:] == 0.0)
    np.testing.assert_allclose(twist[3:, 3:], C[12:15, 12:15])
    vx, vy = C[3, 3], C[4, 4]
    assert vy > 1.2 * vx                     # sigma_accel differs per axis
    np.testing.assert_allclose(np.diag(twist)[:2], [vx, vy], rtol=1e-3)
    yaw = np.array([0.0, 0.0, np.sin(np.pi / 4), np.cos(np.pi / 4)])
    est.state.q[:] = yaw
    _pose, twist = est.odometry_covariance()
    np.testing.assert_allclose(np.diag(twist)[:2], [vy, vx], rtol=1e-9)


def test_compiled_loop_equals_the_python_calls():
    """The record and its step work inside a compiled loop (as a compiled closed loop
    calls them) and give the Python-driven estimator's outputs bit for bit."""
    from numba import njit
    from aftdo_ros.core.estimation import estimator_step

    @njit(cache=False)
    def loop(st, Y, U, dt, out):
        for k in range(Y.shape[0]):
            o = estimator_step(st, Y[k], U[k], k * dt)
            for j in range(o.size):
                out[k, j] = o[j]

    nominal = load_preset('realistic')
    rng = np.random.default_rng(11)
    _p, Y = _hover_measurements(300, rng, bias=(0.0, 0.02, 0.0))
    U = nominal.hover_speed + rng.normal(0.0, 5.0, size=(300, 4))
    a, b = StateEstimator(nominal, T), StateEstimator(nominal, T)
    out = np.zeros((300, 19))
    loop(a.state, Y, U, T, out)
    ref = np.array([b.step(Y[k], U[k], k * T) for k in range(300)])
    np.testing.assert_array_equal(out, ref)


def rocking_flight(freeze=None, sigma_w=0.003, n=1000, seed=4, params=None):
    """A synthetic pitch rocking ``q(t) = 0.5 sin(3 t)`` rad/s (level start, roll and yaw
    at rest) measured with the benchmark's noise (attitude 2 mrad, gyro ``sigma_w``);
    ``freeze`` a ``(t0, t1)`` s window where the pitch gyro holds its last sample.
    Returns the times, the true rates and the estimator's ``w_hat`` per tick."""
    rng = np.random.default_rng(seed)
    nominal = load_preset('realistic')
    est = StateEstimator(nominal, T, params=params,
                         noise={'position': 0.005, 'velocity': 0.01, 'attitude': 0.002,
                                'body_rate': sigma_w})
    u = np.full(4, nominal.hover_speed)
    y = np.zeros(13)
    y[2] = 5.0
    theta, w_out, w_true, ts = 0.0, [], [], []
    held = None
    for k in range(n):
        t = k * T
        wq = 0.5 * np.sin(3.0 * t)
        theta = 0.5 / 3.0 * (1.0 - np.cos(3.0 * t))
        qt = np.array([0.0, np.sin(theta / 2), 0.0, np.cos(theta / 2)])
        dn = 0.002 * rng.standard_normal(3)
        qn = np.array([*(0.5 * dn), 1.0])
        qm = quat_multiply(qt, qn / np.linalg.norm(qn))
        y[6:10] = qm
        y[10:13] = np.array([0.0, wq, 0.0]) + sigma_w * rng.standard_normal(3)
        if freeze and freeze[0] <= t < freeze[1]:
            held = y[11] if held is None else held
            y[11] = held
        est.step(y, u, t)
        ts.append(t)
        w_true.append(wq)
        w_out.append(est.body_rates)
    return est, np.array(ts), np.array(w_true), np.array(w_out)


def test_a_frozen_gyro_axis_falls_back_to_the_attitude_rate():
    """A pitch gyro frozen for 0.5 s while the vehicle rocks at 0.5 rad/s: from the third
    identical sample on, the pitch ``w_hat`` follows the true rate (RMS error below
    0.06 rad/s, peak below 0.2; without the fallback over 0.3 rad/s off), the other
    axes keep their gyro, and the gyro bias is held on the frozen axis; after the
    freeze the gyro is used again."""
    t0, t1 = 0.8, 1.3
    est, t, wq, w = rocking_flight(freeze=(t0, t1), n=int(1.8 / T))
    stale = (t >= t0 + 3 * T) & (t < t1)
    err = w[stale, 1] - wq[stale]
    assert np.sqrt(np.mean(err ** 2)) < 0.06 and np.max(np.abs(err)) < 0.2
    assert np.max(np.abs(w[stale, 0])) < 0.02 and np.max(np.abs(w[stale, 2])) < 0.02
    after = t >= t1 + T
    assert np.max(np.abs(w[after, 1] - wq[after])) < 0.02
    assert abs(est.gyro_bias[1]) < 0.01
    # without the fallback the frozen sample is the pitch rate
    _e, _t, _wq, w_off = rocking_flight(freeze=(t0, t1), n=int(1.8 / T),
                                        params={'stale_gyro_samples': 0})
    assert np.max(np.abs(w_off[stale, 1] - wq[stale])) > 0.3


def test_the_stale_gyro_detector_is_off_with_a_noiseless_gyro():
    """With zero gyro noise repeated samples are legitimate: nothing is flagged stale and
    ``w_hat`` is the held gyro sample minus the bias."""
    est, t, wq, w = rocking_flight(freeze=(0.8, 1.3), sigma_w=0.0, n=int(1.2 / T))
    assert est.state.par[14] == 0.0
    assert np.all(est.state.g_cnt == 0.0)
    held = wq[np.argmax(t >= 0.8)]
    assert w[-1, 1] == pytest.approx(held - est.gyro_bias[1], abs=1e-12)


def test_a_noisy_live_gyro_never_trips_the_detector():
    """Over a whole paper_b flight (faults included) the noisy gyro never repeats a
    sample: the detector's counters stay at zero on every tick."""
    sc = scenario_from_dict(yaml.safe_load(
        (config_dir() / 'scenarios' / 'paper_b.yaml').read_text()), name='paper_b')
    run = simulate(sc, 'aftdo')
    est = StateEstimator(sc.nominal_params, sc.control_dt, noise=sc.noise)
    assert est.state.par[14] > 0.0
    cmd_prev = np.full(4, sc.params.hover_speed)
    worst = 0.0
    for k in range(run.n):
        est.step(run.y[k], cmd_prev, run.t[k])
        cmd_prev = run.motor_cmd[k]
        worst = max(worst, float(np.max(est.state.g_cnt)))
    assert worst == 0.0


@pytest.mark.parametrize('channel', ['p', 'q'])
def test_a_frozen_gyro_keeps_control_with_the_shared_estimator(channel):
    """paper_b with its gyro bias replaced by a 0.5 s freeze of one gyro axis at the
    LOE (8.5-9.0 s): AFTDO-FTC on the shared estimator keeps control (it loses it with
    the frozen rate in ``w_hat``: tilt > 90 deg at about 9 s)."""
    data = yaml.safe_load((config_dir() / 'scenarios' / 'paper_b.yaml').read_text())
    data['faults'] = [f for f in data['faults'] if f['kind'] == 'loe']
    data['faults'].append({'kind': 'sensor_freeze', 'channel': channel, 'start': 8.5,
                           'end': 9.0})
    data['estimator'] = 'shared'
    sc = scenario_from_dict(data, name='freeze', duration=11.0)
    run = simulate(sc, 'aftdo')
    assert not run.loss_of_control.get('lost')
    assert np.max(np.abs(run.state[:, 2] - 5.0)) < 0.5


def test_covariance_benchmark_prints_both_figures_and_their_ratio():
    """bench/covariance_ab.py times both formulas in one run and prints the ratio."""
    script = Path(__file__).resolve().parents[1] / 'bench' / 'covariance_ab.py'
    out = subprocess.run([sys.executable, str(script), '--rounds', '1', '--calls', '20'],
                         capture_output=True, text=True, timeout=300, check=True).stdout
    m = re.search(r'numpy ([\d.]+), compiled ([\d.]+), ratio ([\d.]+)', out)
    assert m, out
    numpy_us, compiled_us, ratio = map(float, m.groups())
    assert numpy_us > 0 and compiled_us > 0
    assert ratio == pytest.approx(numpy_us / compiled_us, rel=0.05)
