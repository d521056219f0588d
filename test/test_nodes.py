"""Node adapters in-process: parameters, runtime validation, message -> stage -> message.

The nodes are constructed in this process (no spinning); their callbacks are
called directly with messages and their publishes captured, and the outputs
are compared with the pipeline stages called independently on the same inputs.
"""
import json
import math
import signal
import time

import numpy as np
import pytest
from rclpy.parameter import Parameter

from aftdo_ros import messages as m
from aftdo_ros.core.errors import ConfigError
from aftdo_ros.core.scenario import load_scenario
from aftdo_ros.nodes.attitude_node import AttitudeNode
from aftdo_ros.nodes.inbox import Inbox
from aftdo_ros.nodes.fault_injector_node import FaultInjectorNode
from aftdo_ros.nodes.observer_node import ObserverNode
from aftdo_ros.nodes.position_node import PositionNode
from aftdo_ros.nodes.sim_node import SimNode
from node_util import make_node, NODE_CLASSES

STRUCTURAL = ('scenario', 'mode', 'controller', 'observer', 'seed', 'duration', 'executor',
              'stats_file')
GRAPH_DEFAULTS = {'scenario': 'paper_b', 'mode': 'lockstep', 'controller': 'aftdo'}


def _make(cls, ctx, **params):
    return make_node(cls, ctx, GRAPH_DEFAULTS, **params)


@pytest.fixture(scope='module')
def scenario():
    return load_scenario('paper_b')


def test_nodes_share_one_process_and_leave_it_alone(ctx):
    """Composition: the five graph nodes built in one process and spun on one executor.

    Their constructors install no signal handler, arm no process timer and do
    not end the process (that is :mod:`aftdo_ros.nodes.process`'s job).
    """
    from rclpy.executors import SingleThreadedExecutor
    sigs = (signal.SIGINT, signal.SIGTERM, signal.SIGALRM)
    before = [signal.getsignal(s) for s in sigs]
    # pytest-timeout may run an ITIMER_REAL of its own: the nodes must not touch it
    timer_left, timer_interval = signal.getitimer(signal.ITIMER_REAL)
    timer_end = time.monotonic() + timer_left
    nodes = []
    executor = SingleThreadedExecutor(context=ctx)
    try:
        for cls in NODE_CLASSES:
            node, _sent = _make(cls, ctx)
            nodes.append(node)
            executor.add_node(node)
        for _ in range(3):
            executor.spin_once(timeout_sec=0.01)
            for node in nodes:
                node.run_step()
        assert [signal.getsignal(s) for s in sigs] == before
        left, interval = signal.getitimer(signal.ITIMER_REAL)
        assert interval == timer_interval
        if timer_left == 0.0:
            assert left == 0.0
        else:
            assert abs(time.monotonic() + left - timer_end) < 0.5
        assert sorted(n.get_name() for n in nodes) == sorted(
            ['sim_node', 'fault_injector_node', 'estimator_node', 'observer_node',
             'position_node', 'attitude_node'])
        assert not any(n.done for n in nodes)
    finally:
        for node in nodes:
            executor.remove_node(node)
            node.destroy_node()
        executor.shutdown()


@pytest.mark.parametrize('cls', NODE_CLASSES, ids=lambda c: c.__name__)
def test_parameters_have_descriptors_and_structure_is_read_only(ctx, cls):
    node, _sent = _make(cls, ctx)
    try:
        for name in STRUCTURAL + ('input_timeout_s', 'optional_timeout_s', 'stale_periods'):
            desc = node.describe_parameter(name)
            assert desc.description, name
            assert desc.read_only == (name in STRUCTURAL), name
        assert node.describe_parameter('input_timeout_s').floating_point_range[0].to_value > 0
        assert node.describe_parameter('stale_periods').integer_range[0].from_value == 1
        # read-only parameters refuse runtime changes
        res = node.set_parameters([Parameter('scenario', value='paper_a')])[0]
        assert not res.successful
        assert node.get_parameter('scenario').value == 'paper_b'
        # runtime tunables: validated (range, finiteness), applied when valid
        for bad in (float('nan'), -1.0, 1e9):
            res = node.set_parameters([Parameter('input_timeout_s', value=bad)])[0]
            assert not res.successful and res.reason, bad
        assert node.input_timeout_s == 2.0
        res = node.set_parameters([Parameter('input_timeout_s', value=0.5)])[0]
        assert res.successful and node.input_timeout_s == 0.5
    finally:
        node.destroy_node()


