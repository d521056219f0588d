"""Controller gains as ROS parameters: declared with ranges, checked, applied from the next tick.

position_node and attitude_node are built in this process; ``set_parameters``
goes through rclpy's parameter machinery (range check, the nodes' set
callbacks, the post-set callback), as ``ros2 param set`` and rqt_reconfigure do.
"""
import numpy as np
import pytest
from rclpy.parameter import Parameter

from aftdo_ros.core.controllers.laws import G
from aftdo_ros.nodes.gain_params import FAMILY_KEYS

DEFAULTS = {'scenario': 'paper_b', 'mode': 'lockstep'}


def _make(ctx, cls_name, **params):
    from node_util import make_node
    from aftdo_ros.nodes.attitude_node import AttitudeNode
    from aftdo_ros.nodes.position_node import PositionNode
    cls = {'position': PositionNode, 'attitude': AttitudeNode}[cls_name]
    node, _sent = make_node(cls, ctx, DEFAULTS, **params)
    return node


@pytest.mark.parametrize('family', ['aftdo', 'smc', 'pid', 'adrc'])
def test_declared_with_ranges_at_the_controllers_values(ctx, family):
    node = _make(ctx, 'attitude', controller=family)
    try:
        for key in FAMILY_KEYS[family]:
            p = node.get_parameter('gains.' + key)
            assert p.value == node.stage.ctrl.gains[0, G[key]], key
            desc = node.describe_parameter('gains.' + key)
            (rng,) = desc.floating_point_range
            assert rng.from_value <= p.value <= rng.to_value
            assert not desc.read_only
    finally:
        node.destroy_node()


def test_set_applies_from_the_next_tick_and_bad_values_change_nothing(ctx):
    node = _make(ctx, 'position', controller='aftdo')
    try:
        stage = node.stage
        y = np.zeros(13)
        y[0], y[2], y[9] = 0.05, 4.98, 1.0         # 5 cm off, 2 cm below the hover point
        stage.ctrl.reset()
        before = stage.ctrl.gains.copy()
        res = node.set_parameters([Parameter('gains.k', value=9.0)])
        assert res[0].successful, res[0].reason
        assert np.all(stage.ctrl.gains[:, G['k']] == 9.0)
        changed = {k for k, i in G.items() if np.any(stage.ctrl.gains[:, i] != before[:, i])}
        # the family's other gains as they were; only the bandwidth-derived gains of the
        # other families (w_c, w_o, kp, kv, ki: gain_array derives them from k) follow
        assert 'k' in changed and changed <= {'k', 'w_c', 'w_o', 'kp', 'kv', 'ki'}
        assert not changed & (set(FAMILY_KEYS['aftdo']) - {'k'})
        assert node.gain_params.applied == 1
        # the law computes with it: the thrust of the same state differs from before
        stage2 = type(stage)(node.scenario, 'aftdo')
        for k in range(1, 4):
            q_new, f_new = stage.update(0.02 * k, y, None)
            q_old, f_old = stage2.update(0.02 * k, y, None)
        assert abs(f_new - f_old) > 1e-3 and np.abs(q_new - q_old).max() > 1e-6
        # out of range (rcl) and an inconsistent value (gain_array): refused, unchanged
        kept = stage.ctrl.gains.copy()
        for name, value in (('gains.a', 1.5), ('gains.k', -1.0), ('gains.eps', 0.0)):
            res = node.set_parameters([Parameter(name, value=value)])
            assert not res[0].successful, name
        assert np.array_equal(stage.ctrl.gains, kept)
        assert node.get_parameter('gains.a').value == pytest.approx(0.7)
    finally:
        node.destroy_node()


def test_an_override_at_start_applies_from_tick_0(ctx):
    node = _make(ctx, 'attitude', controller='smc', **{'gains.k': 12, 'gains.eta': 0.3})
    try:
        assert np.all(node.stage.ctrl.gains[:, G['k']] == 12.0)      # whole number taken
        assert np.all(node.stage.ctrl.gains[:, G['eta']] == 0.3)
        assert node.get_parameter('gains.k').value == 12.0
    finally:
        node.destroy_node()
