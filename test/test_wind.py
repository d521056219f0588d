"""Wind models: constant, 1-cosine gust, Dryden turbulence statistics and determinism."""
import math

import numpy as np
import pytest

from aftdo_ros.core.faults import FaultInjector, validate_spec
from aftdo_ros.core.faults.injector import fault_rng
from aftdo_ros.core.faults.wind import WindModel, dryden_defaults
from aftdo_ros.core.plant import load_preset


@pytest.fixture(scope='module')
def params():
    return load_preset('realistic')


def test_constant_wind_with_ramp_and_end(params):
    inj = FaultInjector(params, None, [{'kind': 'constant', 'velocity': [3.0, -1.0, 0.5],
                                        'start': 1.0, 'ramp': 2.0, 'end': 10.0}])
    np.testing.assert_array_equal(inj.wind(0.5), 0.0)
    np.testing.assert_allclose(inj.wind(2.0), [1.5, -0.5, 0.25])
    np.testing.assert_allclose(inj.wind(5.0), [3.0, -1.0, 0.5])
    np.testing.assert_array_equal(inj.wind(10.0), 0.0)


def test_gust_one_minus_cosine(params):
    inj = FaultInjector(params, None, [{'kind': 'gust', 'amplitude': [0.0, 4.0, -2.0],
                                        'start': 2.0, 'duration': 1.0},
                                       {'kind': 'constant', 'velocity': [1.0, 0.0, 0.0]}])
    for t in np.linspace(0.0, 4.0, 81):
        tau = t - 2.0
        g = 0.5 * (1 - math.cos(2 * math.pi * tau)) if 0.0 <= tau <= 1.0 else 0.0
        np.testing.assert_allclose(inj.wind(t), [1.0, 4.0 * g, -2.0 * g], atol=1e-12)
    np.testing.assert_allclose(inj.wind(2.5), [1.0, 4.0, -2.0])  # peak at mid-gust


def test_mil_f_8785c_low_altitude_defaults():
    """h = 50 ft: L_w = 50 ft, L_u = L_v = 50 / (0.177 + 0.000823 * 50)^1.2 ft; w20 = 10 m/s."""
    h = 50 * 0.3048
    L, sig = dryden_defaults(h, w20=10.0)
    k = 0.177 + 0.000823 * 50.0
    assert L[2] == pytest.approx(h)
    assert L[0] == pytest.approx(50.0 / k ** 1.2 * 0.3048) == L[1]
    assert sig[2] == pytest.approx(1.0)
    assert sig[0] == pytest.approx(1.0 / k ** 0.4) == sig[1]


def _dryden(seed=3, dt=0.1, **over):
    spec = dict(kind='dryden', airspeed=10.0, sigma=[1.5, 1.0, 0.5],
                scale_lengths=[20.0, 10.0, 5.0], dt=dt)
    spec.update(over)
    f = validate_spec(spec, 0)
    return WindModel(f, fault_rng(seed, 1, 0))


def _autocorr(x, lag):
    x = x - x.mean()
    return float(np.mean(x[:-lag] * x[lag:]) / np.mean(x * x))


def test_dryden_variance_and_correlation():
    """sigma^2 and R_u = exp(-tau/T_u), R_v,w = (1 - tau/(2T)) exp(-tau/T), T = L/V.

    20000 s at 0.1 s: the variance estimate has a relative std of about sqrt(2 T/T_total)
    (1.4 % for T_u = 2 s); tolerances are about 4 of those stds.
    """
    dt, n = 0.1, 200_000
    m = _dryden(dt=dt)
    x = m.turbulence_series(n)
    # same values as querying step by step, or in one jump (independent of call pattern)
    m2, m3 = _dryden(dt=dt), _dryden(dt=dt)
    steps = np.array([m2.turbulence_uvw((k + 1) * dt) for k in range(200)])
    np.testing.assert_array_equal(steps, x[:200])
    np.testing.assert_array_equal(m3.turbulence_uvw(n * dt), x[-1])
    sig = np.array([1.5, 1.0, 0.5])
    T = np.array([2.0, 1.0, 0.5])
    np.testing.assert_allclose(x.std(axis=0), sig, rtol=0.04)
    assert np.all(np.abs(x.mean(axis=0)) < 4 * sig * np.sqrt(2 * T / (n * dt)))
    for lag_s in (0.5, 1.0, 2.0):
        lag = int(round(lag_s / dt))
        assert _autocorr(x[:, 0], lag) == pytest.approx(math.exp(-lag_s / T[0]), abs=0.03)
        for ax in (1, 2):
            r = (1 - lag_s / (2 * T[ax])) * math.exp(-lag_s / T[ax])
            assert _autocorr(x[:, ax], lag) == pytest.approx(r, abs=0.03)
    # integral correlation time of u is T_u (sum of the autocorrelation up to 5 T_u)
    tint = sum(_autocorr(x[:, 0], k) for k in range(1, int(10.0 / dt))) * dt + 0.5 * dt
    assert tint == pytest.approx(T[0], rel=0.15)
    # the three axes are uncorrelated
    c = np.corrcoef(x.T)
    assert abs(c[0, 1]) < 0.05 and abs(c[0, 2]) < 0.05 and abs(c[1, 2]) < 0.05


def test_dryden_exact_discretization_one_step_correlation():
    """At any sample time, the one-step correlation of u is exp(-dt/T_u) (exact ZOH)."""
    for dt in (0.02, 0.5):
        m = _dryden(dt=dt, seed=8)
        n = 40_000
        u = m.turbulence_series(n)[:, 0]
        assert _autocorr(u, 1) == pytest.approx(math.exp(-dt / 2.0), abs=0.02)
        assert u.std() == pytest.approx(1.5, rel=0.12 if dt == 0.02 else 0.05)


def test_dryden_world_frame_heading_and_mean(params):
    spec = {'kind': 'dryden', 'airspeed': 8.0, 'sigma': [1.0, 0.0, 0.0],
            'scale_lengths': [10.0, 10.0, 10.0], 'mean': [0.0, 4.0, 0.0]}
    inj = FaultInjector(params, None, [spec], seed=1, dt_control=0.01)
    w = np.array([inj.wind(k * 0.01) for k in range(2000)])
    np.testing.assert_allclose(w[:, 0], 0.0, atol=1e-12)  # heading from the mean: +y
    np.testing.assert_allclose(w[:, 2], 0.0, atol=1e-12)
    assert abs(w[:, 1].mean() - 4.0) < 1.0 and w[:, 1].std() > 0.3


def test_dryden_seeded_determinism(params):
    spec = [{'kind': 'dryden', 'airspeed': 5.0, 'w20': 6.0, 'altitude': 10.0}]

    def run(seed, step):
        inj = FaultInjector(params, None, spec, seed=seed, dt_control=0.004)
        return np.array([inj.wind(t) for t in np.arange(0.0, 4.0, step)])

    a, b, c = run(1, 0.004), run(1, 0.004), run(2, 0.004)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    # sampling only every 5th tick gives the same values there
    np.testing.assert_array_equal(run(1, 0.02), a[::5])
    own = [dict(spec[0], seed=42)]
    x = FaultInjector(params, None, own, seed=1).wind(1.0)
    y = FaultInjector(params, None, own, seed=2).wind(1.0)
    np.testing.assert_array_equal(x, y)