def test_sim_node_hold_s_validated(ctx):
    node, _sent = _make(SimNode, ctx)
    try:
        assert not node.set_parameters([Parameter('hold_s', value=-0.5)])[0].successful
        assert node.set_parameters([Parameter('hold_s', value=1.0)])[0].successful
        assert node.n_ticks == 5000 and node.tc_ns == 4_000_000
    finally:
        node.destroy_node()


@pytest.mark.parametrize('key,value', [('mode', 'warp'), ('controller', 'lqr'),
                                       ('observer', 'kalman')])
def test_bad_structural_parameter_raises_config_error_naming_it(ctx, key, value):
    with pytest.raises(ConfigError, match=key):
        _make(ObserverNode, ctx, **{key: value})


def test_empty_scenario_refused(ctx):
    with pytest.raises(ConfigError, match='scenario'):
        _make(PositionNode, ctx, scenario='')


def test_injector_adapter_matches_stage_and_rejects_bad_input(ctx, scenario):
    from aftdo_ros.core.pipeline import InjectorStage
    node, sent = _make(FaultInjectorNode, ctx)
    ref = InjectorStage(scenario)
    try:
        x = scenario.initial_state()
        for k in (0, 2125, 2126):        # 2125 * 4 ms = 8.5 s: the scheduled faults start
            t = k * 0.004
            sent.clear()
            node._on_odom(m.odometry(x, k * 4_000_000))
            y_ref = ref.measure(t, x[:13])
            (name, msg), *rest = sent
            assert name == 'sensors/odom'
            np.testing.assert_allclose(m.state_from_odometry(msg), y_ref, rtol=0, atol=1e-12)
            cmd = np.array([600.0, 610.0, 620.0, 630.0])
            sent.clear()
            node._on_cmd(m.joint_state(cmd, k * 4_000_000))
            assert [s[0] for s in sent] == ['sim/motor_cmd', 'disturbance/wind']
            np.testing.assert_array_equal(m.speeds_from_joint_state(sent[0][1]),
                                          ref.actuate(t, cmd))
            np.testing.assert_array_equal(m.vector_from_msg(sent[1][1]), ref.wind(t))
        # the roll-rate bias of scenario B is on after 8.5 s, motors 2, 3 at 90 %; the
        # node's measurement carries the scenario's seeded noise on top of it
        y0 = InjectorStage(scenario.with_benchmark(noise_scale=0.0)).measure(t, x[:13])
        assert y0[10] - x[10] == pytest.approx(0.05)
        assert 0.0 < abs(y_ref[10] - y0[10]) < 5 * 0.003
        assert 0.0 < abs(y_ref[2] - y0[2]) < 5 * 0.005
        np.testing.assert_allclose(m.speeds_from_joint_state(sent[0][1]) / cmd,
                                   [1.0, 0.9, 0.9, 1.0])
        # NaN/inf in a control message: dropped, counted, nothing published
        sent.clear()
        node._on_cmd(m.joint_state([600.0, math.nan, 600.0, 600.0], 0))
        node._on_odom(m.odometry(np.r_[x[:12], math.inf], 0))
        assert sent == []
        assert node.rejected == {'control/motor_cmd': 1, 'sim/odom': 1}
        # bad fault commands: refused on fault/status, active set unchanged
        before = node.stage.active(node.t)
        from std_msgs.msg import String
        for text in ('{', '{"op": "add", "fault": {"kind": "loe", "motor": 9, '
                     '"efficiency": 0.5}}', '{"op": "add", "fault": {"kind": "loe", '
                     '"motor": 1, "efficiency": NaN}}'):
            sent.clear()
            node._on_command(String(data=text))
            assert [s[0] for s in sent] == ['fault/status']
            status = json.loads(sent[0][1].data)
            assert status['ok'] is False and status['request'] == text
        assert node.stage.active(node.t) == before
        sent.clear()
        node._on_command(String(data='{"op": "add", "id": "user1", "fault": {"kind": "loe", '
                                     '"motor": 4, "efficiency": 0.5}}'))
        assert [s[0] for s in sent] == ['fault/status', 'fault/active']
        assert json.loads(sent[0][1].data)['ok'] is True
        assert json.loads(sent[0][1].data)['id'] == 'user1'
    finally:
        node.destroy_node()


