"""Controllers: surface continuity, closed-form double-integrator results, geometry."""
import math

import numpy as np
import pytest

from aftdo_ros.core import rotation
from aftdo_ros.core.controllers import AttitudeController, PositionController
from aftdo_ros.core.rotation import euler_rates, euler_to_quat4, quat_to_euler3
from aftdo_ros.core.controllers.laws import FAM_CODE, G, channel_law, gain_array
from aftdo_ros.core.controllers.surfaces import beta, dbeta, linear_poles
from aftdo_ros.core.errors import ConfigError
from aftdo_ros.core.plant.params import load_preset
from aftdo_ros.core.plant.rotors import wrench_from_speeds


@pytest.mark.parametrize('a,eps', [(0.5, 0.05), (0.7, 0.02), (0.9, 0.2)])
def test_surface_c1_at_eps(a, eps):
    """beta and beta' are continuous at |e| = eps; beta' is the derivative of beta;
    beta(e) = sig(e)^a outside and beta'(0) = r1 is finite."""
    h = 1e-9
    for sgn in (1.0, -1.0):
        e0 = sgn * eps
        assert beta(e0 - h, a, eps) == pytest.approx(beta(e0 + h, a, eps), abs=1e-7)
        assert dbeta(e0 - h, a, eps) == pytest.approx(dbeta(e0 + h, a, eps), rel=1e-6)
    for e in np.linspace(-3 * eps, 3 * eps, 37):
        num = (beta(e + 1e-7, a, eps) - beta(e - 1e-7, a, eps)) / 2e-7
        assert dbeta(e, a, eps) == pytest.approx(num, rel=1e-5, abs=1e-6)
    assert beta(2 * eps, a, eps) == pytest.approx((2 * eps) ** a)
    assert beta(-2 * eps, a, eps) == pytest.approx(-(2 * eps) ** a)
    assert dbeta(0.0, a, eps) == pytest.approx((2 - a) * eps ** (a - 1))


def closed_loop(family, d, dhat, e0=1.0, T=8.0, h=1e-4, gains=None, every=10):
    """Double integrator y'' = u + d, u from channel_law at 1 / (every h) Hz (ZOH),
    plant integrated with step h. Returns t, e, s."""
    g = gain_array('position', family, gains)
    fam = FAM_CODE[family]
    eta = g[:, G['eta_min']].copy()
    integ = np.zeros(3)
    y = np.array([e0, 0.0, 0.0])
    v = np.zeros(3)
    u = np.zeros(3)
    n = int(T / h)
    ts, es, ss = np.zeros(n), np.zeros(n), np.zeros(n)
    gi = g[0]
    for k in range(n):
        if k % every == 0:
            channel_law(fam, h * every, y.copy(), v.copy(), np.zeros(3), np.full(3, dhat), g,
                        eta, integ, u)
        ts[k], es[k] = k * h, y[0]
        b = beta(y[0], gi[G['a']], gi[G['eps']])
        ss[k] = v[0] + gi[G['delta']] * y[0] + gi[G['sigma']] * b
        v = v + h * (u + d)
        y = y + h * v
    return ts, es, ss


def test_reaching_law_finite_time():
    """With perfect compensation and k = 0, s' = -eta sat(s/phi): |s| falls at rate
    eta and reaches the layer at t = (|s0| - phi) / eta (closed form)."""
    gains = {'k': 0.0, 'eta_min': 2.0, 'eta_max': 2.0, 'phi': 0.01, 'delta': 1.0,
             'sigma': 1.0, 'gamma_eta': 0.0}
    t, e, s = closed_loop('aftdo', d=0.5, dhat=0.5, gains=gains, T=3.0, h=1e-4, every=1)
    s0 = s[0]
    k = np.flatnonzero(np.abs(s) <= 0.01)[0]
    assert t[k] == pytest.approx((abs(s0) - 0.01) / 2.0, abs=5e-3)


