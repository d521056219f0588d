"""The loss isolator tells sensor faults and partial losses from a complete loss
(docs/motor_loss.md#isolation-under-sensor-faults-and-partial-losses)."""
import math

import numpy as np
import pytest

from dataclasses import replace

from aftdo_ros.core.diagnosis.isolation import IsolationParams, LossIsolator
from aftdo_ros.core.faults.specs import Loe, SensorFreeze, SensorSpec
from aftdo_ros.core.observers.model import measured_channels, MotorModel
from aftdo_ros.core.plant.lumped import nominal_kernel
from aftdo_ros.core.plant.quadrotor import hover_state, pack_params
from aftdo_ros.core.scenario import load_scenario
from aftdo_ros.core.simulator import simulate

DT = 0.004


def _hover():
    """Nominal parameters of paper_a, the hover speed (rad/s) and the pitch deficit
    (rad/s^2, Euler pitch acceleration) of motor 1 lost ('+': motor 1 on +x)."""
    params = load_scenario('paper_a').nominal_params
    u = np.full(4, float(params.hover_speed))
    iso = LossIsolator(params, DT)
    # the Euler acceleration a lost motor 1 leaves: tau = B[:, 0] * (-F_hover)
    F = float(params.k_f) * u[0] ** 2
    tau = iso.B[1:, 0] * -F
    acc = tau / np.asarray(params.inertia, dtype=float)
    return params, u, acc


def _feed(iso, u, x2_seq, a_seq, lam4=None):
    """Feed the isolator hover ticks with the given channel rates and nominal
    accelerations; return the first decision (or None)."""
    y = np.zeros(13)
    y[2], y[9] = 5.0, 1.0
    for k, (x2, a) in enumerate(zip(x2_seq, a_seq)):
        dec = iso.update(k * DT, y, x2, a, u, lam4)
        if dec is not None:
            return dec
    return None


def test_a_measured_deficit_is_isolated_from_the_measurements_alone():
    """No plant, no truth: a rotor deficit seen in the measured rates is isolated."""
    params, u, acc = _hover()
    x2 = [np.zeros(6)]
    for _ in range(6):
        x2.append(x2[-1] + np.r_[0.0, 0.0, 0.0, acc] * DT)
    dec = _feed(LossIsolator(params, DT), u, x2, [np.zeros(6)] * len(x2))
    assert dec is not None and dec['motor'] == 1
    assert dec['t_detect'] <= 3 * DT + 1e-9


def test_a_frozen_gyro_is_not_a_rotor_loss():
    """The same residual from a held rate (the model commands the acceleration, the
    measured rate does not move): the residual's fit reads a lost rotor, the measured
    change carries none of it, no decision."""
    params, u, acc = _hover()
    n = 40
    a = [np.zeros(6)] + [np.r_[0.0, 0.0, 0.0, -acc]] * (n - 1)
    iso = LossIsolator(params, DT)
    assert _feed(iso, u, [np.zeros(6)] * n, a) is None
    assert iso.fits[0] < iso.cfg.threshold      # the residual alone would isolate motor 1


def test_a_settled_partial_loss_keeps_full_attitude_control():
    """Graded response: a deficit of half a rotor whose d_hat estimate has settled on the
    fit above the complete-loss threshold is not isolated; the same residual with d_hat
    not yet following (a sudden loss) or below the threshold is."""
    params, u, acc = _hover()
    x2 = [np.zeros(6)]
    for _ in range(6):
        x2.append(x2[-1] + np.r_[0.0, 0.0, 0.0, 0.52 * acc] * DT)
    a = [np.zeros(6)] * len(x2)
    fit = 1.0 - 0.52
    assert _feed(LossIsolator(params, DT), u, x2, a, np.r_[fit, 1.0, 1.0, 1.0]) is None
    dec = _feed(LossIsolator(params, DT), u, x2, a, np.r_[0.93, 1.0, 1.0, 1.0])
    assert dec is not None and dec['motor'] == 1
    low = LossIsolator(params, DT)
    assert low.cfg.complete_loss > 0.40
    dec = _feed(low, u, x2, a, np.r_[0.40, 1.0, 1.0, 1.0])
    assert dec is not None and dec['motor'] == 1


