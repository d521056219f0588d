"""The graph-speed changes keep the bytes: message builders, profiler, side-by-side bench.

The builders of aftdo_ros/messages.py (Python floats once, stamps set in
place) give the same message, every field bit for bit, as the field-by-field
builders they replaced (kept in aftdo_ros/bench/_baseline.py as the baseline
of ``aftdo bench graph --profile --ablate``), and the serialized builders
(``odometry_cdr`` ...) serialize exactly the message of the builder of the
same name, for random values and for the edge cases (-0.0, NaN, inf, huge
and tiny numbers, large stamps).
"""
import array
import math
import re

import numpy as np
import pytest

from aftdo_ros import messages as m
from aftdo_ros import serialized as sz
from aftdo_ros.bench import _baseline, _modes, _profile

EDGE = [0.0, -0.0, math.nan, math.inf, -math.inf, 1e308, -1e-308, 5e-324, 1.0 / 3.0]


def _ser(msg):
    """Every field of a message (or of a serialized one), doubles as their 8 bytes.

    Not the serialized bytes themselves: the serializer leaves its alignment
    padding as it finds it in memory (seen: two serializations of one message
    differing in a padding byte), so the fields are what is compared, bit for bit.
    """
    import struct

    def walk(v):
        if isinstance(v, float):
            return struct.pack('<d', v)
        if hasattr(v, 'get_fields_and_field_types'):
            return tuple((k, walk(getattr(v, k))) for k in v.get_fields_and_field_types())
        if isinstance(v, (list, tuple)) or hasattr(v, 'tolist'):
            return tuple(walk(float(x) if isinstance(x, (float, np.floating)) else x)
                         for x in (v.tolist() if hasattr(v, 'tolist') else v))
        return v
    return (type(msg).__name__, walk(msg))


def _de(data: bytes, like):
    """The fields (:func:`_ser`) of serialized ``data`` of the type of message ``like``."""
    from rclpy.serialization import deserialize_message
    assert isinstance(data, bytes)
    return _ser(deserialize_message(data, type(like)))


def _inputs(rng, n):
    yield rng.standard_normal(n) * 10.0 ** rng.integers(-6, 6)
    for k in range(3):
        yield np.array([EDGE[(i + k) % len(EDGE)] for i in range(n)])


@pytest.mark.parametrize('seed', range(5))
def test_builders_give_the_bytes_of_the_field_by_field_builders(seed):
    rng = np.random.default_rng(seed)
    stamps = [0, 1, 999_999_999, 1_000_000_000, int(rng.integers(0, 2 ** 62))]
    for t_ns in stamps:
        assert _ser(m.clock(t_ns)) == _ser(_baseline.clock(t_ns))
        assert m.to_time(t_ns) == _baseline.to_time(t_ns)
        unit_q = np.r_[rng.standard_normal(6), 0, 0, 0, 1, rng.standard_normal(7)]
        for x in [rng.standard_normal(17), unit_q]:
            assert _ser(m.odometry(x, t_ns)) == _ser(_baseline.odometry(x, t_ns))
        for v in list(_inputs(rng, 6)):
            assert _ser(m.accel(v, t_ns)) == _ser(_baseline.accel(v, t_ns))
        for v in list(_inputs(rng, 4)):
            assert _ser(m.joint_state(v, t_ns)) == _ser(_baseline.joint_state(v, t_ns))
            eff = np.abs(v) if seed % 2 else v
            with np.errstate(invalid='ignore'):
                assert _ser(m.effectiveness_state(eff, t_ns)) == _ser(
                    _baseline.effectiveness_state(eff, t_ns))
            assert _ser(m.quaternion(v, t_ns)) == _ser(_baseline.quaternion(v, t_ns))
        for v in list(_inputs(rng, 3)):
            assert _ser(m.vector3(v, t_ns, 'odom')) == _ser(_baseline.vector3(v, t_ns, 'odom'))
            yaw = float(rng.uniform(-4.0, 4.0))
            assert _ser(m.reference(v, yaw, t_ns)) == _ser(_baseline.reference(v, yaw, t_ns))


