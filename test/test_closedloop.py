"""The compiled closed loop (core/closedloop.py) equals the stage loop bit for bit."""
import copy

import numpy as np
import pytest
import yaml

from aftdo_ros.core import paths
from aftdo_ros.core.scenario import load_scenario, scenario_from_dict
from aftdo_ros.core.simulator import simulate

FIELDS = ('t', 'state', 'd_true', 'y', 'd_hat', 'pos_ref', 'yaw_ref', 'q_d', 'thrust_sp',
          'position_tick', 'motor_cmd', 'motor_applied', 'wind', 'effectiveness',
          'pos_true', 'vel_true', 'euler_true', 'pos_meas', 'euler_meas', 'rotor_speed',
          'euler_des')


def assert_bit_equal(a, b):
    assert a.n == b.n
    for key in FIELDS:
        x, y = getattr(a, key), getattr(b, key)
        if x is None or y is None:
            assert x is None and y is None, key
            continue
        assert x.shape == y.shape and x.dtype == y.dtype, key
        assert np.array_equal(x, y), key
        if x.dtype.kind == 'f':       # same bits, signed zeros included
            assert np.array_equal(np.signbit(x), np.signbit(y)), key
    assert a.fault_events == b.fault_events
    assert a.isolation_events == b.isolation_events and a.mode_events == b.mode_events
    assert a.loss_of_control == b.loss_of_control
    assert a.stopped_early == b.stopped_early
    assert a.info == b.info


def _scenario(name, **changes):
    data = yaml.safe_load(paths.resolve('scenarios', name).read_text())
    data = copy.deepcopy(data)
    data.update(changes)
    return scenario_from_dict(data, source=name)


CASES = {
    'paper_b aftdo': (lambda: load_scenario('paper_b'), 'aftdo', None),
    'paper_b pid': (lambda: load_scenario('paper_b', duration=10.0), 'pid', None),
    'paper_b adrc, no observer': (lambda: load_scenario('paper_b', duration=10.0), 'adrc',
                                  'none'),
    'paper_b aftdo with ndo': (lambda: load_scenario('paper_b', duration=10.0), 'aftdo',
                               'ndo'),
    'paper_b adrc (eso)': (lambda: load_scenario('paper_b', duration=10.0), 'adrc', None),
    'loe_sweep pid with eso': (lambda: load_scenario('loe_sweep'), 'pid', 'eso'),
    'paper_b aftdo, shared estimator': (lambda: load_scenario('paper_b', estimator='shared'),
                                        'aftdo', None),
    'paper_b adrc (eso), shared estimator': (lambda: load_scenario(
        'paper_b', duration=10.0, estimator='shared'), 'adrc', None),
    'loe_sweep pid with ndo, shared estimator': (lambda: load_scenario(
        'loe_sweep', estimator='shared'), 'pid', 'ndo'),
    'paper_a (loss of control, stops)': (lambda: load_scenario('paper_a'), 'aftdo', None),
    'loe_sweep smc_robust': (lambda: load_scenario('loe_sweep'), 'smc_robust', None),
    'circle_gusts (gust, dryden, circle)': (lambda: load_scenario('circle_gusts',
                                                                  duration=8.0),
                                            'aftdo', None),
    'ramps, drift, noise, windows': (lambda: _scenario(
        'paper_b', duration=6.0,
        faults=[{'kind': 'loe', 'motor': 1, 'efficiency': 0.8, 'start': 1.0, 'ramp': 0.5},
                {'kind': 'loe', 'motor': 1, 'efficiency': 0.9, 'start': 2.0, 'end': 4.0},
                {'kind': 'motor_failure', 'motor': 3, 'start': 5.5, 'ramp': 0.2},
                {'kind': 'sensor_drift', 'channel': 'z', 'value': 0.01, 'start': 0.5},
                {'kind': 'sensor_noise', 'channel': 'q', 'value': 0.003, 'start': 0.0},
                {'kind': 'sensor_noise', 'channel': 'vx', 'value': 0.01, 'start': 0.3,
                 'ramp': 1.0},
                {'kind': 'sensor_bias', 'channel': 'x', 'value': -0.02, 'start': 3.0,
                 'end': 3.5}],
        wind=[{'kind': 'constant', 'velocity': [1.0, -2.0, 0.0], 'ramp': 2.0},
              {'kind': 'gust', 'amplitude': [0.0, 3.0, 0.0], 'start': 2.5,
               'duration': 1.0}]), 'aftdo', None),
}