def test_sliding_phase_time_bound():
    """On s = 0 (e' = -delta e - sigma sig(e)^a), |e| reaches eps no later than the
    finite-time bound 1/(delta (1-a)) ln((delta |e0|^(1-a) + sigma) / sigma)."""
    delta, sigma, a, eps = 1.0, 1.0, 0.7, 0.05
    e, h, t = 1.0, 1e-5, 0.0
    while abs(e) > eps:
        e += h * (-delta * e - sigma * math.copysign(abs(e) ** a, e))
        t += h
    bound = 1.0 / (delta * (1 - a)) * math.log((delta * 1.0 ** (1 - a) + sigma) / sigma)
    assert t <= bound
    # exact time to eps of e' = -delta e - sigma e^a (substitute w = e^(1-a)):
    # t = ln((delta e0^(1-a) + sigma) / (delta eps^(1-a) + sigma)) / (delta (1 - a))
    exact = math.log((delta + sigma) / (delta * eps ** (1 - a) + sigma)) / (delta * (1 - a))
    assert t == pytest.approx(exact, rel=1e-3)


def test_compensated_zero_steady_error():
    """AFTDO-FTC with d_hat = d: zero steady error."""
    t, e, s = closed_loop('aftdo', d=1.0, dhat=1.0, T=10.0, h=1e-3, every=4)
    assert abs(e[-1]) < 1e-6


def test_smc_uncompensated_steady_error_closed_form():
    """SMC without compensation, constant d, boundary layer: in the linear region
    s_ss = d / (k + eta/phi) and e_ss = s_ss / (delta + sigma r1)."""
    d = 0.05
    g = dict(k=5.0, delta=1.0, sigma=1.0, a=0.7, eps=0.05, phi=0.2, eta=0.1)
    t, e, s = closed_loop('smc', d=d, dhat=0.0, T=20.0, h=1e-3, every=4, gains=g)
    kp, de = linear_poles(g['delta'], g['k'], g['sigma'], g['a'], g['eps'], g['eta'], g['phi'])
    s_ss = d / kp
    # on |e| < eps: delta e + sigma (r1 e + r2 e^2) = s_ss (e > 0), a quadratic
    r1 = (2 - g['a']) * g['eps'] ** (g['a'] - 1)
    r2 = (g['a'] - 1) * g['eps'] ** (g['a'] - 2)
    A2, B2 = g['sigma'] * r2, g['delta'] + g['sigma'] * r1
    e_ss = (-B2 + math.sqrt(B2 * B2 + 4 * A2 * s_ss)) / (2 * A2)
    assert 0 < e_ss < g['eps']           # stays in the inner region
    assert e_ss == pytest.approx(s_ss / de, rel=0.02)   # ~ d / (k' delta_eff)
    assert e[-1] == pytest.approx(e_ss, rel=1e-4)


def test_adrc_and_pid_steady_state():
    """ADRC: e_ss = d / w_c^2 without the estimate, 0 with it. PID: integral action
    removes a constant disturbance."""
    wc = gain_array('position', 'adrc')[0, G['w_c']]
    t, e, _ = closed_loop('adrc', d=0.3, dhat=0.0, T=10.0, h=1e-3, every=4)
    assert e[-1] == pytest.approx(0.3 / wc ** 2, rel=1e-3)
    t, e, _ = closed_loop('adrc', d=0.3, dhat=0.3, T=10.0, h=1e-3, every=4)
    assert abs(e[-1]) < 1e-6
    t, e, _ = closed_loop('pid', d=0.3, dhat=0.0, T=40.0, h=1e-3, every=4)
    assert abs(e[-1]) < 1e-3


def test_common_bandwidth():
    """ADRC's w_c equals the AFTDO law's linear bandwidth and PID's defaults put a triple
    pole of s^3 + kv s^2 + kp s + ki at -w_c (the integral at the loop bandwidth)."""
    g = gain_array('attitude', 'aftdo', preset='realistic')[0]
    p1, p2 = linear_poles(g[G['delta']], g[G['k']], g[G['sigma']], g[G['a']], g[G['eps']],
                          g[G['eta_min']], g[G['phi']])
    wc = math.sqrt(p1 * p2)
    assert gain_array('attitude', 'adrc', preset='realistic')[0, G['w_c']] == pytest.approx(wc)
    pid = gain_array('attitude', 'pid', preset='realistic')[0]
    np.testing.assert_allclose([pid[G['kv']], pid[G['kp']], pid[G['ki']]],
                               np.poly([-wc, -wc, -wc])[1:], rtol=1e-12)
    assert pid[G['w_c']] == pytest.approx(wc)