def test_profiler_counts_exclusive_time_per_frame():
    prof = _profile.Profiler()

    def inner():
        return prof.call('', 'build', 'odometry', lambda: sum(range(300000)))

    def outer(msg):
        prof.call('', 'publish', 'sim/odom', inner)
        return msg
    assert prof.call('sim_node', 'callback', 'control/motor_cmd', outer, 7) == 7
    rows = {(e['node'], e['kind'], e['key']): e for e in prof.entries()}
    # the innermost frames are counted under the node of the enclosing callback
    assert set(rows) == {('sim_node', 'callback', 'control/motor_cmd'),
                         ('sim_node', 'publish', 'sim/odom'), ('sim_node', 'build', 'odometry')}
    assert all(e['calls'] == 1 for e in rows.values())
    build = rows[('sim_node', 'build', 'odometry')]
    cb = rows[('sim_node', 'callback', 'control/motor_cmd')]
    assert build['wall_s'] > 0 and build['cpu_s'] > 0
    # its own time only, not the nested build (thread CPU: a preemption does not count)
    assert cb['cpu_s'] < build['cpu_s']
    assert prof.window[0] is not None and prof.window[1] is not None


def test_tick_table_per_tick_and_other_threads():
    result = {'run': {'ticks': 100}, 'profiles': {'graph_container': {
        'window_cpu_s': 0.5, 'entries': [
            {'node': 'sim_node', 'kind': 'callback', 'key': 'a', 'calls': 200,
             'wall_s': 0.2, 'cpu_s': 0.1},
            {'node': 'graph_container', 'kind': 'executor', 'key': 'spin_once',
             'calls': 300, 'wall_s': 0.4, 'cpu_s': 0.2}]}}}
    t = _modes.tick_table(result)
    assert t[('sim_node', 'callback', 'a')] == pytest.approx((2.0, 2000.0, 1000.0))
    assert t[('graph_container', 'process', 'all threads')][2] == pytest.approx(5000.0)
    assert t[('graph_container', 'process', 'other threads')][2] == pytest.approx(2000.0)
    # medians over rounds, element-wise
    slow = {'run': {'ticks': 100}, 'profiles': {'graph_container': {
        'window_cpu_s': 0.9, 'entries': [dict(result['profiles']['graph_container']['entries'][0],
                                              wall_s=0.6, cpu_s=0.3)]}}}
    med = _modes.median_table([result, slow, result])
    assert med[('sim_node', 'callback', 'a')] == pytest.approx((2.0, 2000.0, 1000.0))
    assert med[('graph_container', 'process', 'all threads')][0] is None


def test_scenario_at_another_control_rate(tmp_path):
    from aftdo_ros.core.scenario import load_scenario
    path = _modes.scenario_at('paper_b', 500.0, tmp_path)
    sc = load_scenario(path)
    base = load_scenario('paper_b')
    assert sc.control_hz == 500.0 and sc.position_hz == base.position_hz
    assert sc.name == base.name and sc.n_ticks == 2 * base.n_ticks


def _same(data: bytes, msg) -> None:
    assert isinstance(data, bytes)
    assert _de(data, msg) == _ser(msg)


