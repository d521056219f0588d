"""FaultInjector: actuator and sensor faults, runtime commands, determinism."""
import json

import numpy as np
import pytest

from aftdo_ros.core import rotation
from aftdo_ros.core.faults import FaultInjector
from aftdo_ros.core.plant import Quadrotor, hover_state, load_preset


@pytest.fixture(scope='module')
def params():
    return load_preset('realistic')


def _state(params):
    x = hover_state(params, position=(1.0, 2.0, 5.0), yaw=0.4)
    x[3:6] = [0.1, -0.2, 0.3]
    x[10:13] = [0.01, 0.02, -0.03]
    x[6:10] = rotation.euler_to_quat([0.05, -0.1, 0.4])
    return x[:13]


CMD = np.array([600.0, 610.0, 620.0, 630.0])


def test_loe_step_ramp_end(params):
    inj = FaultInjector(params, [
        {'kind': 'loe', 'motor': 2, 'efficiency': 0.9, 'start': 1.0},
        {'kind': 'loe', 'motor': 3, 'efficiency': 0.5, 'start': 2.0, 'ramp': 1.0, 'end': 4.0},
    ])
    np.testing.assert_array_equal(inj.actuate(0.999, CMD), CMD)
    np.testing.assert_allclose(inj.actuate(1.0, CMD), CMD * [1, 0.9, 1, 1])
    np.testing.assert_allclose(inj.actuate(2.5, CMD), CMD * [1, 0.9, 0.75, 1])
    np.testing.assert_allclose(inj.actuate(3.5, CMD), CMD * [1, 0.9, 0.5, 1])
    np.testing.assert_allclose(inj.actuate(4.0, CMD), CMD * [1, 0.9, 1, 1])
    np.testing.assert_allclose(inj.speed_effectiveness(3.5), [1, 0.9, 0.5, 1])


def test_loe_is_speed_effectiveness_thrust_squared(params):
    """90 % speed effectiveness gives 81 % thrust through the plant's k_f Omega^2."""
    inj = FaultInjector(params, [{'kind': 'loe', 'motor': 1, 'efficiency': 0.9}])
    applied = inj.actuate(0.0, np.full(4, params.hover_speed))
    thrust = params.k_f * applied ** 2
    assert thrust[0] / params.hover_thrust == pytest.approx(0.81)


def test_multiple_loe_multiply_failure_and_stuck(params):
    inj = FaultInjector(params, [
        {'kind': 'loe', 'motor': 1, 'efficiency': 0.8},
        {'kind': 'loe', 'motor': 1, 'efficiency': 0.5, 'start': 1.0},
        {'kind': 'motor_failure', 'motor': 2, 'start': 1.0},
        {'kind': 'stuck_rotor', 'motor': 3, 'start': 1.0},
        {'kind': 'stuck_rotor', 'motor': 4, 'speed': 2000.0, 'start': 1.0},
    ])
    np.testing.assert_allclose(inj.actuate(0.5, CMD), CMD * [0.8, 1, 1, 1])
    out = inj.actuate(1.0, CMD)
    np.testing.assert_allclose(out, [600 * 0.4, 0.0, 620.0, params.omega_max])
    out = inj.actuate(2.0, CMD * 1.1)  # stuck motor 3 keeps its onset command
    np.testing.assert_allclose(out, [660 * 0.4, 0.0, 620.0, params.omega_max])


def test_motor_failure_in_closed_loop_plant(params):
    """Motor 1 failed (alpha = 0): its rotor spins down with the motor lag.

    Omega_1(t) = Omega_h exp(-t / tau_m); RK4 at 1 ms is within 1e-6 relative.
    """
    inj = FaultInjector(params, [{'kind': 'motor_failure', 'motor': 1, 'start': 0.0}])
    plant = Quadrotor(params, x0=hover_state(params))
    cmd = np.full(4, params.hover_speed)
    for k in range(12):
        plant.advance(inj.actuate(k * 0.004, cmd), inj.wind(k * 0.004), 4)
    tau = params.motor_time_constant
    assert plant.x[13] == pytest.approx(params.hover_speed * np.exp(-0.048 / tau), rel=1e-6)
    np.testing.assert_allclose(plant.x[14:], params.hover_speed, rtol=1e-12)


def test_sensor_bias_drift_on_channels(params):
    y0 = _state(params)
    inj = FaultInjector(params, [
        {'kind': 'sensor_bias', 'channel': 'z', 'value': 0.5, 'start': 1.0},
        {'kind': 'sensor_drift', 'channel': 'vx', 'value': 0.1, 'start': 1.0},
        {'kind': 'sensor_bias', 'channel': 'q', 'value': -0.02, 'start': 1.0, 'ramp': 2.0},
    ])
    np.testing.assert_array_equal(inj.measure(0.5, y0), y0)
    y = inj.measure(3.0, y0)
    expect = y0.copy()
    expect[2] += 0.5
    expect[3] += 0.1 * 2.0
    expect[11] += -0.02
    np.testing.assert_allclose(y, expect, atol=1e-15)
    y = inj.measure(2.0, y0)
    assert y[11] == pytest.approx(y0[11] - 0.01)
    np.testing.assert_array_equal(y[6:10], y0[6:10])  # quaternion untouched