def _bang_bang(iso, lost=None, ticks=15):
    """Feed ``iso`` the reversal of a bang-bang pitch command on a level vehicle whose
    rotors follow the commands with a lag 1.5 times faster than the nominal one (the
    benchmark's mismatch); the nominal model is the isolator's (nominal lag). Healthy
    (``lost`` None): motors 1 and 3 at 0.6 and 1.3 x hover, commanded to
    ``omega_max`` and ``omega_min``. ``lost``: from hover, that motor gives no thrust
    and is commanded to ``omega_max``, its opposite to ``omega_min`` (the controller
    fighting the loss). Returns the first decision (or None) and the lowest fit of
    motor 3 seen."""
    params = load_scenario('paper_a').nominal_params
    truth = replace(params, motor_time_constant=params.motor_time_constant / 1.5)
    P = pack_params(params)
    start = np.full(4, float(params.hover_speed))
    up, down = (0, 2) if lost is None else (lost - 1, (lost + 1) % 4)
    if lost is None:
        start[up], start[down] = 0.6 * start[up], 1.3 * start[down]
    nom, true = MotorModel(params, DT, start), MotorModel(truth, DT, start)
    cmd = start.copy()
    cmd[up], cmd[down] = params.omega_max, params.omega_min
    x = hover_state(params)
    x1, x2 = np.empty(6), np.empty(6)
    measured_channels(x[:13], x1, x2)
    a_true, a_nom = np.empty(6), np.empty(6)
    low = 1.0
    for k in range(ticks):
        u_nom = nom.step(cmd).copy()
        u_true = true.step(cmd).copy()
        if lost is not None:
            u_true[lost - 1] = 0.0
        nominal_kernel(x, u_true, P, a_true)
        nominal_kernel(x, u_nom, P, a_nom)
        x2 = x2 + DT * a_true
        dec = iso.update((k + 1) * DT, x[:13], x2, a_nom, u_nom, cmd4=cmd)
        low = min(low, float(iso.fits[2]))
        if dec is not None:
            return dec, low
    return None, low


def test_a_rotor_faster_than_its_model_is_not_a_rotor_loss():
    """The lag test: a healthy motor 3 spinning down to its minimum faster than the
    nominal lag reads as short of thrust, and without the test (lag_fast 1) it is
    isolated; with the fastest lag allowed at 0.5 x tau_m the same fits go below the
    threshold, the lag explains their deficit, nothing is isolated."""
    params = load_scenario('paper_a').nominal_params
    off = LossIsolator(params, DT, IsolationParams(lag_fast=1.0))
    dec, _ = _bang_bang(off)
    assert dec is not None and dec['motor'] == 3 and dec['lag_allowance'] == 0.0
    iso = LossIsolator(params, DT)
    dec, low = _bang_bang(iso)
    assert dec is None and low < iso.cfg.threshold


@pytest.mark.parametrize('motor', [1, 2, 3, 4])
def test_a_lost_rotor_commanded_up_is_still_isolated_at_once(motor):
    """A lost rotor the controller commands up (its opposite down) gets no lag
    allowance: isolated after the persistence, as without the test."""
    params = load_scenario('paper_a').nominal_params
    iso = LossIsolator(params, DT)
    dec, _ = _bang_bang(iso, lost=motor)
    assert dec is not None and dec['motor'] == motor
    assert dec['t_detect'] <= (iso.n_persist + 1) * DT + 1e-9
    assert dec['lag_allowance'] < iso.cfg.lag_fraction * (1.0 - dec['fit'])


def _paper_b(seed, fault, duration):
    sc = load_scenario('paper_b', seed=seed, estimator='shared', duration=duration)
    keep = [] if isinstance(fault, Loe) else [
        f for f in sc.faults if not isinstance(f, SensorSpec)]
    return sc.with_overrides(faults=keep + [fault])


@pytest.mark.parametrize('seed', [1, 2])
def test_pitch_gyro_freeze_switches_no_motor_off(seed):
    """A 0.5 s freeze of the pitch gyro on paper_b (seed 2 isolated motor 3 at 8.80 s
    with the residual test alone)."""
    sc = _paper_b(seed, SensorFreeze(channel='q', start=8.5, end=9.0), 9.3)
    r = simulate(sc, 'aftdo')
    assert r.isolation_events == [] and r.mode_events == []


def test_partial_loss_at_70_percent_speed_is_flown_without_switch_off():
    """Motor 1 at 70 % speed (49 % thrust): isolated at 8.672 s with the residual test
    alone; now no decision and full attitude control."""
    sc = _paper_b(1, Loe(motor=1, efficiency=0.7, start=8.5), 9.2)
    r = simulate(sc, 'aftdo')
    assert r.isolation_events == [] and r.mode_events == []
    assert not r.metrics()['loss_of_control']