@pytest.mark.parametrize('seed', range(5))
def test_serialized_builders_give_the_messages_of_the_message_builders(seed):
    rng = np.random.default_rng(100 + seed)
    stamps = [0, 1, 999_999_999, 1_000_000_000, 1_797_826_314_652_576_348,
              int(rng.integers(0, 2 ** 31 - 1)) * 1_000_000_000 + 999_999_999]
    for t_ns in stamps:
        _same(sz.clock_cdr(t_ns), m.clock(t_ns))
        unit_q = np.r_[rng.standard_normal(6), 0, 0, 0, 1, rng.standard_normal(7)]
        for x in [rng.standard_normal(17), unit_q, rng.standard_normal(13)]:
            _same(sz.odometry_cdr(x, t_ns), m.odometry(x, t_ns))
            _same(sz.odometry_cdr(x, t_ns, 'map', 'uav1/base_link'),
                  m.odometry(x, t_ns, 'map', 'uav1/base_link'))
            cov = m.odometry_covariance({'scale': 1.5, 'sigma': {
                'position': 0.01, 'velocity': 0.02, 'attitude': 0.003, 'body_rate': 0.004}})
            _same(sz.odometry_cdr(x, t_ns, covariance=cov), m.odometry(x, t_ns, covariance=cov))
            # the estimate's covariance changes per message: every double a template field
            var = (rng.standard_normal(36), rng.standard_normal(36))
            _same(sz.odometry_estimate_cdr(x, t_ns, covariance=var),
                  m.odometry(x, t_ns, covariance=var))
            _same(sz.odometry_estimate_cdr(x, t_ns, 'map', 'uav1/base_link'),
                  m.odometry(x, t_ns, 'map', 'uav1/base_link'))
        for v in list(_inputs(rng, 6)):
            _same(sz.accel_cdr(v, t_ns), m.accel(v, t_ns))
        for v in list(_inputs(rng, 4)):
            _same(sz.joint_state_cdr(v, t_ns), m.joint_state(v, t_ns))
            with np.errstate(invalid='ignore'):
                _same(sz.effectiveness_state_cdr(v, t_ns), m.effectiveness_state(v, t_ns))
            _same(sz.quaternion_cdr(v, t_ns), m.quaternion(v, t_ns))
        for v in list(_inputs(rng, 3)):
            _same(sz.vector3_cdr(v, t_ns, 'odom'), m.vector3(v, t_ns, 'odom'))
            _same(sz.wind_cdr(v, t_ns), m.wind(v, t_ns))
            _same(sz.thrust_cdr(v[2], t_ns), m.thrust(v[2], t_ns))
    with pytest.raises(ValueError, match='at least 13'):
        sz.odometry_cdr(np.zeros(12), 0)
    with pytest.raises(ValueError, match='36 \\+ 36'):
        sz.odometry_estimate_cdr(np.zeros(13), 0, covariance=(np.zeros(36), np.zeros(35)))
    with pytest.raises(ValueError, match='expected 4'):
        sz.joint_state_cdr(np.zeros(3), 0)


def test_serialized_message_reads_back_as_the_message():
    from nav_msgs.msg import Odometry
    from rclpy.serialization import deserialize_message
    x = np.r_[1.0, 2.0, 3.0, 0.1, -0.2, 0.3, 0.0, 0.0, np.sin(0.2), np.cos(0.2), 0.01, 0.02,
              0.03]
    back = deserialize_message(sz.odometry_cdr(x, 4_000_000), Odometry)
    assert m.from_time(back.header.stamp) == 4_000_000
    assert back.header.frame_id == 'odom' and back.child_frame_id == 'base_link'
    np.testing.assert_allclose(m.state_from_odometry(back), x, rtol=0, atol=1e-15)


def test_baselines_put_back_the_message_builders(monkeypatch):
    for name in list(_baseline.BUILDERS) + ['thrust', 'wind']:
        monkeypatch.setattr(m, name, getattr(m, name))     # restored after the test
    for name in _baseline.SERIALIZED:
        monkeypatch.setattr(sz, name, getattr(sz, name))
    x = np.r_[np.zeros(6), 0, 0, 0, 1, np.zeros(7)]
    fast = sz.odometry_cdr(x, 8_000_000)
    _baseline.install('cdr')
    msg = sz.odometry_cdr(x, 8_000_000)
    assert not isinstance(msg, bytes) and _ser(msg) == _de(fast, msg)
    _baseline.install('messages')
    assert m.odometry is _baseline.odometry and sz.odometry_cdr is _baseline.odometry
    want = _baseline.vector3([0.0, 0.0, 2.5], 1, 'base_link')
    assert _ser(sz.thrust_cdr(2.5, 1)) == _ser(want)


@pytest.mark.parametrize('frames', [('odom', 'base_link'), ('', ''), ('a', 'uav1/base_link_x'),
                                    ('abc', 'ab'), ('abcd', 'abcdefg'), ('map', 'é/base')])