@pytest.mark.parametrize('channel,idx', [('roll', 0), ('pitch', 1), ('yaw', 2)])
def test_euler_channel_bias_rebuilds_quaternion(params, channel, idx):
    y0 = _state(params)
    inj = FaultInjector(params, [{'kind': 'sensor_bias', 'channel': channel, 'value': 0.1}])
    y = inj.measure(0.0, y0)
    eta = rotation.quat_to_euler(y0[6:10])
    eta[idx] += 0.1
    np.testing.assert_allclose(rotation.quat_to_euler(y[6:10]), eta, atol=1e-12)
    assert np.linalg.norm(y[6:10]) == pytest.approx(1.0)
    np.testing.assert_array_equal(y[:6], y0[:6])
    np.testing.assert_array_equal(y[10:], y0[10:])


def test_sensor_noise_statistics_and_determinism(params):
    y0 = _state(params)
    spec = [{'kind': 'sensor_noise', 'channel': 'p', 'value': 0.02},
            {'kind': 'sensor_noise', 'channel': 'x', 'value': 0.1, 'start': 1.0}]

    def run(seed):
        inj = FaultInjector(params, spec, seed=seed)
        return np.array([inj.measure(k * 0.004, y0) for k in range(5000)])

    a, b, c = run(5), run(5), run(6)
    np.testing.assert_array_equal(a, b)  # bit-identical
    assert not np.array_equal(a, c)
    e = a[:, 10] - y0[10]
    assert abs(e.mean()) < 4 * 0.02 / np.sqrt(5000)
    assert e.std() == pytest.approx(0.02, rel=0.05)
    ex = a[:, 0] - y0[0]
    assert np.all(ex[:250] == 0.0) and np.all(ex[250:] != 0.0)
    assert abs(np.corrcoef(e[250:-1], e[251:])[0, 1]) < 0.06  # white


def test_noise_stream_independent_of_other_faults(params):
    """A fault's random stream depends on (seed, index), not on other faults' draws."""
    y0 = _state(params)
    n1 = {'kind': 'sensor_noise', 'channel': 'y', 'value': 0.1}
    other = {'kind': 'sensor_noise', 'channel': 'z', 'value': 0.1}
    a = FaultInjector(params, [other, n1], seed=1)
    b = FaultInjector(params, [dict(other, start=100.0), n1], seed=1)
    ya = [a.measure(k * 0.004, y0)[1] for k in range(100)]
    yb = [b.measure(k * 0.004, y0)[1] for k in range(100)]
    np.testing.assert_array_equal(ya, yb)
    own = FaultInjector(params, [dict(n1, seed=99)], seed=1)
    own2 = FaultInjector(params, [dict(n1, seed=99)], seed=2)
    np.testing.assert_array_equal([own.measure(0.0, y0)], [own2.measure(0.0, y0)])


def test_freeze_and_dropout_hold_last_value(params):
    inj = FaultInjector(params, [
        {'kind': 'sensor_freeze', 'channel': 'z', 'start': 1.0, 'end': 2.0},
        {'kind': 'sensor_dropout', 'channel': 'yaw', 'start': 1.0, 'end': 2.0},
    ])
    y0 = _state(params)
    inj.measure(0.996, y0)
    assert inj.dropped == ()
    y1 = y0.copy()
    y1[2] += 1.0
    y1[6:10] = rotation.euler_to_quat(rotation.quat_to_euler(y0[6:10]) + [0.1, 0.0, 0.3])
    y = inj.measure(1.0, y1)
    assert y[2] == y0[2]
    eta = rotation.quat_to_euler(y[6:10])
    np.testing.assert_allclose(eta, rotation.quat_to_euler(y0[6:10]) + [0.1, 0, 0],
                               atol=1e-12)
    assert inj.dropped == ('yaw',)
    y = inj.measure(2.0, y1)
    np.testing.assert_array_equal(y, y1)
    assert inj.dropped == ()


def test_dropout_probability(params):
    inj = FaultInjector(params, [{'kind': 'sensor_dropout', 'channel': 'all',
                                  'probability': 0.3}], seed=2)
    rng = np.random.default_rng(0)
    n_drop = 0
    for k in range(2000):
        y0 = _state(params)
        y0[0] = rng.normal()
        inj.measure(k * 0.004, y0)
        n_drop += bool(inj.dropped)
        if inj.dropped:
            assert len(inj.dropped) == 12
    assert n_drop / 2000 == pytest.approx(0.3, abs=4 * np.sqrt(0.3 * 0.7 / 2000))