@pytest.mark.parametrize('case', list(CASES))
def test_compiled_loop_equals_stage_loop(case):
    make, controller, observer = CASES[case]
    sc = make()
    a = simulate(sc, controller, observer=observer, compiled=False)
    b = simulate(make(), controller, observer=observer, compiled=True)
    assert_bit_equal(a, b)


def test_no_stop_on_loss_reports_every_event_the_same_way():
    sc = load_scenario('paper_a', duration=11.0)
    a = simulate(sc, 'pid', compiled=False, stop_on_loss=False)
    b = simulate(sc, 'pid', compiled=True, stop_on_loss=False)
    assert a.loss_of_control['lost']
    assert len(a.loss_of_control['events']) > 1
    assert_bit_equal(a, b)


@pytest.mark.parametrize('fault', [
    {'kind': 'stuck_rotor', 'motor': 2, 'start': 1.0},
    {'kind': 'sensor_freeze', 'channel': 'z', 'start': 1.0},
    {'kind': 'sensor_bias', 'channel': 'roll', 'value': 0.01, 'start': 1.0},
])
def test_unsupported_scenarios_run_the_stage_loop(fault):
    sc = _scenario('paper_b', duration=2.0, faults=[fault])
    with pytest.raises(ValueError, match='compiled loop: not for'):
        simulate(sc, 'aftdo', compiled=True)
    assert_bit_equal(simulate(sc, 'aftdo'), simulate(sc, 'aftdo', compiled=False))


def _count_compiled(monkeypatch):
    from aftdo_ros.core import closedloop
    calls = []
    real = closedloop.run

    def run(*args, **kw):
        r = real(*args, **kw)
        calls.append(r is not None)
        return r
    monkeypatch.setattr(closedloop, 'run', run)
    return calls


def test_default_is_compiled_and_metrics_equal(monkeypatch):
    calls = _count_compiled(monkeypatch)
    # idealized: under sensor noise the loss isolator's fit dips below its threshold
    # and the run is handed over to the stage loop (test_benchmark covers noise there)
    sc = load_scenario('paper_b', noise_scale=0.0, model='exact')
    a = simulate(sc, 'aftdo', compiled=False)
    b = simulate(sc, 'aftdo')
    assert calls == [True]
    assert a.metrics() == b.metrics()
    assert b.effectiveness is not None and b.effectiveness.shape == (b.n, 4)


def test_noisy_mismatched_default_runs_compiled(monkeypatch):
    # the shipped paper_b (sensor noise, model mismatch): the isolator's fits dip
    # below the threshold on noise but never long enough for a decision, so the
    # compiled loop keeps the run (its counts run in the loop)
    calls = _count_compiled(monkeypatch)
    sc = load_scenario('paper_b')
    a = simulate(sc, 'aftdo', compiled=False)
    b = simulate(sc, 'aftdo')
    assert calls == [True]
    assert not a.isolation_events
    assert_bit_equal(a, b)


def test_motor_loss_isolation_is_left_to_the_stage_loop(monkeypatch):
    calls = _count_compiled(monkeypatch)
    sc = load_scenario('paper_a')
    a = simulate(sc, 'aftdo', compiled=False)
    b = simulate(sc, 'aftdo', compiled=True)
    assert calls == [False]              # handed over at the isolation threshold
    assert a.isolation_events and a.mode_events
    assert_bit_equal(a, b)
    assert a.isolation_events == b.isolation_events and a.mode_events == b.mode_events


