"""What a ROS 2 user types: whole numbers for doubles, a bare sim_node, node names, QoS choice.

Nodes are constructed in this process (no spinning), as in test_nodes.py. The
overrides are built the way ``--ros-args -p duration:=3`` arrives: rcl parses
``3`` as an INTEGER parameter value.
"""
import json

import pytest
from rclpy.parameter import Parameter
from rclpy.qos import ReliabilityPolicy
from std_msgs.msg import String

from aftdo_ros import topics
from aftdo_ros.core.errors import ConfigError
from aftdo_ros.nodes.fault_injector_node import FaultInjectorNode
from aftdo_ros.nodes.observer_node import ObserverNode
from aftdo_ros.nodes.recorder_node import RecorderNode
from node_util import make_node, NODE_CLASSES


def _make(cls, ctx, **params):
    return make_node(cls, ctx, **params)


def _double_names(node):
    return [name for name, p in node._parameters.items()
            if p.type_ == Parameter.Type.DOUBLE]


def _whole_number_in_range(node, name, wanted=3):
    """``wanted``, or the whole number of the declared range nearest to it (None: none)."""
    import math
    rng = node.describe_parameter(name).floating_point_range
    if not rng:
        return wanted
    lo, hi = math.ceil(rng[0].from_value), math.floor(rng[0].to_value)
    return None if lo > hi else min(max(wanted, lo), hi)


@pytest.mark.parametrize('cls', NODE_CLASSES, ids=lambda c: c.__name__)
def test_every_double_parameter_takes_a_whole_number(ctx, cls):
    probe, _ = _make(cls, ctx, scenario='paper_b')
    # 3, or a whole number inside the declared range (gains.a: 0.01..0.99 holds none)
    doubles = {n: _whole_number_in_range(probe, n) for n in _double_names(probe)
               if n != 'use_sim_time'}
    doubles = {n: v for n, v in doubles.items() if v is not None}
    probe.destroy_node()
    assert 'duration' in doubles and 'input_timeout_s' in doubles
    assert doubles['duration'] == 3
    node, _ = _make(cls, ctx, scenario='paper_b', **doubles)
    try:
        for name, value in doubles.items():
            p = node.get_parameter(name)
            assert p.type_ == Parameter.Type.DOUBLE and p.value == float(value), name
        assert node.scenario.duration == 3.0
        # at runtime too (ros2 param set /node input_timeout_s 1), ranges still enforced
        res = node.set_parameters([Parameter('input_timeout_s', value=1)])[0]
        assert res.successful, res.reason
        assert node.input_timeout_s == 1.0
        assert node.get_parameter('input_timeout_s').type_ == Parameter.Type.DOUBLE
        res = node.set_parameters([Parameter('input_timeout_s', value=10 ** 6)])[0]
        assert not res.successful
        assert node.input_timeout_s == 1.0
    finally:
        node.destroy_node()


def test_recorder_doubles_take_whole_numbers_and_name_matches_executable(ctx, tmp_path):
    node = RecorderNode(context=ctx, parameter_overrides=[
        Parameter('output', value=str(tmp_path / 'bag')), Parameter('split_duration', value=60),
        Parameter('flush_period', value=2)])
    try:
        assert node.get_name() == 'recorder_node'
        assert node.get_parameter('split_duration').value == 60.0
        assert node.get_parameter('flush_period').type_ == Parameter.Type.DOUBLE
        assert node.tf is True
    finally:
        node.finish()
        node.destroy_node()


@pytest.mark.parametrize('cls', NODE_CLASSES, ids=lambda c: c.__name__)
def test_bare_node_flies_the_default_scenario_and_is_named_after_its_executable(ctx, cls):
    node, _ = _make(cls, ctx)
    try:
        assert node.get_parameter('scenario').value == 'paper_b'
        assert node.scenario.name == 'paper_b'
        module = cls.__module__.rsplit('.', 1)[-1]
        assert node.get_name() == module
    finally:
        node.destroy_node()


