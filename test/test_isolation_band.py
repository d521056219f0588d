"""The onset rule's band: a lost rotor is isolated at the second tick of its fit's fall,
one tick before the fit passes the threshold (docs/motor_loss.md#isolation-of-a-complete-loss)."""
import math

import numpy as np
import pytest

from aftdo_ros.core.diagnosis.isolation import IsolationParams, LossIsolator, onset_band_step
from aftdo_ros.core.scenario import load_scenario
from aftdo_ros.core.simulator import simulate

DT = 0.004
OFF = IsolationParams(onset_early=0.0)


def _band(seq, free1=1):
    """``onset_band_step`` after motor 2's fits ``seq`` (the others 1.0), as the isolator
    tracks them (``onset`` 0.8, mean time constant 40 ms)."""
    from aftdo_ros.core.diagnosis.isolation import onset_track
    a = 1.0 - math.exp(-DT / 0.04)
    st = np.array([np.ones(4), np.zeros(4), np.zeros(4)])
    fits = np.ones(6)
    for f in seq:
        fits[1] = f
        onset_track(fits, st[0], st[1], st[2], 0.8, a)
    free = np.array([1, free1, 1, 1, 1, 1], dtype=np.int64)
    return onset_band_step(fits, free, st[1], st[2], 0.95, 0.45, 0.58)


def test_onset_band_takes_the_second_tick_of_a_fall_from_healthy():
    """Closed form: a fit that falls from a healthy mean below 0.8 and, at its second
    tick below, lies in [0.45, 0.58) is returned; a fit above the band or below it (a
    held sample catching up) at that tick, the first or the third tick of the fall, a
    fall from a lower mean and a rotor already isolated are not."""
    healthy = [1.0] * 30
    assert _band(healthy + [0.88, 0.65, 0.52]) == 1
    assert _band(healthy + [0.65, 0.46]) == 1
    assert _band(healthy + [0.65, 0.6]) == -1              # above the band
    assert _band(healthy + [0.65, 0.3]) == -1              # below: the onset rule's
    assert _band(healthy + [0.52]) == -1                   # one tick
    assert _band(healthy + [0.75, 0.65, 0.52]) == -1       # third tick
    assert _band([0.85] * 60 + [0.65, 0.52]) == -1         # not healthy
    assert _band(healthy + [0.65, 0.52], free1=0) == -1


def _ramp(fractions):
    """Hover ticks of paper_a's nominal vehicle whose measured pitch acceleration shows a
    motor 1 deficit of ``fractions`` of its hover thrust per tick (no plant, no truth):
    the isolator's fit of motor 1 is ``1 - fraction``."""
    params = load_scenario('paper_a').nominal_params
    u = np.full(4, float(params.hover_speed))
    iso = LossIsolator(params, DT)
    acc = iso.B[1:, 0] * -(float(params.k_f) * u[0] ** 2) / np.asarray(params.inertia)
    x2 = [np.zeros(6)]
    for f in fractions:
        x2.append(x2[-1] + np.r_[0.0, 0.0, 0.0, f * acc] * DT)
    return params, u, x2


def _first(cfg, fractions, lam4=None):
    """Time (s) of the first decision on the ramp, None without one."""
    params, u, x2 = _ramp(fractions)
    iso = LossIsolator(params, DT, cfg)
    y = np.zeros(13)
    y[2], y[9] = 5.0, 1.0
    for k, x in enumerate(x2):
        dec = iso.update(k * DT, y, x, np.zeros(6), u, lam4)
        if dec is not None:
            return dec['t_detect']
    return None


def test_a_lost_rotors_fall_is_isolated_a_tick_before_the_threshold():
    """The fall of paper_a's lost rotors (fits 0.88, 0.65, 0.52, 0.38 from 1) is decided at
    0.52 with the band and at 0.38 without it (``onset_early`` 0), also while another
    motor's d_hat estimate reads 0.02 lower (``onset_margin`` 0.03; the estimate has
    not followed the loss yet). A partial loss's slow fall to 0.49 (70 % speed over the
    motor lag) and a fall to 0.3 at the second tick with that estimate are not decided
    by the band."""
    loss = [0.0] * 15 + [0.12, 0.35, 0.48, 0.62, 0.7, 0.75, 0.75]
    t_band, t_off = _first(None, loss), _first(OFF, loss)
    assert t_band is not None and math.isclose(t_off - t_band, DT)
    assert math.isclose(t_band, 18 * DT)
    lam = [1.0, 0.98, 1.0, 1.0]
    assert math.isclose(_first(None, loss, lam), t_band)
    assert _first(None, loss, [1.0, 0.96, 1.0, 1.0]) != t_band      # beyond the margin
    partial = [0.0] * 15 + [0.1, 0.2, 0.28, 0.35, 0.4, 0.44, 0.47, 0.5, 0.51, 0.51, 0.51]
    assert _first(None, partial) == _first(OFF, partial)
    steep = [0.0] * 15 + [0.3, 0.7, 0.7, 0.7]
    assert _first(None, steep, lam) == _first(OFF, steep, lam)


@pytest.mark.parametrize('motor, seed', [(1, 1), (2, 9)])
def test_paper_a_is_isolated_12_ms_after_the_loss(monkeypatch, motor, seed):
    """paper_a (noise, mismatch, shared estimator): seed 1 of motor 1 and seed 9 of motor 2
    (d_hat of a healthy rotor 0.027 lower at the band's tick: the roll-gyro bias step at
    the fault) are isolated 12 ms after the loss, 16 and 20 ms with the band off."""
    from dataclasses import replace
    from aftdo_ros.core import pipeline
    base = load_scenario('paper_a', seed=seed, estimator='shared', duration=8.6)
    sc = base.with_overrides(faults=[replace(f, motor=motor) if f.kind == 'motor_failure'
                                     else f for f in base.faults])
    r = simulate(sc, 'aftdo')
    assert [e['motor'] for e in r.isolation_events] == [motor]
    assert math.isclose(r.isolation_events[0]['t_detect'] - 8.5, 0.012, abs_tol=1e-9)
    monkeypatch.setattr(pipeline, 'isolation_params', lambda cfg: OFF)
    r = simulate(sc, 'aftdo')
    assert [e['motor'] for e in r.isolation_events] == [motor]
    assert math.isclose(r.isolation_events[0]['t_detect'] - 8.5, {1: 0.016, 2: 0.020}[motor],
                        abs_tol=1e-9)