def _leaves(rec):
    """The arrays of a record (nested named tuples of arrays), in order."""
    for v in rec:
        yield from (_leaves(v) if isinstance(v, tuple) else (v,))


def _random_y(rng, x0):
    y = np.array(x0[:13], dtype=float)
    y[0:6] += rng.normal(0.0, 0.05, 6)
    q = y[6:10] + rng.normal(0.0, 0.02, 4)
    y[6:10] = q / np.linalg.norm(q)
    y[10:13] += rng.normal(0.0, 0.1, 3)
    return y


def _ticks(rng, n, Tc):
    """Tick times with repeats (cached output) and a skipped tick (not paired)."""
    k, out = 0, []
    for _ in range(n):
        out.append(k * Tc)
        r = rng.random()
        k += 0 if r < 0.1 else (2 if r > 0.95 else 1)
    return out


@pytest.mark.parametrize('observer', ['aftdo', 'ndo', 'eso', 'none'])
def test_observer_stage_object_and_step_agree_on_random_inputs(observer):
    """The stage object adds no per-tick rule to ``stages.observer_stage_step`` (the step
    ``run_ticks`` calls): both paths on the same record copy give the same bits."""
    from aftdo_ros.core import stages as st
    from aftdo_ros.core.pipeline import ObserverStage
    sc = load_scenario('paper_b', duration=1.0)
    rng = np.random.default_rng(1)
    a = ObserverStage(sc, observer)
    rec = st.copy_record(a.record)
    x0 = sc.initial_state()
    hover = float(sc.params.hover_speed)
    for t in _ticks(rng, 300, sc.control_dt):
        y = _random_y(rng, x0)
        u = hover + rng.normal(0.0, 20.0, 4)
        d = a.update(t, y, u)
        j = st.observer_stage_step(rec, t, y, u, np.nan)
        if observer == 'none':
            assert d is None and j == st.NO_OBSERVER
            continue
        assert np.array_equal(d, rec.d)
        assert np.array_equal(a.effectiveness, rec.eff.norm)
        if j >= 0:
            # the step returns the isolator's hypothesis and the compiled loop hands the
            # run to the stage objects there; the object decides on the same hypothesis
            # (or waits for the d_hat estimate, LossIsolator.consistent)
            dec = a.isolation
            hyp = [m + 1 for m in a._iso.hyp[j]]
            assert dec is None or sorted(dec['motors']) == hyp
            break
        for p, q in zip(_leaves(a.record), _leaves(rec)):
            assert np.array_equal(p, q, equal_nan=True)


@pytest.mark.parametrize('estimator', ['shared', 'none'])
def test_estimator_stage_object_and_step_agree_on_random_inputs(estimator):
    """``EstimatorStage.update`` is ``stages.estimator_stage_step`` (the step
    ``run_ticks`` calls), and with ``shared`` its output is the filter's own
    (``StateEstimator.measurement()``, the stage's ``estimate``) through the odometry
    wire (``stages.odometry_wire``), repeated ticks and a skipped tick included."""
    from aftdo_ros.core import stages as st
    from aftdo_ros.core.estimation import StateEstimator
    from aftdo_ros.core.pipeline import EstimatorStage
    sc = load_scenario('paper_b', duration=1.0, estimator=estimator)
    rng = np.random.default_rng(2)
    a = EstimatorStage(sc)
    rec = st.copy_record(a.record)
    ref = StateEstimator(sc.nominal_params, sc.control_dt, noise=sc.noise)
    x0 = sc.initial_state()
    hover = float(sc.params.hover_speed)
    for t in _ticks(rng, 300, sc.control_dt):
        y = _random_y(rng, x0)
        u = hover + rng.normal(0.0, 20.0, 4)
        out = a.update(t, y, u)
        st.estimator_stage_step(rec, t, y, u)
        assert np.array_equal(out, rec.y)
        for p, q in zip(_leaves(a.record), _leaves(rec)):
            assert np.array_equal(p, q, equal_nan=True)
        if estimator == 'shared':
            ref.step(y, u, t)
            assert np.array_equal(a.estimate, ref.measurement())
            wired = np.empty(13)
            st.odometry_wire(ref.measurement(), wired)
            assert np.array_equal(out, wired)
        else:
            assert np.array_equal(out, y)


