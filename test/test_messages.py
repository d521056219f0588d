"""Round trips numpy -> message -> CDR bytes -> message -> numpy for every converter."""
import math

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message

from aftdo_ros import messages as m
from aftdo_ros import topics


def _cdr(msg):
    return deserialize_message(serialize_message(msg), type(msg))


def _unit_quat(rng):
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def _rot_independent(q):
    from scipy.spatial.transform import Rotation
    return Rotation.from_quat(q).as_matrix()


def test_stamp_round_trip_and_tick_index():
    for k in (0, 1, 499, 500, 12345, 250 * 3600):
        t = m.tick_time(k, 0.004)
        ns = m.stamp_ns(t)
        assert ns == k * 4_000_000
        assert m.from_time(m.to_time(ns)) == ns
        assert m.tick_index(ns, 0.004) == k
        assert m.tick_index(ns + 1, 0.004) == k
        assert m.tick_stamp(k, 0.004) == ns
    # a period that is not a whole number of ns: stamps round k * Tc, indices invert them
    tc = 1.0 / 300.0
    for k in (0, 1, 299, 300, 10 ** 6 + 7):
        assert m.tick_stamp(k, tc) == round(k * tc * 1e9)
        assert m.tick_index(m.tick_stamp(k, tc), tc) == k
    assert m.to_time(1_500_000_001).sec == 1 and m.to_time(1_500_000_001).nanosec == 500_000_001
    assert m.from_time(m.clock(7_000).clock) == 7_000


def test_odometry_round_trip_and_body_twist():
    rng = np.random.default_rng(1)
    for _ in range(20):
        x = np.concatenate([rng.normal(size=6) * 5, _unit_quat(rng), rng.normal(size=3),
                            rng.uniform(300, 900, size=4)])
        msg = _cdr(m.odometry(x, 123_456_789))
        assert msg.header.frame_id == 'odom' and msg.child_frame_id == 'base_link'
        assert m.from_time(msg.header.stamp) == 123_456_789
        lin = msg.twist.twist.linear
        # twist.linear is the body velocity R^T v (scipy rotation as independent check)
        np.testing.assert_allclose([lin.x, lin.y, lin.z], _rot_independent(x[6:10]).T @ x[3:6],
                                   rtol=0, atol=1e-12)
        y = m.state_from_odometry(msg)
        # bit-exact except the world velocity (rotated there and back)
        np.testing.assert_array_equal(y[:3], x[:3])
        np.testing.assert_array_equal(y[6:13], x[6:13])
        np.testing.assert_allclose(y[3:6], x[3:6], rtol=0, atol=1e-14 * max(1.0, np.abs(x).max()))


def test_odometry_round_trip_is_the_offline_odometry_wire():
    """What a node decodes from an Odometry (CDR bytes included) is, bit for bit,
    ``stages.odometry_wire`` (the offline loops' model of the wire), and the velocity
    does differ from the sent one for some states (else the wire would be no test)."""
    from aftdo_ros import serialized as sz
    from aftdo_ros.core import stages as st
    rng = np.random.default_rng(5)
    differs = 0
    for _ in range(200):
        x = np.concatenate([rng.normal(size=6) * 3, _unit_quat(rng), rng.normal(size=3)])
        wired = np.empty(13)
        st.odometry_wire(x, wired)
        got = m.state_from_odometry(_cdr(m.odometry(x, 4_000_000)))
        raw = m.state_from_odometry(sz.odometry_from_cdr(sz.odometry_cdr(x, 4_000_000)))
        np.testing.assert_array_equal(got, wired)
        np.testing.assert_array_equal(raw, wired)
        differs += int(not np.array_equal(wired[3:6], x[3:6]))
    assert differs > 20


def test_odometry_rejects_short_state():
    with pytest.raises(ValueError, match='13'):
        m.odometry(np.zeros(12), 0)


def test_accel_round_trip_exact():
    d = np.array([0.1, -2.0, 9.81, 1e-300, -math.pi, 3.0e7])
    msg = _cdr(m.accel(d, 42))
    assert msg.header.frame_id == 'odom'
    np.testing.assert_array_equal(m.disturbance_from_accel(msg), d)


def test_joint_state_round_trip_and_reorder():
    w = np.array([400.1, 500.2, 600.3, 700.4])
    msg = _cdr(m.joint_state(w, 9))
    assert list(msg.name) == ['motor1', 'motor2', 'motor3', 'motor4']
    np.testing.assert_array_equal(m.speeds_from_joint_state(msg), w)
    msg.name = ['motor4', 'motor3', 'motor2', 'motor1']
    np.testing.assert_array_equal(m.speeds_from_joint_state(msg), w[::-1])
    msg.velocity = [1.0, 2.0]
    with pytest.raises(ValueError, match='4'):
        m.speeds_from_joint_state(msg)
    with pytest.raises(ValueError):
        m.joint_state([1.0, 2.0, 3.0], 0)


def test_reference_round_trip():
    for yaw in (0.0, 0.3, -1.2, 3.0, -3.1):
        p_ref, yaw_back = m.reference_from_pose(_cdr(m.reference([1.0, -2.5, 3.25], yaw, 5)))
        np.testing.assert_array_equal(p_ref, [1.0, -2.5, 3.25])
        assert yaw_back == pytest.approx(yaw, abs=1e-15)