def test_observer_position_attitude_adapters_match_stages(ctx, scenario):
    from aftdo_ros.core.pipeline import AttitudeStage, ObserverStage, PositionStage
    obs, obs_sent = _make(ObserverNode, ctx)
    pos, pos_sent = _make(PositionNode, ctx)
    att, att_sent = _make(AttitudeNode, ctx)
    r_obs = ObserverStage(scenario, 'aftdo')
    r_pos = PositionStage(scenario, 'aftdo')
    r_att = AttitudeStage(scenario, 'aftdo')
    try:
        x = scenario.initial_state()
        x[2] += 0.1
        y = x[:13]
        hover = np.full(4, scenario.params.hover_speed)
        cmd_prev = hover
        for k in range(3):
            t_ns = k * 4_000_000
            t = k * 0.004
            odom = m.odometry(y, t_ns)
            y_msg = m.state_from_odometry(odom)
            # observer: tick k uses the command of tick k-1 (hover before tick 0)
            obs._on_y(odom)
            if k == 0:
                assert [s[0] for s in obs_sent] == ['observer/effectiveness',
                                                    'observer/disturbance']
            d_ref = r_obs.update(t, y_msg, cmd_prev)
            d_msg = obs_sent[-1][1]
            np.testing.assert_array_equal(m.disturbance_from_accel(d_msg), d_ref)
            np.testing.assert_array_equal(np.array(obs_sent[-2][1].position),
                                          r_obs.effectiveness)
            # position (tick 0 only is a position tick here) waits for d_hat(t_k)
            pos.measurement.on_sensors(odom)
            if k == 0:
                assert pos_sent == [] and pos.pending
                pos.dhat.on_message(d_msg)
                names = [s[0] for s in pos_sent]
                assert names == ['control/reference', 'control/attitude_setpoint',
                                 'control/thrust_setpoint']
                q_ref, f_ref = r_pos.update(t, y_msg, d_ref)
                np.testing.assert_array_equal(m.quaternion_from_msg(pos_sent[1][1]), q_ref)
                assert m.thrust_from_msg(pos_sent[2][1]) == f_ref
            else:
                assert len(pos_sent) == 3
            # attitude: needs y, d_hat(t_k) and, on position ticks, the setpoints
            att.measurement.on_sensors(odom)
            att.dhat.on_message(d_msg)
            if k == 0:
                assert att_sent == []
                att.setpoints.on_attitude(pos_sent[1][1])
                att.setpoints.on_thrust(pos_sent[2][1])
            cmd_ref = r_att.update(t, y_msg, d_ref, q_ref, f_ref)
            assert att_sent[-1][0] == 'control/motor_cmd'
            cmd = m.speeds_from_joint_state(att_sent[-1][1])
            np.testing.assert_array_equal(cmd, cmd_ref)
            assert len(att_sent) == k + 1
            obs.command.on_message(att_sent[-1][1])
            cmd_prev = cmd
    finally:
        for n in (obs, pos, att):
            n.destroy_node()


def test_attitude_lockstep_timeouts_degrade(ctx, scenario):
    att, sent = _make(AttitudeNode, ctx, optional_timeout_s=0.0, input_timeout_s=0.01,
                      start_timeout_s=0.01)
    try:
        y = scenario.initial_state()[:13]
        att.measurement.on_sensors(m.odometry(y, 0))
        assert sent == [] and att.missing(0)
        time.sleep(0.02)
        att.poll()          # setpoints of the position tick timed out: no setpoint yet
        assert sent == [] and att.events.get('no_setpoint') == 1
        att.setpoints.on_attitude(m.quaternion([0.0, 0.0, 0.0, 1.0], 4_000_000 * 5))
        att.setpoints.on_thrust(m.thrust(scenario.params.weight, 4_000_000 * 5))
        att.measurement.on_sensors(m.odometry(y, 4_000_000 * 5))
        time.sleep(0.001)
        att.poll()          # d_hat missing -> proceeds without compensation, marks it stale
        assert [s[0] for s in sent] == ['control/motor_cmd']
        assert att.dhat.stale and att.events.get('dhat_stale') == 1
        att.measurement.on_sensors(m.odometry(y, 4_000_000 * 6))   # stale: no waiting any more
        assert len(sent) == 2
        att.dhat.on_message(m.accel(np.zeros(6), 4_000_000 * 7))
        assert not att.dhat.stale
    finally:
        att.destroy_node()