def test_controller_and_plant_stages_agree_with_their_steps_on_random_inputs():
    """Position, attitude and plant stage objects against their steps (``stages``)."""
    from aftdo_ros.core import stages as st
    from aftdo_ros.core.pipeline import AttitudeStage, PlantStage, PositionStage
    sc = load_scenario('paper_b', duration=1.0)
    rng = np.random.default_rng(2)
    pos, att, plant = (PositionStage(sc, 'aftdo'), AttitudeStage(sc, 'aftdo'),
                       PlantStage(sc))
    rp, ra, rq = (st.copy_record(pos.record), st.copy_record(att.record),
                  st.copy_record(plant.record))
    pos.on_isolation({'t_detect': 0.2})
    rp.c[1] = 0.2
    x0 = sc.initial_state()
    hover = float(sc.params.hover_speed)
    for t in _ticks(rng, 200, sc.control_dt):
        y = _random_y(rng, x0)
        dh = rng.normal(0.0, 0.5, 6)
        q, f = pos.update(t, y, dh)
        p, v, a, yaw = sc.reference_at(t)
        st.position_stage_step(rp, t, y, np.concatenate([p, v, a, [yaw]]), dh)
        assert np.array_equal(q, rp.ctrl.out[:4]) and f == rp.ctrl.out[4]
        cmd = att.update(t, y, dh, q, f)
        st.attitude_stage_step(ra, t, y, q, f, np.ascontiguousarray(dh[3:6]))
        assert np.array_equal(cmd, ra.ctrl.out)
        app = hover + rng.normal(0.0, 5.0, 4)
        wind = rng.normal(0.0, 1.0, 3)
        plant.advance(app, cmd, wind)
        st.plant_step(rq, app, cmd, wind)
        assert np.array_equal(plant.state, rq.x) and plant.t == rq.t[0]
        assert np.array_equal(plant.d_true, rq.d_true)


def test_injector_stage_agrees_with_the_wire_steps():
    """The injector's measure/actuate against ``stages.measure_step``/``actuate_step`` on
    the compiled loop's plan (additive sensor faults, LOE, noise)."""
    from aftdo_ros.core import closedloop, stages as st
    from aftdo_ros.core.pipeline import InjectorStage
    sc = _scenario('paper_b', duration=2.0, faults=[
        {'kind': 'loe', 'motor': 2, 'efficiency': 0.7, 'start': 0.5, 'ramp': 0.3},
        {'kind': 'loe', 'motor': 2, 'efficiency': 0.9, 'start': 1.0},
        {'kind': 'sensor_bias', 'channel': 'vy', 'value': 0.05, 'start': 0.2},
        {'kind': 'sensor_drift', 'channel': 'z', 'value': 0.01, 'start': 0.4}])
    rng = np.random.default_rng(3)
    a, b = InjectorStage(sc), InjectorStage(sc)
    N = sc.n_ticks
    _, s_idx, s_on, s_off, a_mot, alpha, _, _ = closedloop.plan(sc, b.injector, N)
    noise = b.injector.noise
    w = st.WireState(np.concatenate([[1.0 if noise.enabled else 0.0], noise.sigmas]), s_idx,
                     a_mot, np.array([sc.params.omega_min, sc.params.omega_max]))
    x0 = sc.initial_state()
    y = np.empty(13)
    app = np.empty(4)
    for k in range(N):
        t = k * sc.control_dt
        x = _random_y(rng, x0)
        st.measure_step(w, x, noise.draw(k), s_on[k], s_off[k], y)
        assert np.array_equal(a.measure(t, x), y)
        cmd = rng.uniform(0.0, 1.2 * sc.params.omega_max, 4)
        st.actuate_step(w, cmd, alpha[k], app)
        assert np.array_equal(a.actuate(t, cmd), app)