def test_complete_loss_is_still_isolated_fast():
    sc = load_scenario('paper_a', seed=1, estimator='shared', duration=8.7)
    r = simulate(sc, 'aftdo')
    assert [e['motor'] for e in r.isolation_events] == [1]
    delay = r.isolation_events[0]['t_detect'] - 8.5
    assert 0.0 < delay <= 0.024 + 1e-9
    assert r.mode_events and r.mode_events[0]['mode'] == 'reduced_attitude'
    assert math.isfinite(r.isolation_events[0]['fit_measured'])


def test_onset_rule_takes_a_fit_that_falls_from_healthy():
    """The onset rule alone (closed form): a fit whose mean was at least 0.95 that falls
    below 0.8 and then below the threshold over two or three ticks is returned at its
    first tick below the threshold; a one-tick drop (a held sample), a fall of four
    ticks, a fall from a fit wandering at 0.85 (a frozen gyro through the rate
    tracker), a rotor already isolated and a second tick below are not."""
    import math as m
    from aftdo_ros.core.diagnosis.isolation import onset_step, onset_track
    a = 1.0 - m.exp(-0.004 / 0.04)

    def run(seq1, count1=1, free1=1):
        st = np.array([np.ones(4), np.zeros(4), np.zeros(4)])
        for f in seq1:
            onset_track(np.array([1.0, f, 1.0, 1.0]), st[0], st[1], st[2], 0.8, a)
        count = np.array([0, count1, 0, 0, 0, 0], dtype=np.int64)
        free = np.array([1, free1, 1, 1, 1, 1], dtype=np.int64)
        return onset_step(count, free, st[1], st[2], 0.95, 3)

    healthy = [1.0] * 30
    assert run(healthy + [0.67, 0.52, 0.36]) == 1
    assert run(healthy + [0.67, 0.36]) == 1
    assert run(healthy + [0.77, 0.9, 0.67, 0.52, 0.36]) == 1     # a dip before
    assert run(healthy + [0.3]) == -1                             # one tick
    assert run(healthy + [0.75, 0.7, 0.6, 0.45]) == -1            # four ticks
    assert run([0.85] * 60 + [0.67, 0.52, 0.36]) == -1            # not healthy
    assert run(healthy + [0.67, 0.52, 0.36], free1=0) == -1
    assert run(healthy + [0.67, 0.52, 0.36], count1=2) == -1
    assert run([0.85, 1.0] * 40 + [0.67, 0.36]) == -1            # mean 0.93
    assert run([0.95, 1.0] * 40 + [0.67, 0.36]) == 1             # mean 0.97


def _deficit_ramp(fractions):
    """Measured pitch rates of a motor 1 deficit growing by ``fractions`` of its hover
    thrust per tick (no plant, no truth)."""
    params, u, acc = _hover()
    x2 = [np.zeros(6)]
    for f in fractions:
        x2.append(x2[-1] + np.r_[0.0, 0.0, 0.0, f * acc] * DT)
    return params, u, x2


def test_a_deficit_growing_over_the_motor_lag_is_isolated_a_tick_earlier():
    """A lost rotor's thrust decays over the motor lag: after 12 healthy ticks, a
    deficit that reaches 0.3 of the hover thrust one tick before it passes 0.5 is
    isolated at its first tick below the threshold with the onset rule, one
    persistence tick later without it (``onset`` 0); the same deficit at once (a
    one-tick drop, as a held sample gives) waits for the persistence with either."""
    params, u, x2 = _deficit_ramp([0.0] * 12 + [0.3, 0.7, 1.0, 1.0, 1.0])
    z = [np.zeros(6)] * len(x2)
    fast = _feed(LossIsolator(params, DT), u, x2, z)
    slow = _feed(LossIsolator(params, DT, IsolationParams(onset=0.0)), u, x2, z)
    assert fast is not None and slow is not None and fast['motor'] == slow['motor'] == 1
    assert math.isclose(slow['t_detect'] - fast['t_detect'], DT)
    params, u, x2 = _deficit_ramp([0.0] * 12 + [1.0, 1.0, 1.0, 1.0])
    a = _feed(LossIsolator(params, DT), u, x2, z)
    b = _feed(LossIsolator(params, DT, IsolationParams(onset=0.0)), u, x2, z)
    assert a is not None and b is not None and a['t_detect'] == b['t_detect']