def test_quaternion_thrust_wind_round_trips():
    q = np.array([0.1, -0.2, 0.3, math.sqrt(1 - 0.14)])
    np.testing.assert_array_equal(m.quaternion_from_msg(_cdr(m.quaternion(q, 1))), q)
    tm = _cdr(m.thrust(12.345678901234567, 2))
    assert tm.header.frame_id == 'base_link'
    assert m.thrust_from_msg(tm) == 12.345678901234567
    wm = _cdr(m.wind([1.5, -0.25, 0.0], 3))
    assert wm.header.frame_id == 'odom'
    np.testing.assert_array_equal(m.vector_from_msg(wm), [1.5, -0.25, 0.0])


def test_json_string_and_finiteness():
    msg = _cdr(m.json_string({'t': np.float64(1.5), 'faults': [np.arange(2)]}))
    assert m.json_from_string(msg) == {'t': 1.5, 'faults': [[0, 1]]}
    with pytest.raises(ValueError):
        m.json_string({'x': float('nan')})
    assert m.all_finite(np.zeros(3), None)
    assert not m.all_finite(np.array([0.0, np.inf]))
    assert not m.all_finite(np.zeros(2), np.array([np.nan]))


def test_every_stream_topic_has_a_converter_type():
    made = {
        'sim/odom': m.odometry(np.r_[np.zeros(6), 0, 0, 0, 1, np.zeros(3)], 0),
        'sim/disturbance_true': m.accel(np.zeros(6), 0),
        'sim/rotor_speed': m.joint_state(np.zeros(4), 0),
        'control/reference': m.reference(np.zeros(3), 0.0, 0),
        'control/attitude_setpoint': m.quaternion([0, 0, 0, 1], 0),
        'control/thrust_setpoint': m.thrust(1.0, 0),
        'disturbance/wind': m.wind(np.zeros(3), 0),
        'fault/active': m.json_string({}),
        '/clock': m.clock(0),
    }
    for name, msg in made.items():
        assert isinstance(msg, topics.message_class(topics.get(name)))


def test_measured_odometry_covariance_from_the_noise_spec():
    """sensors/odom's covariances: the scenario's 1-sigma noise, scaled, squared, on the
    diagonal (pose: x y z m^2, rotations rad^2; twist: (m/s)^2, (rad/s)^2); zero for an
    exact (noise-free) run; the message carries them through CDR."""
    from aftdo_ros.core.scenario import load_scenario
    sc = load_scenario('paper_b')
    noise = sc.describe_noise()
    assert noise['enabled']
    pose, twist = m.odometry_covariance(noise)
    s = noise['sigma']
    k = noise['scale']
    want_pose = np.diag([(k * s['position']) ** 2] * 3 + [(k * s['attitude']) ** 2] * 3)
    want_twist = np.diag([(k * s['velocity']) ** 2] * 3 + [(k * s['body_rate']) ** 2] * 3)
    np.testing.assert_array_equal(np.reshape(pose, (6, 6)), want_pose)
    np.testing.assert_array_equal(np.reshape(twist, (6, 6)), want_twist)
    assert pose[0] == pytest.approx(0.005 ** 2) and twist[35] == pytest.approx(0.003 ** 2)
    doubled = m.odometry_covariance(sc.with_benchmark(noise_scale=2.0).describe_noise())
    assert doubled[0][0] == pytest.approx(4 * pose[0])
    assert m.odometry_covariance(sc.with_benchmark(noise_scale=0.0).describe_noise()) == (
        (0.0,) * 36, (0.0,) * 36)
    assert m.odometry_covariance(None) == ((0.0,) * 36, (0.0,) * 36)
    x = np.r_[1.0, 2.0, 3.0, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0, 1.0, 0.01, 0.02, 0.03]
    msg = m.odometry(x, 5, covariance=(pose, twist))
    back = deserialize_message(serialize_message(msg), type(msg))
    assert list(back.pose.covariance) == list(pose)
    assert list(back.twist.covariance) == list(twist)
    assert not any(m.odometry(x, 5).pose.covariance)      # the true state: exact


def test_offline_bag_sensors_odom_carries_the_noise_covariance(tmp_path):
    """The offline bag's sensors/odom has the run's noise covariance, sim/odom none."""
    from aftdo_ros.core.scenario import load_scenario
    from aftdo_ros.core.simulator import simulate
    from aftdo_ros.recording.offline import write_bag
    from graph_util import bag_messages
    res = simulate(load_scenario('paper_b', duration=0.1), 'aftdo')
    write_bag(tmp_path / 'b', res)
    _meta, msgs = bag_messages(tmp_path / 'b')
    pose, twist = m.odometry_covariance(res.info['noise'])
    meas = msgs['/sensors/odom'][0][1]
    assert list(meas.pose.covariance) == list(pose) and pose[0] > 0
    assert list(meas.twist.covariance) == list(twist) and twist[35] > 0
    assert not any(msgs['/sim/odom'][0][1].pose.covariance)
