"""The realtime fallbacks of a silent fault injector, node by node (no spinning).

* ``MeasurementInput`` (position and attitude nodes): no measurement (``sensors/odom``,
  or ``estimator/odom`` with the shared estimator, the default) for
  ``truth_fallback_s`` of wall time -> subscribe to ``sim/odom`` and run the
  ticks on it; the first measurement ends it; a tick never runs twice. The
  estimator node does the same on ``sensors/odom``, so its estimate goes on
  while the injector is silent.
* ``sim_node`` bypass: the faulted command lagging the nominal one by more
  than ``bypass_s`` -> the nominal command is applied, counted in ``bypass_s``.
* ``sensor_qos`` auto: reliable stream inputs in lockstep, best effort in realtime.

The graph-level behaviour (a SIGSTOPped injector flown through) is
test_graph_stall.py.
"""
import numpy as np
import pytest
from rclpy.qos import ReliabilityPolicy

from aftdo_ros import messages as m
from aftdo_ros.nodes.attitude_node import AttitudeNode
from aftdo_ros.nodes.estimator_node import EstimatorNode
from aftdo_ros.nodes.position_node import PositionNode
from aftdo_ros.nodes.sim_node import SimNode
from node_util import make_node

pytestmark = pytest.mark.ros

TC_NS = 4_000_000    # paper_b: 250 Hz


def _odom(k: int):
    x = np.zeros(13)
    x[2], x[6] = 5.0, 1.0
    return m.odometry(x, k * TC_NS)


def _topics(node):
    return sorted(s.topic_name for s in node._subs)


MEASURED = {'none': 'sensors/odom', 'shared': 'estimator/odom'}