def test_odometry_reader_gives_what_rclpy_deserializes(frames):
    from nav_msgs.msg import Odometry
    from rclpy.serialization import deserialize_message, serialize_message
    rng = np.random.default_rng(len(frames[0]) * 7 + len(frames[1]))
    for k in range(30):
        edge = np.array([EDGE[(i + k) % len(EDGE)] for i in range(13)])
        x = rng.standard_normal(13) if k % 3 else edge
        msg = m.odometry(x, int(rng.integers(0, 2 ** 31 - 1)) * 1_000_000_000 + k, *frames)
        msg.pose.covariance = rng.standard_normal(36)
        msg.twist.covariance = rng.standard_normal(36)
        data = bytes(serialize_message(msg))
        got = sz.odometry_from_cdr(data)
        assert isinstance(got, Odometry)
        assert _ser(got) == _ser(deserialize_message(data, Odometry)) == _ser(msg)
    # what the nodes publish reads back too
    data = sz.odometry_cdr(x, 12_000_000, *frames)
    assert _ser(sz.odometry_from_cdr(data)) == _ser(m.odometry(x, 12_000_000, *frames))
    assert sz.FAST_READERS['nav_msgs/msg/Odometry'] == 'odometry_view_from_cdr'


def _stream_cases(rng):
    """JointState / AccelStamped / Vector3Stamped messages with varied lengths and values."""
    from geometry_msgs.msg import AccelStamped, Vector3Stamped
    from sensor_msgs.msg import JointState
    out = []
    for k in range(24):
        edge = [EDGE[(i + k) % len(EDGE)] for i in range(6)]
        vals = list(rng.standard_normal(6)) if k % 3 else edge
        frame = ['', 'a', 'base_link', 'abcd', 'é/x', 'world'][k % 6]
        stamp = (int(rng.integers(0, 2 ** 31 - 1)), int(rng.integers(0, 10 ** 9)))
        js = JointState()
        js.header.frame_id = frame
        js.header.stamp.sec, js.header.stamp.nanosec = stamp
        n = k % 5
        js.name = [f'motor{i + 1}' + 'x' * (k % 3) for i in range(k % 6)]
        js.position = vals[:(k + 1) % 4]
        js.velocity = (vals + vals)[:n] if k != 7 else []
        js.effort = vals[:k % 3]
        acc = AccelStamped()
        acc.header = js.header
        a = acc.accel
        a.linear.x, a.linear.y, a.linear.z, a.angular.x, a.angular.y, a.angular.z = vals
        vec = Vector3Stamped()
        vec.header = js.header
        vec.vector.x, vec.vector.y, vec.vector.z = vals[:3]
        out += [js, acc, vec]
    return out


def test_stream_views_have_every_field_rclpy_deserializes():
    """The views of the other raw streams (FAST_READERS: JointState, AccelStamped,
    Vector3Stamped) have every field of the message bit for bit, what the nodes read of
    them is the message's, and a malformed JointState is rejected the same way."""
    from rclpy.serialization import deserialize_message, serialize_message
    readers = {'JointState': sz.joint_state_view_from_cdr, 'AccelStamped': sz.accel_view_from_cdr,
               'Vector3Stamped': sz.vector3_view_from_cdr}
    for msg in _stream_cases(np.random.default_rng(3)):
        data = bytes(serialize_message(msg))
        view = readers[type(msg).__name__](data)
        ref = deserialize_message(data, type(msg))
        assert _fields_as(view, ref) == _ser(ref) == _ser(msg)
        assert m.from_time(view.header.stamp) == m.from_time(ref.header.stamp)
        if type(msg).__name__ == 'JointState':
            try:
                want = m.speeds_from_joint_state(ref)
            except ValueError as exc:
                with pytest.raises(ValueError, match=re.escape(str(exc))):
                    m.speeds_from_joint_state(view)
            else:
                np.testing.assert_array_equal(m.speeds_from_joint_state(view), want)
        elif type(msg).__name__ == 'AccelStamped':
            np.testing.assert_array_equal(m.disturbance_from_accel(view),
                                          m.disturbance_from_accel(ref))
        else:
            np.testing.assert_array_equal(m.vector_from_msg(view), m.vector_from_msg(ref))
            np.testing.assert_array_equal(m.thrust_from_msg(view), m.thrust_from_msg(ref))
    # what the nodes publish reads back
    w = np.array([400.0, 401.5, 0.0, 1e-300])
    js = sz.joint_state_view_from_cdr(sz.joint_state_cdr(w, 5_000_000))
    np.testing.assert_array_equal(m.speeds_from_joint_state(js), w)
    assert m.from_time(js.header.stamp) == 5_000_000
    d = np.arange(6.0) / 3.0
    np.testing.assert_array_equal(
        m.disturbance_from_accel(sz.accel_view_from_cdr(sz.accel_cdr(d, 7))), d)
    assert m.thrust_from_msg(sz.vector3_view_from_cdr(sz.thrust_cdr(2.5, 9))) == 2.5
    assert set(sz.FAST_READERS) == {'nav_msgs/msg/Odometry', 'sensor_msgs/msg/JointState',
                                    'geometry_msgs/msg/AccelStamped',
                                    'geometry_msgs/msg/Vector3Stamped'}