def test_pid_disturbance_response_closed_form():
    """PID on y'' = u + d with a step d at t = 0 from rest: Y(s) = d / (s + w_c)^3, so
    y(t) = d t^2 exp(-w_c t) / 2 (peak 2 d e^-2 / w_c^2 at t = 2 / w_c); the sampled law
    (250 Hz) follows it within 3 % of the peak. With the integral term clamped to i_max
    the steady error is (d - i_max) / kp."""
    d = 0.3
    wc = gain_array('position', 'pid')[0, G['w_c']]
    t, e, _ = closed_loop('pid', d=d, dhat=0.0, e0=0.0, T=4.0, h=1e-3, every=4)
    ref = d * t * t * np.exp(-wc * t) / 2.0
    peak = 2.0 * d * math.exp(-2.0) / wc ** 2
    assert np.max(ref) == pytest.approx(peak, rel=1e-3)
    assert np.max(np.abs(e - ref)) < 0.03 * peak
    assert abs(e[-1]) < 0.02 * peak
    t, e, _ = closed_loop('pid', d=d, dhat=0.0, e0=0.0, T=20.0, h=1e-3, every=4,
                          gains={'i_max': 0.1})
    assert e[-1] == pytest.approx((d - 0.1) / (3 * wc * wc), rel=1e-3)


def test_gain_errors():
    with pytest.raises(ConfigError, match='gains.position.bogus'):
        gain_array('position', 'aftdo', {'bogus': 1.0}, where='gains.position')
    with pytest.raises(ConfigError, match='a'):
        gain_array('position', 'aftdo', {'a': 1.5})
    with pytest.raises(ConfigError, match='controller'):
        gain_array('position', 'lqr')


@pytest.mark.parametrize('family,key', [('pid', 'delta'), ('pid', 'eta'), ('adrc', 'k'),
                                        ('adrc', 'ki'), ('smc', 'gamma_eta'),
                                        ('smc', 'eta_robust'), ('smc_robust', 'eta'),
                                        ('aftdo', 'eta'), ('aftdo', 'w_c'), ('aftdo', 'w_o'),
                                        ('smc', 'w_o'), ('pid', 'w_o')])
def test_gain_a_family_ignores_is_refused(family, key):
    """A gain the family's law does not read is a ConfigError naming it (never ignored);
    every key of FAMILY_KEYS is accepted, and the former prefilter gains are unknown."""
    from aftdo_ros.core.controllers.laws import FAMILY_KEYS
    where = f'gains.{family}.position'
    with pytest.raises(ConfigError, match=rf'{where}\.{key}: the {family} law does not use'):
        gain_array('position', family, {key: 1.0}, where=where)
    for k in FAMILY_KEYS[family]:
        gain_array('position', family, {k: 0.5 if k == 'a' else 1.0})
    for k in ('pf_p', 'pf_v', 'pf_b'):
        with pytest.raises(ConfigError, match=f'{k}: unknown gain'):
            gain_array('attitude', family, {k: 0.0})


def test_geometry_kernels_match_rotation_module():
    rng = np.random.default_rng(0)
    for _ in range(50):
        eta = rng.uniform([-1.2, -1.2, -3], [1.2, 1.2, 3])
        q = np.empty(4)
        euler_to_quat4(eta[0], eta[1], eta[2], q)
        q_ref = rotation.euler_to_quat(eta)
        assert abs(np.dot(q, q_ref)) == pytest.approx(1.0, abs=1e-12)   # same rotation
        assert q[3] >= 0.0
        out = np.empty(3)
        quat_to_euler3(q, out)
        np.testing.assert_allclose(out, eta, atol=1e-10)
        w = rng.normal(size=3)
        euler_rates(eta, w, out)
        np.testing.assert_allclose(out, rotation.euler_rate_matrix_inv(eta) @ w, atol=1e-12)


