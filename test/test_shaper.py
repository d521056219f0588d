"""The reference shaper (core/controllers/shaper.py) against closed-form answers.

A step from rest is the time-optimal trapezoid (or triangle) of the limits, one
tick late, and the moving average of it; a reference within the limits passes bit
for bit; the position stage
shapes the step the same way in the compiled loop and the stage loop; the no-fault
step flies for every family (short runs of the ``step`` scenario). The yaw
reference is shaped on its own: a heading step is the time-optimal triangle of
the yaw limits, the shorter way round, a constant yaw passes bit for bit, and a
goal with a position step and a turn at once flies.
"""
import math

import numpy as np
import pytest

from aftdo_ros.core.controllers.shaper import (SHARE, new_shaper, shape_step, shaper_limits,
                                               yaw_limits)
from aftdo_ros.core.scenario import load_scenario
from aftdo_ros.core.simulator import simulate

T = 0.02


def _run(lim, p0, p1, n, yaw=0.3):
    """Shaped references (n, 10) of a step from ``p0`` to ``p1`` at tick 1."""
    s = new_shaper(lim)
    raw = np.zeros(10)
    raw[0:3], raw[9] = p0, yaw
    out = np.zeros((n, 10))
    locked = np.zeros(n, dtype=bool)
    for k in range(n):
        if k == 1:
            raw[0:3] = p1
        shape_step(s, T, raw, out[k])
        locked[k] = bool(s.flag[1])
    return out, locked


def _closed_form(t, D, V, A):
    """Distance travelled at ``t`` s of the time-optimal profile from rest (m)."""
    if D >= V * V / A:
        ta, tt = V / A, D / V + V / A
        vp = V
    else:
        ta = tt = math.sqrt(D / A)
        tt = 2.0 * ta
        vp = A * ta
    if t <= 0.0:
        return 0.0
    if t < ta:
        return 0.5 * A * t * t
    if t < tt - ta:
        return 0.5 * A * ta * ta + vp * (t - ta)
    if t < tt:
        return D - 0.5 * A * (tt - t) ** 2
    return D


@pytest.mark.parametrize('target', [(3.0, 2.0, 5.0), (0.4, -0.3, 5.0)])
def test_horizontal_step_is_the_closed_form_profile(target):
    V, A = 1.5, 2.0
    p0, p1 = np.array([0.0, 0.0, 5.0]), np.array(target)
    D = float(np.linalg.norm(p1 - p0))
    t_end = D / V + V / A if D >= V * V / A else 2.0 * math.sqrt(D / A)
    n = int(t_end / T) + 20
    out, locked = _run([V, 1.0, A, 1.0], p0, p1, n)
    u = (p1 - p0) / D
    s = (out[:, 0:3] - p0) @ u
    # limits at every tick
    assert np.linalg.norm(out[:, 3:5], axis=1).max() <= V * (1 + 1e-12)
    assert np.linalg.norm(out[:, 6:8], axis=1).max() <= A * (1 + 1e-12)
    assert np.abs(out[:, 5]).max() == 0.0 and np.abs(out[:, 8]).max() == 0.0
    # a straight line, the closed-form profile one tick late (within one tick's
    # travel at the limit), reached by its time plus two ticks, then exactly held
    cross = out[:, 0:3] - p0 - np.outer(s, u)
    assert np.abs(cross).max() < 1e-12
    cf = np.array([_closed_form(k * T - T, D, V, A) for k in range(n)])
    assert np.abs(s - cf).max() <= A * T * T
    k_lock = int(np.argmax(locked[1:])) + 1
    assert locked[0] and not locked[1]
    assert (k_lock - 1) * T <= t_end + 2 * T + 1e-9
    assert locked[k_lock:].all()
    assert np.array_equal(out[k_lock:, 0:3], np.tile(p1, (n - k_lock, 1)))
    assert np.array_equal(out[k_lock:, 3:9], np.zeros((n - k_lock, 6)))
    assert s.max() <= D + A * T * T          # no overshoot past a tick's rounding
    assert np.all(out[:, 9] == 0.3)          # yaw copied