def _fields_as(view, like):
    """:func:`_ser` of ``view`` read through the fields of message ``like`` (its attributes)."""
    import struct

    def walk(v, ref):
        if hasattr(ref, 'get_fields_and_field_types'):
            return tuple((k, walk(getattr(v, k), getattr(ref, k)))
                         for k in ref.get_fields_and_field_types())
        if isinstance(ref, float):
            assert isinstance(v, float), v
            return struct.pack('<d', v)
        if isinstance(ref, np.ndarray):
            assert isinstance(v, np.ndarray) and v.dtype == ref.dtype, v
            return tuple(struct.pack('<d', x) for x in v.tolist())
        if isinstance(ref, array.array):
            assert isinstance(v, array.array) and v.typecode == ref.typecode, v
            return tuple(struct.pack('<d', x) for x in v.tolist())
        if isinstance(ref, list):
            assert isinstance(v, list) and v == ref, (v, ref)
            return tuple(v)
        assert type(v) is type(ref), (v, ref)
        return v
    return (type(like).__name__, walk(view, like))


@pytest.mark.parametrize('frames', [('odom', 'base_link'), ('', ''), ('a', 'uav1/base_link_x'),
                                    ('abcd', 'abcdefg'), ('map', 'é/base')])
def test_odometry_view_has_every_field_rclpy_deserializes(frames):
    """The view the graph nodes read (FAST_READERS) has the message's every field, bit for
    bit, and the measured state and stamp the nodes take from it are the message's."""
    from nav_msgs.msg import Odometry
    from rclpy.serialization import deserialize_message, serialize_message
    rng = np.random.default_rng(len(frames[0]) * 5 + len(frames[1]))
    for k in range(30):
        edge = np.array([EDGE[(i + k) % len(EDGE)] for i in range(13)])
        x = rng.standard_normal(13) if k % 3 else edge
        msg = m.odometry(x, int(rng.integers(0, 2 ** 31 - 1)) * 1_000_000_000 + k, *frames)
        msg.pose.covariance = rng.standard_normal(36)
        msg.twist.covariance = rng.standard_normal(36)
        data = bytes(serialize_message(msg))
        view = sz.odometry_view_from_cdr(data)
        ref = deserialize_message(data, Odometry)
        assert _fields_as(view, ref) == _ser(ref) == _ser(msg)
        np.testing.assert_array_equal(m.state_from_odometry(view), m.state_from_odometry(ref))
        assert m.from_time(view.header.stamp) == m.from_time(ref.header.stamp)
    data = sz.odometry_cdr(x, 12_000_000, *frames)
    assert _fields_as(sz.odometry_view_from_cdr(data), m.odometry(x, 12_000_000, *frames)) \
        == _ser(m.odometry(x, 12_000_000, *frames))