def hover_y(p, yaw=0.0):
    y = np.zeros(13)
    y[:3] = p
    y[6:10] = rotation.euler_to_quat(np.array([0.0, 0.0, yaw]))
    return y


@pytest.mark.parametrize('family', ['aftdo', 'smc', 'adrc', 'pid'])
def test_position_hover_and_tilt_limit(family):
    params = load_preset('realistic')
    pc = PositionController(family, params, tilt_max_deg=30.0)
    ref = np.array([0.0, 0.0, 5.0])
    q, f = pc.update(0.02, hover_y(ref), ref, np.zeros(3), np.zeros(3), 0.0, None)
    np.testing.assert_allclose(q, [0, 0, 0, 1], atol=1e-12)
    assert f == pytest.approx(params.mass * params.gravity)
    # far to the -x of the reference: pitch forward (+theta), clamped at 30 deg
    q, f = pc.update(0.02, hover_y([-50.0, 0.0, 5.0]), ref, np.zeros(3), np.zeros(3), 0.0,
                     None)
    eta = rotation.quat_to_euler(q)
    assert eta[1] == pytest.approx(math.radians(30.0), abs=1e-9)
    assert abs(eta[0]) < 1e-12
    assert f == pytest.approx(params.mass * params.gravity / math.cos(math.radians(30.0)))
    # far to -y: roll about +x is negative for +y acceleration (y ~ -phi)
    pc = PositionController(family, params, tilt_max_deg=30.0)
    q, _ = pc.update(0.02, hover_y([0.0, -50.0, 5.0]), ref, np.zeros(3), np.zeros(3), 0.0,
                     None)
    assert rotation.quat_to_euler(q)[0] == pytest.approx(-math.radians(30.0), abs=1e-6)


def test_position_free_fall_floor():
    """A huge downward error never commands less than 0.2 g of vertical acceleration."""
    params = load_preset('realistic')
    pc = PositionController('pid', params)
    _, f = pc.update(0.02, hover_y([0.0, 0.0, 100.0]), np.array([0.0, 0.0, 5.0]), np.zeros(3),
                     np.zeros(3), 0.0, None)
    assert f == pytest.approx(0.2 * params.mass * params.gravity)


@pytest.mark.parametrize('family', ['aftdo', 'smc', 'adrc', 'pid'])
def test_attitude_hover_and_torque_sign(family):
    """Level hover -> hover speeds; a roll error -> negative roll torque (restoring),
    through P's allocation (wrench of the commanded speeds). The error (30 / -15 mrad)
    keeps every family's first command inside the rotor limits (PID's kp = 3 w_c^2
    clips the rotors at 0.1 rad on this preset), so the thrust is kept exactly."""
    params = load_preset('realistic')
    ac = AttitudeController(family, params)
    y = hover_y([0.0, 0.0, 5.0])
    W = params.mass * params.gravity
    cmd = ac.update(0.004, y, None, np.array([0.0, 0.0, 0.0, 1.0]), W)
    np.testing.assert_allclose(cmd, params.hover_speed, rtol=1e-9)
    y[6:10] = rotation.euler_to_quat(np.array([0.03, -0.015, 0.0]))
    cmd = ac.update(0.004, y, None, np.array([0.0, 0.0, 0.0, 1.0]), W)
    wrench = wrench_from_speeds(params, cmd)
    assert wrench[0] == pytest.approx(W, rel=1e-6)
    assert wrench[1] < 0.0 and wrench[2] > 0.0


def test_attitude_compensates_estimate():
    """d_hat on the roll channel shifts the roll torque by -Ix d_hat (level, at rest)."""
    params = load_preset('realistic')
    y = hover_y([0.0, 0.0, 5.0])
    W = params.mass * params.gravity
    qd = np.array([0.0, 0.0, 0.0, 1.0])
    a0 = AttitudeController('aftdo', params)
    a1 = AttitudeController('aftdo', params)
    c0 = a0.update(0.004, y, np.zeros(6), qd, W)
    c1 = a1.update(0.004, y, np.array([0, 0, 0, 2.0, 0, 0]), qd, W)
    dt = wrench_from_speeds(params, c1) - wrench_from_speeds(params, c0)
    assert dt[1] == pytest.approx(-params.inertia[0] * 2.0, rel=1e-6)


