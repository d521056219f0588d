"""The quiet test: a first single-rotor decision needs the residual fits to have been steady
before the fall, or the d_hat effectiveness to confirm the loss
(docs/motor_loss.md#isolation-under-sensor-faults-and-partial-losses)."""
import math

import numpy as np

from aftdo_ros.core.diagnosis.isolation import (IsolationParams, LossIsolator, onset_track,
                                                quiet_before, quiet_track)
from aftdo_ros.core.scenario import load_scenario
from aftdo_ros.core.simulator import simulate

DT = 0.004
OFF = IsolationParams(onset_quiet=0.0)


def _quiet(seq2, seq4=None, limit=0.08):
    """``quiet_before`` of motor 2 after the fits ``seq2`` of motor 2 (and ``seq4`` of
    motor 4, else 1.0; the others 1.0), tracked as the isolator does (``onset`` 0.8,
    mean time constant 40 ms)."""
    a = 1.0 - math.exp(-DT / 0.04)
    st = np.array([np.ones(4), np.zeros(4), np.zeros(4)])
    quiet = np.zeros(5)
    fits = np.ones(6)
    for k, f in enumerate(seq2):
        fits[1] = f
        fits[3] = 1.0 if seq4 is None else seq4[k]
        quiet_track(fits, st[0], st[1], quiet, 0.8, a)
        onset_track(fits, st[0], st[1], st[2], 0.8, a)
    return quiet_before(1, quiet, limit), math.sqrt(quiet[2])


def test_a_fall_from_steady_fits_passes_and_one_after_jumps_does_not():
    """Closed form: a fall after fits that scatter by +-0.03 passes (root mean square
    before the fall 0.033); the same fall after a held gyro's pattern (motor 2 and its
    opposite motor 4 jumping +-0.3 tick by tick, 0.2 rms) does not; ``onset_quiet`` 0
    passes either."""
    fall = [0.88, 0.65, 0.52]
    steady = [1.0 + 0.03 * (-1) ** k for k in range(40)]
    ok, rms = _quiet(steady + fall, [2.0 - f for f in steady + fall])
    assert ok and 0.02 < rms < 0.05
    jumps = [1.0 + 0.3 * (-1) ** k for k in range(40)] + [1.0]
    ok, rms = _quiet(jumps + fall, [2.0 - f for f in jumps + fall])
    assert not ok and rms > 0.15
    assert _quiet(jumps + fall, [2.0 - f for f in jumps + fall], limit=0.0)[0]


def _first(cfg, fractions, lam4=None):
    """Time (s) of the first decision on hover ticks of paper_a's nominal vehicle whose
    measured pitch acceleration shows a motor 1 deficit of ``fractions`` of its hover
    thrust per tick (the fit of motor 1 is ``1 - fraction``; no plant, no truth), None
    without one."""
    params = load_scenario('paper_a').nominal_params
    u = np.full(4, float(params.hover_speed))
    iso = LossIsolator(params, DT, cfg)
    acc = iso.B[1:, 0] * -(float(params.k_f) * u[0] ** 2) / np.asarray(params.inertia)
    x = np.zeros(6)
    y = np.zeros(13)
    y[2], y[9] = 5.0, 1.0
    for k, f in enumerate([0.0] + list(fractions)):
        x = x + np.r_[0.0, 0.0, 0.0, f * acc] * DT
        dec = iso.update(k * DT, y, x, np.zeros(6), u, lam4)
        if dec is not None:
            return dec['t_detect']
    return None


def test_a_loss_after_jumping_fits_waits_for_d_hat():
    """A lost rotor's fall (fits 0.88, 0.65, 0.52, 0.38, then 0.25) after steady fits is
    decided at the band's tick, with the test or without it; the same fall after 20 ticks
    of a held gyro's pattern (the fit of motor 1 jumping 0.75 / 1.25) is decided there only
    without the test (``onset_quiet`` 0), with it not while d_hat reads the motor healthy
    (1.0), and at the band's tick once d_hat confirms the loss (0.4)."""
    fall = [0.12, 0.35, 0.48, 0.62] + [0.75] * 10
    steady = [0.0] * 15
    t0 = _first(None, steady + fall)
    assert math.isclose(t0, 18 * DT) and math.isclose(_first(OFF, steady + fall), t0)
    jumps = [0.25 * (-1) ** k for k in range(20)] + [-0.25, 0.0]
    t_off = _first(OFF, jumps + fall)
    assert math.isclose(t_off, (len(jumps) + 3) * DT)
    assert _first(None, jumps + fall) is None
    assert _first(None, jumps + fall, [1.0, 1.0, 1.0, 1.0]) is None
    assert math.isclose(_first(None, jumps + fall, [0.4, 1.0, 1.0, 1.0]), t_off)


def test_a_dropped_roll_gyro_is_not_a_rotor_loss(monkeypatch):
    """paper_b (noise, mismatch, shared estimator; seed 23) with the roll gyro dropping
    samples (p = 0.5) from 8.5 s: motor 2's fit jumps with the held samples and then falls
    to 0.56 at the band's tick at 8.564 s, which isolates it without the quiet test and
    not with it (the run to 8.6 s)."""
    from aftdo_ros.core import pipeline
    from aftdo_ros.core.faults.specs import SensorDropout, SensorSpec
    base = load_scenario('paper_b', seed=23, estimator='shared', duration=8.6)
    sc = base.with_overrides(faults=[f for f in base.faults if not isinstance(f, SensorSpec)]
                             + [SensorDropout(channel='p', probability=0.5, start=8.5,
                                              end=9.0)])
    assert simulate(sc, 'aftdo').isolation_events == []
    monkeypatch.setattr(pipeline, 'isolation_params', lambda cfg: OFF)
    ev = simulate(sc, 'aftdo').isolation_events
    assert [e['motor'] for e in ev] == [2]
    assert math.isclose(ev[0]['t_detect'], 8.564, abs_tol=1e-9)