def test_serialized_messages_are_exactly_as_long_as_the_message():
    """A strict reader (rosbags: no trailing bytes past the last field's padding) takes
    every serialized builder's bytes: ``serialize_message`` pads a JointState by 4 bytes
    that ``publish`` does not send, and the recorder's bag must hold what is sent."""
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.LATEST)
    w = np.array([1.0, 2.0, 3.0, 4.0])
    x = np.r_[np.zeros(6), 0.0, 0.0, 0.0, 1.0, np.zeros(3)]
    cases = [(sz.joint_state_cdr(w, 5), 'sensor_msgs/msg/JointState', 128),
             (sz.effectiveness_state_cdr(w, 5), 'sensor_msgs/msg/JointState', 160),
             (sz.odometry_cdr(x, 5), 'nav_msgs/msg/Odometry', 724),
             (sz.odometry_estimate_cdr(x, 5, covariance=(np.eye(6), 2 * np.eye(6))),
              'nav_msgs/msg/Odometry', 724),
             (sz.accel_cdr(x[:6], 5), 'geometry_msgs/msg/AccelStamped', 76),
             (sz.wind_cdr(w[:3], 5), 'geometry_msgs/msg/Vector3Stamped', 52),
             (sz.thrust_cdr(2.0, 5), 'geometry_msgs/msg/Vector3Stamped', 52),
             (sz.quaternion_cdr(w, 5), 'geometry_msgs/msg/QuaternionStamped', 60),
             (sz.clock_cdr(5), 'rosgraph_msgs/msg/Clock', 12)]
    for data, type_name, size in cases:
        assert len(data) == size, type_name
        msg = store.deserialize_cdr(data, type_name)
        stamp = msg.clock if type_name.endswith('Clock') else msg.header.stamp
        assert (stamp.sec, stamp.nanosec) == (0, 5), type_name
    assert list(store.deserialize_cdr(cases[0][0], cases[0][1]).velocity) == [1.0, 2.0, 3.0, 4.0]


def test_tf_template_gives_the_tf_message_of_the_transforms():
    """``frames.tf_cdr`` (the live /tf of sim_node and fault_injector_node): the fields of
    the TFMessage of ``frames.transform`` bit for bit, one or five transforms, each stamped."""
    from aftdo_ros.nodes import frames as fr
    if not fr.tf_available():
        pytest.skip('tf2_msgs not built (scripts/build_tf2_msgs.sh)')
    from rclpy.serialization import deserialize_message
    rng = np.random.default_rng(11)
    cases = [[('odom', 'base_link')], [('uav2/odom', 'uav2/base_link_measured')],
             [('odom', 'base_link')] + [(f'arm_{i}', f'rotor_{i}') for i in range(1, 5)]]
    for k in range(12):
        frames = cases[k % 3]
        t_ns = int(rng.integers(0, 2 ** 31 - 1)) * 1_000_000_000 + k
        vals = [EDGE[(i + k) % len(EDGE)] if k % 4 == 0 else float(v)
                for i, v in enumerate(rng.standard_normal(7 * len(frames)))]
        data = fr.tf_cdr(frames, t_ns, vals)
        want = fr.TFMessage(transforms=[
            fr.transform(p, c, t_ns, vals[7 * i:7 * i + 3], vals[7 * i + 3:7 * i + 7])
            for i, (p, c) in enumerate(frames)])
        assert _de(data, want) == _ser(want)
        back = deserialize_message(data, fr.TFMessage)
        assert [m.from_time(t.header.stamp) for t in back.transforms] == [t_ns] * len(frames)


def test_a_closed_probe_leaves_the_graph(monkeypatch):
    """``Probe.close`` takes the probe's node and subscriptions out of the DDS graph.

    A probe left matched (its executor alive) is one more reliable reader of
    every later run's ``sim/odom`` and ``control/motor_cmd`` in the domain:
    ``aftdo bench graph --modes`` runs a dozen graphs in one domain, and its
    realtime figures fell with every earlier run (500 Hz at a real-time
    factor of 0.1).
    """
    import time

    import rclpy
    from rclpy.node import Node

    from aftdo_ros.bench._probe import Probe
    from aftdo_ros.utils import fresh_domain_id
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    monkeypatch.setenv('ROS_DOMAIN_ID', str(fresh_domain_id()))
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    scan = Node('probe_scan', context=ctx)

    def readers(n, timeout=10.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            have = len(scan.get_subscriptions_info_by_topic('/sim/odom'))
            if have == n:
                return have
            time.sleep(0.05)
        return have
    try:
        for _ in range(2):
            probe = Probe(['sim/odom', 'control/motor_cmd'])
            assert readers(1) == 1
            probe.close()
            assert readers(0) == 0
            assert 'aftdo_probe' not in scan.get_node_names()
    finally:
        scan.destroy_node()
        rclpy.shutdown(context=ctx)