@pytest.mark.parametrize('estimator', sorted(MEASURED))
@pytest.mark.parametrize('cls', [PositionNode, AttitudeNode], ids=lambda c: c.__name__)
def test_truth_fallback_switches_on_and_off_and_never_runs_a_tick_twice(ctx, cls, estimator):
    node, _ = make_node(cls, ctx, mode='realtime', estimator=estimator)
    try:
        assert node.measurement.topic.name == MEASURED[estimator]
        assert '/' + MEASURED[estimator] in _topics(node)
        node.epoch_ns = 0
        ticks = []
        node.measurement.on_measurement = lambda t_ns, y: ticks.append(t_ns // TC_NS)
        node.measurement.on_sensors(_odom(1))
        node.poll()
        # subscribed ahead of need (matched before a fallback), its messages dropped while
        # sensors/odom is fresh
        assert '/sim/odom' in _topics(node)
        node.measurement.on_truth(_odom(2))
        assert ticks == [1] and node.measurement.truth_ticks == 0
        assert 'truth_fallback' not in node.events
        node.measurement.meas_wall -= 0.5                            # 0.5 s without sensors/odom
        node.poll()
        assert '/sim/odom' in _topics(node)
        node.measurement.on_truth(_odom(1))                          # tick 1 already ran: dropped
        node.measurement.on_truth(_odom(2))
        node.measurement.on_truth(_odom(3))
        assert ticks == [1, 2, 3]
        assert node.measurement.truth_ticks == 2 and node.events['truth_fallback'] == 1
        # /diagnostics judges the node by its own inputs, not by the fallback's
        assert MEASURED[estimator] in node.diagnostic_inputs()
        assert 'sim/odom' not in node.diagnostic_inputs()
        node.measurement.on_sensors(_odom(3))  # back, but tick 3 ran: dropped
        node.measurement.on_truth(_odom(4))                          # fallback over: ignored
        node.measurement.on_sensors(_odom(4))
        assert ticks == [1, 2, 3, 4]
        node.poll()
        node.measurement.on_truth(_odom(5))                          # fallback over: ignored
        assert ticks == [1, 2, 3, 4]
        assert node.stats()['truth_ticks'] == 2
        # silent again: a new fallback, a new event
        node.measurement.meas_wall -= 0.5
        node.poll()
        node.measurement.on_truth(_odom(5))
        assert ticks[-1] == 5 and node.events['truth_fallback'] == 2
    finally:
        node.destroy_node()


def test_the_fallback_reads_sim_odom_only_while_it_is_on(ctx):
    """The ``sim/odom`` subscription is taken raw and read only during a fallback: bytes
    that are no odometry pass unread while ``sensors/odom`` is fresh, and are an error
    (counted, the node goes on) once the ticks run on them."""
    from rclpy.serialization import serialize_message
    node, _ = make_node(AttitudeNode, ctx, mode='realtime', estimator='none')
    try:
        node.epoch_ns = 0
        ticks = []
        node.measurement.on_measurement = lambda t_ns, y: ticks.append(t_ns // TC_NS)
        node.measurement.on_sensors(_odom(1))
        node.poll()
        take = node.measurement._truth_sub.callback    # what the executor calls, raw bytes
        take(b'not an odometry')
        take(serialize_message(_odom(2)))
        assert ticks == [1] and 'callback_error' not in node.events
        node.measurement.meas_wall -= 0.5
        node.poll()
        take(serialize_message(_odom(2)))
        assert ticks == [1, 2] and node.measurement.truth_ticks == 1
        take(b'not an odometry')
        assert node.events['callback_error'] == 1 and node.rejected['sim/odom'] == 1
        assert ticks == [1, 2]
    finally:
        node.destroy_node()


def test_the_estimator_runs_on_sim_odom_while_sensors_odom_is_silent(ctx):
    node, _ = make_node(EstimatorNode, ctx, mode='realtime')
    try:
        assert node.measurement.topic.name == 'sensors/odom'
        assert '/sensors/odom' in _topics(node) and '/sim/odom' not in _topics(node)
        node.poll()
        assert '/sim/odom' in _topics(node)               # at the first poll, ahead of need
        node.epoch_ns = 0
        sent = []
        node.publish = lambda topic, msg, t_ns=None: sent.append((topic.name, t_ns // TC_NS))
        node.measurement.on_sensors(_odom(1))
        node.measurement.meas_wall -= 0.5                 # the injector silent for 0.5 s
        node.poll()
        assert '/sim/odom' in _topics(node)
        node.measurement.on_truth(_odom(2))
        node.measurement.on_truth(_odom(3))
        node.measurement.on_sensors(_odom(3))             # back, tick 3 ran: dropped
        node.measurement.on_sensors(_odom(4))
        # the estimate went on through the silence, one per tick
        assert [k for name, k in sent if name == 'estimator/odom'] == [1, 2, 3, 4]
        assert node.stats()['truth_ticks'] == 2 and node.events['truth_fallback'] == 1
        node.poll()
        node.measurement.on_truth(_odom(5))               # fallback over: ignored
        assert [k for name, k in sent if name == 'estimator/odom'] == [1, 2, 3, 4]
    finally:
        node.destroy_node()


def test_truth_fallback_never_in_lockstep_and_off_at_zero(ctx):
    node, _ = make_node(AttitudeNode, ctx, mode='lockstep')
    off, _ = make_node(AttitudeNode, ctx, mode='realtime', truth_fallback_s=0.0)
    try:
        for n in (node, off):
            n.epoch_ns = 0
            n.measurement.on_measurement = lambda t_ns, y: None
            n.measurement.on_sensors(_odom(1))
            n.measurement.meas_wall -= 10.0
            n.poll()
            assert '/sim/odom' not in _topics(n)
    finally:
        node.destroy_node()
        off.destroy_node()


def _put(node, key: str, k: int, w: float) -> None:
    node.inbox[key].put(k * TC_NS, np.full(4, w))


def test_plant_applies_the_nominal_command_while_the_injector_is_silent(ctx):
    node, _ = make_node(SimNode, ctx, mode='realtime')   # bypass_s 0.1 = 25 ticks
    try:
        node.epoch_ns = 0
        node.k = 100
        _put(node, 'cmd', 100, 600.0)
        _put(node, 'app', 100, 300.0)                    # a 50 % loss of effectiveness
        app, cmd, _wind = node._inputs()
        assert app[0] == 300.0 and cmd[0] == 600.0 and not node.bypassing
        node.k = 125
        _put(node, 'cmd', 125, 610.0)                    # faulted one 25 ticks = 0.1 s old
        assert not node._injector_silent()
        node.k = 126
        _put(node, 'cmd', 126, 620.0)                    # 26 ticks: silent
        assert node._injector_silent() and node._fresh()  # only the nominal one waited for
        app, cmd, _wind = node._inputs()
        assert app[0] == 620.0 and cmd[0] == 620.0 and node.bypassing
        assert node.events['injector_bypass'] == 1
        node.k = 127
        _put(node, 'cmd', 127, 630.0)
        _put(node, 'app', 127, 315.0)                    # the injector is back
        app, _cmd, _wind = node._inputs()
        assert app[0] == 315.0 and not node.bypassing
        assert node.stats()['bypass_s'] == pytest.approx(0.004)   # one tick bypassed
    finally:
        node.destroy_node()


def test_plant_never_bypasses_in_lockstep_or_at_zero(ctx):
    for params in ({'mode': 'lockstep'}, {'mode': 'realtime', 'bypass_s': 0.0}):
        node, _ = make_node(SimNode, ctx, **params)
        try:
            _put(node, 'cmd', 500, 600.0)
            _put(node, 'app', 1, 300.0)
            assert not node._injector_silent(), params
        finally:
            node.destroy_node()


@pytest.mark.parametrize('estimator', sorted(MEASURED))
def test_sensor_qos_auto_is_reliable_in_lockstep_and_best_effort_in_realtime(ctx, estimator):
    topic = '/' + MEASURED[estimator]
    for mode, want in (('lockstep', ReliabilityPolicy.RELIABLE),
                       ('realtime', ReliabilityPolicy.BEST_EFFORT)):
        node, _ = make_node(AttitudeNode, ctx, mode=mode, estimator=estimator)
        try:
            rel = {s.topic_name: s.qos_profile.reliability for s in node._subs}
            assert rel[topic] == want, mode
            assert rel['/control/attitude_setpoint'] == want, mode
        finally:
            node.destroy_node()
    node, _ = make_node(AttitudeNode, ctx, mode='realtime', sensor_qos='reliable',
                        estimator=estimator)
    try:
        rel = {s.topic_name: s.qos_profile.reliability for s in node._subs}
        assert rel[topic] == ReliabilityPolicy.RELIABLE
    finally:
        node.destroy_node()


def test_run_summary_says_when_the_fallbacks_flew():
    from aftdo_ros.commands.run import injector_silent_text
    assert injector_silent_text({'injector_bypass_s': 0.0, 'truth_ticks': {}}) == ''
    assert injector_silent_text({}) == ''       # a lockstep summary has neither key
    text = injector_silent_text({'injector_bypass_s': 1.016,
                                 'truth_ticks': {'position_node': 265, 'attitude_node': 266}})
    assert text == ('FAULT INJECTOR SILENT: nominal commands applied without faults for '
                    '1.02 s, ticks run on the true state: attitude_node 266, position_node 265')