def test_runtime_commands_add_clear_atomic(params):
    inj = FaultInjector(params, [{'kind': 'loe', 'motor': 1, 'efficiency': 0.9, 'id': 'a'}])
    assert inj.changed(0.0) is True
    assert inj.changed(0.004) is False
    inj.actuate(1.0, CMD)  # latest time seen: 1.0
    ok, msg = inj.command(json.dumps({'op': 'add', 'id': 'b',
                                      'fault': {'kind': 'loe', 'motor': 2,
                                                'efficiency': 0.5}}))
    assert ok, msg
    np.testing.assert_allclose(inj.actuate(1.0, CMD), CMD * [0.9, 0.5, 1, 1])
    ok, msg = inj.command({'op': 'add', 'at': 3.0,
                           'fault': {'kind': 'sensor_bias', 'channel': 'z', 'value': 1.0}})
    assert ok and 'c1' in msg
    assert [f['id'] for f in inj.active(2.0)['faults']] == ['a', 'b']
    assert [f['id'] for f in inj.active(3.0)['faults']] == ['a', 'b', 'c1']
    assert inj.active(3.0)['t'] == 3.0
    assert inj.changed(3.0) is True and inj.changed(3.004) is False
    before = inj.active(10.0)
    bad = [
        '{not json', '[1, 2]', '{"op": "remove", "id": "a"}',
        '{"op": "clear", "id": "zz"}', '{"op": "clear"}',
        '{"op": "add", "fault": {"kind": "loe", "motor": 9, "efficiency": 0.5}}',
        '{"op": "add", "id": "a", "fault": {"kind": "loe", "motor": 1, "efficiency": 0.5}}',
        '{"op": "add", "at": -1, "fault": {"kind": "loe", "motor": 1, "efficiency": 0.5}}',
        '{"op": "add", "fault": {"kind": "loe", "motor": 1, "efficiency": 0.5}, "x": 1}',
        '{"op": "add", "fault": "loe"}',
        '{"op": "add", "at": 5, "fault": {"kind": "loe", "motor": 1, "efficiency": 0.5,'
        ' "end": 4}}',
    ]
    for text in bad:
        ok, msg = inj.command(text)
        assert not ok and msg, text
        assert inj.active(10.0) == before, text
    ok, msg = inj.command('{"op": "add", "fault": {"kind": "loe", "motor": 9, '
                          '"efficiency": 0.5}}')
    assert 'command.fault.motor' in msg
    ok, msg = inj.command({'op': 'clear', 'id': 'b', 'at': 4.0})
    assert ok
    assert [f['id'] for f in inj.active(4.0)['faults']] == ['a', 'c1']
    np.testing.assert_allclose(inj.actuate(3.9, CMD), CMD * [0.9, 0.5, 1, 1])
    ok, _ = inj.command({'op': 'clear', 'id': 'all', 'at': 5.0})
    assert ok and inj.active(5.0)['faults'] == []
    np.testing.assert_array_equal(inj.actuate(5.0, CMD), CMD)


def test_runtime_wind_and_random_fault_deterministic(params):
    def run():
        inj = FaultInjector(params, None, seed=9)
        inj.command({'op': 'add', 'at': 0.0,
                     'fault': {'kind': 'dryden', 'airspeed': 5.0, 'sigma': 1.0}})
        inj.command({'op': 'add', 'at': 0.0,
                     'fault': {'kind': 'sensor_noise', 'channel': 'z', 'value': 0.1}})
        y0 = _state(params)
        return np.array([np.concatenate([inj.wind(k * 0.004), inj.measure(k * 0.004, y0)])
                         for k in range(300)])
    a, b = run(), run()
    np.testing.assert_array_equal(a, b)
    assert np.std(a[:, 0]) > 0.0


def test_constructor_validation(params):
    from aftdo_ros.core.errors import ConfigError
    with pytest.raises(ConfigError, match='seed'):
        FaultInjector(params, None, seed=-1)
    with pytest.raises(ConfigError, match='dt_control'):
        FaultInjector(params, None, dt_control=0.0)
    with pytest.raises(ConfigError, match=r'wind\[0\]\.kind'):
        FaultInjector(params, None, wind_specs=[{'kind': 'loe', 'motor': 1}])
    with pytest.raises(ConfigError, match=r'fault\[0\]\.efficiency'):
        FaultInjector(params, [{'kind': 'loe', 'motor': 1, 'efficiency': 2}])


def test_per_call_cost_is_small(params):
    """A 250 Hz tick (measure + actuate + wind) with a few faults stays far below 4 ms."""
    import time
    inj = FaultInjector(params, [{'kind': 'loe', 'motor': 2, 'efficiency': 0.9},
                                 {'kind': 'sensor_noise', 'channel': 'roll', 'value': 0.01}],
                        [{'kind': 'dryden', 'airspeed': 5.0, 'sigma': 1.0}])
    y0 = _state(params)
    t0 = time.perf_counter()
    for k in range(500):
        t = k * 0.004
        inj.measure(t, y0)
        inj.actuate(t, CMD)
        inj.wind(t)
    per_tick = (time.perf_counter() - t0) / 500
    assert per_tick < 1e-3
