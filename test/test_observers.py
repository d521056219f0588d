"""Disturbance observers: closed-form and independently simulated checks."""
import numpy as np
import pytest

from aftdo_ros.core.errors import ConfigError
from aftdo_ros.core.observers import AFTDO, ESO, NDO, make_observer
from aftdo_ros.core.plant.lumped import disturbance_kernel, nominal_kernel
from aftdo_ros.core.plant import quadrotor as Q
from aftdo_ros.core.plant.params import load_preset

DT = 0.004


def double_integrator(d_of_t, n, dt=DT, u_of_t=None, noise=0.0, seed=0, sub=20):
    """Exact samples of x1' = x2, x2' = u + d(t) (fine Euler sub-steps), u, d known.

    Returns (x1 (n,), x2 (n,), a_nom (n,), d (n,)) where a_nom[k] is the
    input held over [t_{k-1}, t_k] and d[k] the disturbance at t_k.
    """
    rng = np.random.default_rng(seed)
    x1 = x2 = 0.0
    X1, X2, A, D = (np.zeros(n) for _ in range(4))
    u_prev = 0.0
    for k in range(n):
        t = k * dt
        X1[k] = x1 + noise * rng.standard_normal() * 0.0
        X2[k] = x2 + noise * rng.standard_normal()
        A[k] = u_prev
        D[k] = d_of_t(t)
        u = 0.0 if u_of_t is None else u_of_t(t)
        h = dt / sub
        for j in range(sub):
            tj = t + j * h
            x1 += h * x2
            x2 += h * (u + d_of_t(tj))
        u_prev = u
    return X1, X2, A, D


def run_obs(obs, X1, X2, A, ch=2):
    out = np.zeros(len(X2))
    for k in range(len(X2)):
        x1 = np.zeros(6)
        x2 = np.zeros(6)
        a = np.zeros(6)
        x1[ch], x2[ch], a[ch] = X1[k], X2[k], A[k]
        out[k] = obs.update(DT, x1, x2, a)[ch]
    return out


def settle_time(est, d, band, dt=DT):
    """First time after which |est - d| <= band for the rest of the record."""
    bad = np.flatnonzero(np.abs(est - d) > band)
    if bad.size == 0:
        return 0.0
    if bad[-1] == len(est) - 1:
        return np.inf
    return (bad[-1] + 1) * dt


def test_aftdo_finite_time_constant_disturbance():
    """Constant d = 2 m/s^2 on a double integrator with a known sinusoidal input:
    the fixed-gain super-twisting observer converges (z ramps at k2 = 1.1 L, so
    the 1 % band is reached after about |d| / k2) and then is exact to round-off,
    without the k2 dt chattering of a naively sampled sign."""
    d0 = 2.0
    L = 50.0
    X1, X2, A, D = double_integrator(lambda t: d0, 1000, u_of_t=lambda t: np.sin(3 * t))
    obs = AFTDO(L0=L, L_min=L, L_max=L, gamma=0.0, mu=0.0, kappa=0.0)
    est = run_obs(obs, X1, X2, A)
    t_ramp = d0 / (1.1 * L)
    assert settle_time(est, D, 0.02) < 2.0 * t_ramp
    assert settle_time(est, D, 1e-6) < 4.0 * t_ramp
    assert np.max(np.abs(est[-250:] - d0)) < 1e-9


# Tuning for velocity noise of 1 mm/s: dead zone 5 sigma, fast adaptation and leakage.
NOISY = dict(L0=5.0, L_min=5.0, L_max=200.0, gamma=3e5, mu=0.005, kappa=20.0)