def test_sensor_qos_best_effort_subscriptions_and_bad_value(ctx):
    node, _ = _make(ObserverNode, ctx, sensor_qos='best_effort')
    try:
        rel = {s.topic_name: s.qos_profile.reliability for s in node._subs}
        # the measurement: estimator/odom with the default (shared) estimator
        assert node.y_topic.name == 'estimator/odom'
        assert rel['/estimator/odom'] == ReliabilityPolicy.BEST_EFFORT
        assert rel['/control/motor_cmd'] == ReliabilityPolicy.BEST_EFFORT
    finally:
        node.destroy_node()
    node, _ = _make(ObserverNode, ctx)
    try:
        rel = {s.topic_name: s.qos_profile.reliability for s in node._subs}
        assert rel['/estimator/odom'] == ReliabilityPolicy.RELIABLE
    finally:
        node.destroy_node()
    node, _ = _make(ObserverNode, ctx, sensor_qos='best_effort', estimator='none')
    try:
        rel = {s.topic_name: s.qos_profile.reliability for s in node._subs}
        assert rel['/sensors/odom'] == ReliabilityPolicy.BEST_EFFORT
    finally:
        node.destroy_node()
    with pytest.raises(ConfigError, match='sensor_qos'):
        _make(ObserverNode, ctx, sensor_qos='sometimes')


def test_fault_status_time_has_no_float_noise_and_diagnostics_list_active_faults(ctx):
    node, sent = _make(FaultInjectorNode, ctx)
    try:
        node.t = 14043 * 0.004      # 56.172000000000004 as a float product
        assert repr(node.t) == '56.172000000000004'
        node._on_command(String(data=json.dumps(
            {'op': 'add', 'id': 'm1', 'fault': {'kind': 'loe', 'motor': 2, 'efficiency': 0.5}})))
        status = [json.loads(msg.data) for name, msg in sent if name == 'fault/status']
        assert status[-1]['ok'] and status[-1]['t'] == 56.172
        text = [msg.data for name, msg in sent if name == 'fault/status'][-1]
        assert '"t":56.172,' in text
        node.publish_diagnostics()
        arrays = [msg for name, msg in sent if name == topics.DIAGNOSTICS.name]
        assert len(arrays) == 1
        st = arrays[0].status[0]
        assert st.name == '/fault_injector_node' and st.hardware_id == 'aftdo_ros'
        values = {kv.key: kv.value for kv in st.values}
        active = node.stage.active(node.t)['faults']   # paper_b's schedule + m1
        assert values['active_fault_count'] == str(len(active)) and len(active) >= 2
        assert 'm1:loe(2)' in values['active_faults'].split(', ')
        assert values['mode'] == 'lockstep'
    finally:
        node.destroy_node()


def test_realtime_consumer_holds_inputs_until_run_info_gives_the_epoch(ctx):
    import numpy as np
    from aftdo_ros import messages as m
    node, sent = _make(ObserverNode, ctx, mode='realtime')
    try:
        assert node.epoch_ns is None
        epoch = 1_797_000_000_000_000_000          # ROS clock at tick 0, ns
        sub = [s for s in node._subs if s.topic_name == '/' + node.y_topic.name][0]
        x = np.zeros(13)
        x[2], x[9] = 5.0, 1.0
        for k in range(3):
            sub.callback(m.odometry(x, epoch + k * 4_000_000))
        assert [n for n, _ in sent if n == 'observer/disturbance'] == []
        node._on_run_info(String(data=json.dumps({'stamp_epoch_ns': epoch})))
        out = [msg for n, msg in sent if n == 'observer/disturbance']
        assert [m.from_time(o.header.stamp) for o in out] == [epoch + k * 4_000_000
                                                              for k in range(3)]
        assert node.tick_of(epoch + 8_000_000) == 2
        assert node.t_of(epoch + 8_000_000) == 2 * 0.004
        assert node.tick_stamp(5) == epoch + 20_000_000
    finally:
        node.destroy_node()


def test_lockstep_stamps_are_sim_time(ctx):
    node, _ = _make(ObserverNode, ctx)
    try:
        assert node.epoch_ns == 0 and node.tick_stamp(5) == 20_000_000
    finally:
        node.destroy_node()