def test_onset_rule_isolates_paper_a_motor_1_at_16_ms(monkeypatch):
    """paper_a seed 1 (noise, mismatch, shared estimator), the onset rule's band off
    (``onset_early`` 0; with it 12 ms, test_isolation_band.py): motor 1 isolated 16 ms
    after the loss with the onset rule, 20 ms without it (the tick that decides the
    transient: docs/motor_loss.md)."""
    from aftdo_ros.core import pipeline
    sc = load_scenario('paper_a', seed=1, estimator='shared', duration=8.7)
    monkeypatch.setattr(pipeline, 'isolation_params',
                        lambda cfg: IsolationParams(onset_early=0.0))
    r = simulate(sc, 'aftdo')
    assert [e['motor'] for e in r.isolation_events] == [1]
    assert math.isclose(r.isolation_events[0]['t_detect'] - 8.5, 0.016, abs_tol=1e-9)
    monkeypatch.setattr(pipeline, 'isolation_params',
                        lambda cfg: IsolationParams(onset=0.0, onset_early=0.0))
    r = simulate(sc, 'aftdo')
    assert [e['motor'] for e in r.isolation_events] == [1]
    assert math.isclose(r.isolation_events[0]['t_detect'] - 8.5, 0.020, abs_tol=1e-9)


def test_the_d_hat_check_after_the_persistence_waits_only_for_a_clearly_lower_motor():
    """``LossIsolator.decide``: after the full persistence a single rotor's decision waits
    while another free motor's d_hat effectiveness is lower by more than
    ``consistent_margin`` (0.05), not for the few hundredths a healthy rotor's estimate
    moves (a roll-gyro bias step at the fault); an onset decision (one tick below the
    threshold) waits for any lower estimate."""
    params, _, _ = _hover()
    iso = LossIsolator(params, DT)
    free = list(range(6))
    assert iso.cfg.consistent_margin == 0.05
    # paper_a seed 9, motor 2 lost: motor 4's estimate 0.97 while motor 2's reads 1.00
    lam = [0.99, 1.0, 1.0, 0.97]
    assert iso.consistent((1,), free, lam, 0.05)
    assert not iso.consistent((1,), free, lam)
    assert not iso.consistent((1,), free, [0.99, 1.0, 1.0, 0.94], 0.05)
    iso.fits[:] = [1.0, 0.3, 1.0, 1.2, 1.0, 1.0]
    iso.record.count[1] = 1                    # the onset tick: plain ordering
    assert iso.decide(1, 8.516, lam) is None
    iso.record.count[1] = iso.n_persist        # the persistence reached: the margin
    dec = iso.decide(1, 8.52, lam)
    assert dec is not None and dec['motors'] == [2]


@pytest.mark.parametrize('motor', [2, 3])
def test_paper_a_seed_9_is_isolated_at_the_persistence(monkeypatch, motor):
    """paper_a seed 9 (noise, mismatch, shared estimator; the roll-gyro bias step at the
    fault moves motor 4's d_hat estimate to 0.96-0.97), the onset rule's band off
    (``onset_early`` 0; with it 12 ms, test_isolation_band.py): motor 2 or 3 isolated
    20 ms after the loss, when the persistence is reached; 28 and 24 ms when the
    decision waits for any lower d_hat estimate (``consistent_margin`` 0;
    docs/motor_loss.md)."""
    from aftdo_ros.core import pipeline
    base = load_scenario('paper_a', seed=9, estimator='shared', duration=8.7)
    faults = [replace(f, motor=motor) if f.kind == 'motor_failure' else f
              for f in base.faults]
    sc = base.with_overrides(faults=faults)
    monkeypatch.setattr(pipeline, 'isolation_params',
                        lambda cfg: IsolationParams(onset_early=0.0))
    r = simulate(sc, 'aftdo')
    assert [e['motor'] for e in r.isolation_events] == [motor]
    assert math.isclose(r.isolation_events[0]['t_detect'] - 8.5, 0.020, abs_tol=1e-9)
    monkeypatch.setattr(pipeline, 'isolation_params',
                        lambda cfg: IsolationParams(consistent_margin=0.0, onset_early=0.0))
    r = simulate(sc, 'aftdo')
    assert [e['motor'] for e in r.isolation_events] == [motor]
    assert math.isclose(r.isolation_events[0]['t_detect'] - 8.5, {2: 0.028, 3: 0.024}[motor],
                        abs_tol=1e-9)