@pytest.mark.parametrize('seed', [3, 7])
def test_aftdo_adaptive_beats_ndo_with_same_noise(seed):
    """Step of 2 m/s^2 at 1 s, velocity noise 1 mm/s on the same samples for both.
    (a) The NDO gain chosen so that its steady estimate noise equals the AFTDO's
    reaches the 5 % band (0.1 m/s^2) later than the AFTDO. (b) The fastest NDO of
    a gain grid is noisier than the AFTDO."""
    step = 2.0
    n = 1000
    X1, X2, A, D = double_integrator(lambda t: step if t >= 1.0 else 0.0, n, noise=0.001,
                                     seed=seed)
    e_a = run_obs(AFTDO(**NOISY), X1, X2, A)
    std_a = np.std(e_a[-250:] - step)
    lo, hi = 1e-3, 1.0
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        e_n = run_obs(NDO(l=mid), X1, X2, A)
        if np.std(e_n[-250:] - step) > std_a:
            hi = mid
        else:
            lo = mid
    e_n = run_obs(NDO(l=lo), X1, X2, A)
    std_n = np.std(e_n[-250:] - step)
    assert std_n == pytest.approx(std_a, rel=0.1)
    t_a = settle_time(e_a, D, 0.05 * step) - 1.0
    t_n = settle_time(e_n, D, 0.05 * step) - 1.0
    assert 0.0 < t_a < t_n
    grid = []
    for l in np.linspace(0.02, 1.0, 25):  # noqa: E741
        e = run_obs(NDO(l=l), X1, X2, A)
        grid.append((settle_time(e, D, 0.05 * step), np.std(e[-250:] - step)))
    fastest = min(grid)
    assert fastest[1] > std_a


def test_aftdo_gain_bounded_long_noisy_run():
    """60 s of noisy measurements with slowly varying disturbance: L stays inside
    [L_min, L_max], returns to L_min, and does not wind up over time."""
    n = 15000
    X1, X2, A, D = double_integrator(lambda t: 1.0 + 0.5 * np.sin(0.5 * t), n, noise=0.0015,
                                     seed=7, sub=4)
    obs = AFTDO(**NOISY)
    L = np.zeros(n)
    est = np.zeros(n)
    for k in range(n):
        x2 = np.zeros(6)
        a = np.zeros(6)
        x2[2], a[2] = X2[k], A[k]
        est[k] = obs.update(DT, np.zeros(6), x2, a)[2]
        L[k] = obs.gain[2]
    assert np.all(L >= 5.0) and np.all(L <= 200.0)
    first, last = L[2500:5000].mean(), L[-2500:].mean()
    assert last < 2.0 * 5.0
    assert last < 1.5 * first + 1e-9
    assert np.sqrt(np.mean((est[2500:] - D[2500:]) ** 2)) < 0.1


def test_ndo_geometric_error_decay():
    """Constant d: the NDO error obeys e(k) = (1 - l) e(k-1) exactly."""
    d0, l = 1.5, 0.3  # noqa: E741
    X1, X2, A, D = double_integrator(lambda t: d0, 40, sub=1)
    est = run_obs(NDO(l=l), X1, X2, A)
    err = est[1:] - d0
    np.testing.assert_allclose(err[1:], (1 - l) * err[:-1], rtol=1e-9, atol=1e-12)
    with pytest.raises(ConfigError, match='l'):
        NDO(l=2.0)


def test_eso_poles_and_steady_state():
    """Discrete ESO error dynamics (corrected on x1 and x2) have the triple eigenvalue
    exp(-w_o dt), with the gains k1 = 1 - p, k2 = 1 - p^2, k3 = (1 - p)^2 / dt;
    z3 -> a constant d on a ramping trajectory."""
    from aftdo_ros.core.observers.eso import gains
    w = 20.0
    eso = ESO(w_o=w)
    eso.reset(np.zeros(6), np.zeros(6))
    eso.update(DT, np.zeros(6), np.zeros(6), np.zeros(6))
    p = np.exp(-w * DT)
    np.testing.assert_allclose(np.poly(eso.Ad[0]), np.poly(np.full(3, p)), atol=1e-9)
    np.testing.assert_allclose(gains(w, DT), [1 - p, 1 - p * p, (1 - p) ** 2 / DT])
    X1, X2, A, D = double_integrator(lambda t: 0.7, 750, u_of_t=lambda t: 0.3)
    est = run_obs(ESO(w_o=w), X1, X2, A)
    assert abs(est[-1] - 0.7) < 1e-6