# --- ADRC's ESO states in the loops (laws.eso_states_step, docs/controllers.md#adrc) ----

def _z_run(y1, y2, acc, w_o, dt=0.004, angle=False):
    from aftdo_ros.core.controllers.laws import eso_states_step
    p = np.zeros(3)
    out = np.zeros((len(y1), 3))
    for k in range(len(y1)):
        eso_states_step(dt, y1[k], y2[k], acc[k], w_o, p, angle)
        out[k] = p
    return out


def test_eso_states_exact_on_model_and_pole_rule():
    """On a trajectory of the model (y'' = acc) with exact measurements z1, z2 equal the
    truth (no lag); an innovation is taken by the ESO's pole rule: k1 = 1 - q on z1 and
    k2 = 1 - q^2 on z2, q = exp(-w_o dt); angle innovations are wrapped."""
    dt, n, w = 0.004, 500, 20.0
    t = np.arange(n) * dt
    a, w0, e0 = 0.8, -0.1, 0.05
    out = _z_run(e0 + w0 * t + 0.5 * a * t * t, w0 + a * t, np.full(n, a), w)
    np.testing.assert_allclose(out[:, 0], e0 + w0 * t + 0.5 * a * t * t, atol=1e-12)
    np.testing.assert_allclose(out[:, 1], w0 + a * t, atol=1e-12)
    q = math.exp(-w * dt)
    out = _z_run([0.0, 1.0], [0.0, 2.0], [0.0, 0.0], w)
    assert out[1, 0] == pytest.approx(1.0 - q)
    assert out[1, 1] == pytest.approx(2.0 * (1.0 - q * q))
    out = _z_run([3.1, -3.1], [0.0, 0.0], [0.0, 0.0], w, angle=True)
    assert out[1, 0] == pytest.approx(math.remainder(3.1 + (1 - q) * (2 * math.pi - 6.2),
                                                     2 * math.pi))


def test_adrc_feeds_back_its_eso_states_others_the_input():
    """ADRC's loops run the law on their ESO states (initialised; quieter rotor commands
    and thrust than the same law on the input, w_o -> inf); every other family runs on
    the input itself: its ESO-state arrays stay zero."""
    params = load_preset('realistic')
    W = params.mass * params.gravity
    qd = np.array([0.0, 0.0, 0.0, 1.0])
    rng = np.random.default_rng(0)
    ys = []
    for _ in range(200):
        y = hover_y([0.0, 0.0, 5.0])
        y[0:3] += 5e-3 * rng.standard_normal(3)
        y[3:6] = 1e-2 * rng.standard_normal(3)
        y[6:10] = rotation.euler_to_quat(2e-3 * rng.standard_normal(3))
        y[10:13] = 3e-3 * rng.standard_normal(3)
        ys.append(y)

    def fly(fam, gains=None):
        ac = AttitudeController(fam, params, gains)
        pc = PositionController(fam, params, gains)
        cmd, thrust = [], []
        for y in ys:
            _, f = pc.update(0.02, y, [0, 0, 5.0], np.zeros(3), np.zeros(3), 0.0, np.zeros(3))
            cmd.append(ac.update(0.004, y, np.zeros(6), qd, W))
            thrust.append(f)
        return ac, pc, np.array(cmd), np.array(thrust)

    for fam in ('aftdo', 'smc', 'smc_robust', 'pid'):
        ac, pc, _, _ = fly(fam)
        assert not ac.pre[:, 0:3].any() and not pc.pf.any()
    ac, pc, cmd, thrust = fly('adrc')
    assert ac.pre[:, 2].all() and pc.pf[:, 2].all()
    _, _, cmd_r, thrust_r = fly('adrc', {'w_o': 1e9})
    assert np.std(cmd[20:], axis=0).max() < 0.7 * np.std(cmd_r[20:], axis=0).min()
    assert np.std(thrust[20:]) < 0.7 * np.std(thrust_r[20:])