def test_moving_average_spreads_each_acceleration_step():
    V, A, n = 1.5, 2.0, 25
    p0, p1 = [0.0, 0.0, 5.0], [3.0, 2.0, 5.0]
    raw_tof, _ = _run([V, 1.0, A, 1.0], p0, p1, 200)
    s = new_shaper([V, 1.0, A, 1.0], n)
    raw = np.zeros(10)
    raw[0:3] = p0
    out = np.zeros((200, 10))
    locked = np.zeros(200, dtype=bool)
    for k in range(200):
        if k == 1:
            raw[0:3] = p1
        shape_step(s, T, raw, out[k])
        locked[k] = bool(s.flag[1])
    # the average of the last n ticks of the time-optimal profile (before: the start)
    hist = np.vstack([np.tile(raw_tof[0], (n, 1)), raw_tof])
    k_lock = int(np.argmax(locked[1:])) + 1
    for k in range(1, k_lock):
        np.testing.assert_allclose(out[k, 0:9], hist[k + 1:k + n + 1, 0:9].mean(axis=0),
                                   rtol=0, atol=1e-12)
    # limits kept, acceleration steps at most 2 A / n per tick, the target held once
    # the window has passed the end of the time-optimal profile
    assert np.linalg.norm(out[:, 6:8], axis=1).max() <= A * (1 + 1e-12)
    assert np.linalg.norm(out[:, 3:5], axis=1).max() <= V * (1 + 1e-12)
    assert np.abs(np.diff(out[:, 6:8], axis=0)).max() <= 2 * A / n * (1 + 1e-9)
    t_end = math.hypot(3.0, 2.0) / V + V / A
    assert (k_lock - 1) * T <= t_end + n * T + 2 * T + 1e-9
    assert np.array_equal(out[-1, 0:3], p1) and locked[k_lock:].all()


def test_vertical_step_uses_the_vertical_limits():
    V, A = 0.8, 1.2
    out, locked = _run([5.0, V, 5.0, A], [0.0, 0.0, 5.0], [0.0, 0.0, 3.0], 300)
    assert np.abs(out[:, 5]).max() == pytest.approx(V)
    assert np.abs(out[:, 8]).max() == pytest.approx(A)
    assert np.abs(out[:, 0:2]).max() == 0.0
    t_end = 2.0 / V + V / A
    k_lock = int(np.argmax(locked[1:])) + 1
    assert abs((k_lock - 1) * T - t_end) <= 2 * T
    assert out[-1, 2] == 3.0


def test_reference_within_the_limits_passes_bit_for_bit():
    sc = load_scenario('circle_gusts')
    lim = shaper_limits(sc.nominal_params, sc.tilt_max_deg)
    s = new_shaper(lim, yaw=yaw_limits(sc.nominal_params))
    out = np.zeros(10)
    for k in range(0, 1200, 5):        # position ticks over 24 s
        p, v, a, yaw = sc.reference_at(k * 0.004)
        raw = np.concatenate([p, v, a, [yaw]])
        shape_step(s, 0.02, raw, out)
        assert np.array_equal(out, raw), k
        assert s.flag[1] == 1


def test_unlimited_shaper_is_the_raw_reference():
    out, _locked = _run([np.inf] * 4, [0.0, 0.0, 5.0], [3.0, 2.0, 4.0], 10)
    assert np.array_equal(out[1:, 0:3], np.tile([3.0, 2.0, 4.0], (9, 1)))


def test_limits_follow_from_the_tilt_limit_and_the_thrust_margin():
    sc = load_scenario('step')
    p = sc.nominal_params
    lim = shaper_limits(p, 35.0)
    g = p.gravity
    a_xy = SHARE * g * math.tan(math.radians(35.0))
    tw = 4.0 * p.f_max / (p.mass * g)
    assert lim[2] == pytest.approx(a_xy)
    assert lim[3] == pytest.approx(SHARE * min((tw - 1.0) * g, 0.8 * g))
    assert lim[0] == pytest.approx(p.mass * a_xy / p.drag_wind[0])
    assert lim[1] == pytest.approx(p.mass * lim[3] / p.drag_wind[2])
    # a small thrust margin binds the vertical limit: 700 rad/s, 4 F_max / (m g) ~ 1.14
    import dataclasses
    low = dataclasses.replace(p, omega_max=700.0)
    tw_low = 4.0 * low.f_max / (low.mass * g)
    assert tw_low - 1.0 < 0.8
    assert shaper_limits(low, 35.0)[3] == pytest.approx(SHARE * (tw_low - 1.0) * g)


def test_step_shaped_the_same_in_the_compiled_and_the_stage_loop():
    sc = load_scenario('step', duration=7.0, seed=2)
    a = simulate(sc, 'smc', compiled=False)
    b = simulate(sc, 'smc', compiled=True)
    assert np.array_equal(a.pos_ref, b.pos_ref)
    assert np.array_equal(a.motor_cmd, b.motor_cmd)
    # the recorded reference is the shaped one: it leaves the start at the limits
    lim = shaper_limits(sc.nominal_params, sc.tilt_max_deg)
    k0 = int(round(5.0 / sc.control_dt))
    assert np.array_equal(a.pos_ref[k0 - 1], [0.0, 0.0, 5.0])
    step = np.linalg.norm(np.diff(a.pos_ref[a.position_tick][:, 0:2], axis=0), axis=1)
    assert step.max() <= lim[0] * sc.position_dt * (1 + 1e-9)
    assert 0.0 < np.linalg.norm(a.pos_ref[-1, 0:2]) < math.hypot(3.0, 2.0)