def test_eso_uses_the_measured_velocity():
    """x1 fixed at 0 and white noise on x2 only: d_hat = z3 follows the velocity
    innovation, with the stationary standard deviation of the [z2, z3] block (discrete
    Lyapunov equation); an ESO that ignored x2 would give d_hat = 0. z1 does not feed
    z2, z3 (block-triangular error dynamics)."""
    from scipy.linalg import solve_discrete_lyapunov
    from aftdo_ros.core.observers.eso import gains
    w, sig, n = 15.0, 0.01, 100_000
    _, k2, k3 = gains(w, DT)
    # error e = z - x on [z2, z3]: e+ = (I - K C) Phi e + K v
    Phi2 = np.array([[1.0, DT], [0.0, 1.0]])
    IKC = np.array([[1 - k2, 0.0], [-k3, 1.0]])
    A2 = IKC @ Phi2
    B2 = np.array([k2, k3])
    P = solve_discrete_lyapunov(A2, sig * sig * np.outer(B2, B2))
    rng = np.random.default_rng(4)
    est = run_obs(ESO(w_o=w), np.zeros(n), sig * rng.standard_normal(n), np.zeros(n))
    assert np.std(est[1000:]) == pytest.approx(np.sqrt(P[1, 1]), rel=0.05)
    assert np.std(est[1000:]) > 0.01
    # a position offset moves z1 only: d_hat stays exactly 0
    obs = ESO(w_o=w)
    est = run_obs(obs, np.r_[0.0, np.full(199, 0.5)], np.zeros(200), np.zeros(200))
    assert not est.any() and obs.z[2, 0] == pytest.approx(0.5, abs=1e-4)


def test_make_observer_and_errors():
    assert make_observer('none') is None
    assert isinstance(make_observer('aftdo', {'mu': 0.02}), AFTDO)
    with pytest.raises(ConfigError, match='observer'):
        make_observer('kalman')
    with pytest.raises(ConfigError, match='bogus'):
        make_observer('eso', {'bogus': 1.0})
    with pytest.raises(ConfigError, match='L_min'):
        AFTDO(L_min=10.0, L_max=5.0)


@pytest.mark.parametrize('preset', ['realistic', 'paper'])
def test_model_kernels_match_numpy_reference(preset):
    """numba nominal model and lumped disturbance equal P's numpy reference."""
    p = load_preset(preset)
    P = Q.pack_params(p)
    rng = np.random.default_rng(1)
    for _ in range(20):
        x = Q.hover_state(p)
        x[3:6] = rng.normal(size=3)
        q = rng.normal(size=4)
        x[6:10] = q / np.linalg.norm(q)
        x[10:13] = rng.normal(size=3)
        x[13:17] = p.hover_speed + 50 * rng.normal(size=4)
        u = p.hover_speed + 50 * rng.normal(size=4)
        wind = rng.normal(size=3)
        out = np.empty(6)
        nominal_kernel(x, u, P, out)
        np.testing.assert_allclose(out, Q.nominal_accel(p, x, u), rtol=1e-10, atol=1e-10)
        disturbance_kernel(x, u, wind, P, out)
        np.testing.assert_allclose(out, Q.disturbance(p, x, u, wind), rtol=1e-10, atol=1e-10)


def test_scenario_mu_gives_the_documented_e_bl():
    """Defaults are applied once, in the observer: a scenario that sets only the AFTDO's
    ``mu`` gets ``e_bl = mu / 4`` (AFTDO docstring), not the default ``e_bl``; the
    scenario's own ``e_bl`` wins; the ESO/NDO keep their defaults' rules."""
    import yaml
    from aftdo_ros.core import paths
    from aftdo_ros.core.pipeline import ObserverStage
    from aftdo_ros.core.scenario import scenario_from_dict

    def scenario(observers):
        data = yaml.safe_load(paths.resolve('scenarios', 'paper_b').read_text())
        data.update(duration=1.0, observers=observers)
        return scenario_from_dict(data, source='paper_b')

    mu = [0.08, 0.08, 0.08, 0.04, 0.04, 0.04]
    stage = ObserverStage(scenario({'aftdo': {'mu': mu}}), 'aftdo')
    np.testing.assert_array_equal(stage.observer.e_bl, np.array(mu) / 4.0)
    np.testing.assert_array_equal(stage.record.aftdo.e_bl, np.array(mu) / 4.0)
    stage = ObserverStage(scenario({'aftdo': {'mu': mu, 'e_bl': 0.005}}), 'aftdo')
    np.testing.assert_array_equal(stage.observer.e_bl, np.full(6, 0.005))
    stage = ObserverStage(scenario({}), 'aftdo')
    np.testing.assert_array_equal(stage.observer.e_bl, np.array(AFTDO.DEFAULTS['e_bl']))
    ndo = ObserverStage(scenario({'ndo': {'equal_bandwidth': False}}), 'ndo')
    np.testing.assert_array_equal(ndo.observer.l, np.full(6, NDO.DEFAULTS['l']))