def test_tick_0_waits_the_start_up_bound_not_the_input_timeout(ctx, scenario):
    """Lockstep tick 0 waits ``start_timeout_s`` for its inputs, later ticks
    ``input_timeout_s``: a slow start-up (first callbacks) is no timeout."""
    att, sent = _make(AttitudeNode, ctx, input_timeout_s=0.01, start_timeout_s=0.3)
    try:
        y = scenario.initial_state()[:13]
        att.measurement.on_sensors(m.odometry(y, 0))
        time.sleep(0.05)
        att.poll()
        assert sent == [] and att.events == {} and att.missing(0)
        time.sleep(0.3)
        att.poll()
        assert att.events.get('no_setpoint') == 1, att.events
        assert any(k.startswith('timeout_') for k in att.events), att.events
    finally:
        att.destroy_node()
    sim, sent = _make(SimNode, ctx, input_timeout_s=0.01, start_timeout_s=0.3)
    try:
        sim._start()
        assert [t for t, _m in sent].count('sim/odom') == 1
        time.sleep(0.05)
        sim.poll()
        assert sim.k == 0 and sim.events == {}
        time.sleep(0.3)
        sim.poll()
        assert sim.k == 1 and sim.events == {'start_timeout': 1}, sim.events
        for key, value in sim.last.items():   # tick 1's inputs: commands back
            sim.inbox[key].put(sim.tick_stamp(1), value.copy())
        sim._on_input()
        assert sim.k == 2 and not sim.inputs_stale
        time.sleep(0.05)                       # tick 2 waits input_timeout_s only
        sim.poll()
        assert sim.k == 3 and sim.events == {'start_timeout': 1, 'input_timeout': 1}
    finally:
        sim.destroy_node()


def test_attitude_one_timeout_when_position_node_died_between_its_two_setpoints(ctx, scenario):
    """Both setpoints come from position_node: the thrust setpoint of a position tick
    timing out marks the attitude setpoint stale too (``stale_groups``), so the next
    position tick does not wait a second time (it did: two timeouts in a CI run)."""
    att, sent = _make(AttitudeNode, ctx, observer='none', input_timeout_s=0.01)
    try:
        y = scenario.initial_state()[:13]
        q = [0.0, 0.0, 0.0, 1.0]
        att.setpoints.on_attitude(m.quaternion(q, 0))
        att.setpoints.on_thrust(m.thrust(scenario.params.weight, 0))
        att.measurement.on_sensors(m.odometry(y, 0))
        assert len(sent) == 1
        t5 = 4_000_000 * 5
        # killed before the thrust setpoint of tick 5
        att.setpoints.on_attitude(m.quaternion(q, t5))
        att.measurement.on_sensors(m.odometry(y, t5))
        assert len(sent) == 1
        time.sleep(0.02)
        att.poll()
        assert len(sent) == 2
        assert att.events.get('stale_control_attitude_setpoint') == 1, att.events
        assert att.events.get('stale_control_thrust_setpoint') == 1, att.events
        # next position tick: no wait at all
        att.measurement.on_sensors(m.odometry(y, 4_000_000 * 10))
        assert len(sent) == 3
        timeouts = [k for k in att.events if k.startswith('timeout_')]
        assert timeouts == ['timeout_control/thrust_setpoint'], att.events
    finally:
        att.destroy_node()


def test_inbox():
    box = Inbox(keep=3)
    for t in (10, 20, 30, 40):
        box.put(t, t * 2)
    assert not box.has(10) and box.get(40) == 80 and box.latest_ns == 40
    box.put(35, 1)
    assert box.latest_ns == 40
    box.drop_before(35)
    assert not box.has(30) and box.has(35)
    assert box.fresh(50, 10) and not box.fresh(51, 10)