@pytest.mark.parametrize('controller', ['aftdo', 'smc', 'smc_robust', 'adrc', 'pid'])
def test_no_fault_step_flies_for_every_family(controller):
    sc = load_scenario('step', duration=12.0, seed=3, estimator='shared')
    run = simulate(sc, controller)
    m = run.metrics()
    assert not m['loss_of_control'], m['loss_of_control_reason']
    assert m['fault_detected_motor'] is None
    assert m['max_tilt_deg'] < 20.0
    assert np.linalg.norm(run.pos_true[-1, 0:2] - [3.0, 2.0]) < 0.3


def test_no_fault_step_without_the_shaper_loses_control():
    import dataclasses
    sc = dataclasses.replace(load_scenario('step', duration=8.0, seed=3,
                                           estimator='shared'), reference_shaper=False)
    m = simulate(sc, 'pid').metrics()
    assert m['loss_of_control']


def _yaw_run(yaw0: float, yaw1: float, n: int, W: float = 4.5, B: float = 1.4):
    """Shaped yaws (n,) of a heading step from ``yaw0`` to ``yaw1`` (rad) at tick 1 and
    the lock flags (n,)."""
    s = new_shaper([np.inf] * 4, yaw=(W, B))
    raw = np.zeros(10)
    raw[0:3], raw[9] = [0.0, 0.0, 5.0], yaw0
    out = np.zeros((n, 10))
    locked = np.zeros(n, dtype=bool)
    for k in range(n):
        if k == 1:
            raw[9] = yaw1
        shape_step(s, T, raw, out[k])
        locked[k] = bool(s.yaw[4])
    return out[:, 9], locked


def test_yaw_step_is_the_time_optimal_triangle():
    B, D = 1.4, math.radians(20.0)
    yaw, locked = _yaw_run(0.0, D, 100, B=B)
    assert yaw[0] == 0.0 and locked[0] and not locked[1]
    rate = np.diff(yaw) / T
    assert rate.max() <= 4.5
    assert np.abs(np.diff(rate[:-1]) / T).max() <= B * (1 + 1e-9)
    # no overshoot but the braking curve's last tick (0.0005 deg), ended by the lock
    assert yaw.max() <= D + 1e-5 and np.diff(yaw).min() >= -1e-5
    k_lock = int(np.argmax(locked[1:])) + 1
    assert abs((k_lock - 1) * T - 2.0 * math.sqrt(D / B)) <= 2 * T
    assert np.all(yaw[k_lock:] == D) and locked[k_lock:].all()


def test_yaw_step_turns_the_shorter_way_round():
    a, b = math.radians(170.0), math.radians(-170.0)
    yaw, locked = _yaw_run(a, b, 100)
    turned = np.unwrap(yaw)
    assert np.diff(turned).min() >= -1e-5               # through 180 deg, not back through 0
    assert turned.max() <= math.radians(190.0) + 1e-5
    assert locked[-1] and yaw[-1] == b


def test_yaw_rate_limit_binds_a_long_turn_and_no_limit_is_the_raw_yaw():
    W, B = 0.5, 2.0
    yaw, _locked = _yaw_run(0.0, 3.0, 400, W=W, B=B)
    assert (np.diff(yaw) / T).max() == pytest.approx(W)
    assert yaw[-1] == 3.0
    raw, _locked = _yaw_run(0.0, 1.0, 5, W=np.inf, B=np.inf)
    assert np.array_equal(raw[1:], np.ones(4))


def test_yaw_limits_follow_from_the_yaw_torque_at_hover():
    p = load_scenario('step').nominal_params
    w, b = yaw_limits(p)
    f_h = p.mass * p.gravity / 4.0
    tau = 4.0 * p.c * min(p.f_max - f_h, f_h - p.f_min)
    assert b == pytest.approx(SHARE * tau / p.inertia[2])
    assert w == pytest.approx(p.inertia[2] * b / p.drag_rotational[2])


def test_goal_with_a_step_and_a_turn_flies(tmp_path):
    """A goal 1 m east with a 20 deg turn in a 1 m/s wind (the realtime goto test's, in the
    stage loop): with the heading step unshaped, aftdo's tuned attitude gains lost control
    (tilt > 90 deg 1.06 s after the goal, docs/controllers.md#reference-shaper)."""
    from aftdo_ros import setpoints as sp
    import graph_util
    sc = load_scenario(str(graph_util.hover_scenario(tmp_path / 'hover.yaml', 'goto_hover',
                                                     5.0, wind=[1.0, 0.0, 0.0])))
    sched = sp.Schedule()
    sched.add(1.0, [1.0, 0.0, 5.0], math.radians(20.0))
    run = simulate(sp.GoalReference(sc, sched), 'aftdo', compiled=False)
    m = run.metrics()
    assert not m['loss_of_control'], m['loss_of_control_reason']
    assert m['max_tilt_deg'] < 20.0
    assert np.linalg.norm(run.pos_true[-1] - [1.0, 0.0, 5.0]) < 0.05
    assert run.yaw_ref[-1] == pytest.approx(math.radians(20.0), abs=1e-12)
