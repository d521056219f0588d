"""``nodes/inputs/command.py``: the previous tick's command of estimator_node and
observer_node (one input class, owned by both; built in-process, no spinning)."""
import numpy as np
import pytest

from aftdo_ros import messages as m
from aftdo_ros.nodes.estimator_node import EstimatorNode
from aftdo_ros.nodes.inputs.command import CommandInput
from aftdo_ros.nodes.observer_node import ObserverNode
from node_util import make_node

pytestmark = pytest.mark.ros

TC_NS = 4_000_000    # paper_b: 250 Hz
MOTOR_CMD = 'control/motor_cmd'


def _cmd(k: int, w: float):
    return m.joint_state(np.full(4, w), k * TC_NS)


@pytest.mark.parametrize('cls', [EstimatorNode, ObserverNode], ids=lambda c: c.__name__)
def test_lockstep_takes_the_command_stamped_at_the_tick_before(ctx, cls):
    node, _ = make_node(cls, ctx, mode='lockstep', estimator='shared')
    try:
        node.epoch_ns = 0
        cmd = node.command
        assert isinstance(cmd, CommandInput)
        hover = float(node.scenario.params.hover_speed)
        # tick 0: nothing awaited, the hover command (no stamp)
        assert cmd.missing(0) == [] and node.missing(0) == []
        np.testing.assert_array_equal(cmd.for_tick(0), np.full(4, hover))
        assert cmd.stamp_ns is None
        # tick 3 waits for the command stamped at tick 2 (required), not for tick 3's
        assert node.missing(3 * TC_NS) == [(MOTOR_CMD, True)]
        cmd.on_message(_cmd(1, 401.0))
        cmd.on_message(_cmd(3, 403.0))
        assert node.missing(3 * TC_NS) == [(MOTOR_CMD, True)]
        cmd.on_message(_cmd(2, 402.0))
        assert node.missing(3 * TC_NS) == []
        np.testing.assert_array_equal(cmd.for_tick(3 * TC_NS), np.full(4, 402.0))
        assert cmd.stamp_ns == 2 * TC_NS
        # the older command is dropped, the newer one kept for tick 4
        assert not cmd.inbox.has(1 * TC_NS) and cmd.inbox.has(3 * TC_NS)
        np.testing.assert_array_equal(cmd.for_tick(4 * TC_NS), np.full(4, 403.0))
        # tick 6 timed out without tick 5's command: the last one taken is kept
        np.testing.assert_array_equal(cmd.for_tick(6 * TC_NS), np.full(4, 403.0))
        assert cmd.stamp_ns == 3 * TC_NS
    finally:
        node.destroy_node()


@pytest.mark.parametrize('cls', [EstimatorNode, ObserverNode], ids=lambda c: c.__name__)
def test_realtime_takes_the_newest_and_bad_commands_are_rejected(ctx, cls):
    node, _ = make_node(cls, ctx, mode='realtime', estimator='shared')
    try:
        node.epoch_ns = 0
        cmd = node.command
        cmd.on_message(_cmd(5, 405.0))
        cmd.on_message(_cmd(7, 407.0))
        np.testing.assert_array_equal(cmd.for_tick(6 * TC_NS), np.full(4, 407.0))
        assert cmd.stamp_ns == 7 * TC_NS
        bad = _cmd(8, 408.0)
        bad.velocity = [float('nan')] * 4
        cmd.on_message(bad)
        assert node.rejected[MOTOR_CMD] == 1
        np.testing.assert_array_equal(cmd.for_tick(9 * TC_NS), np.full(4, 407.0))
    finally:
        node.destroy_node()
