"""estimator_node: the shared state estimator (``core.pipeline.EstimatorStage``) on the graph.

The role an autopilot's EKF plays (docs/estimation.md). Subscribes
``sensors/odom`` (the raw measurement y, tick k) and ``control/motor_cmd`` (the
nominal command); publishes ``estimator/odom`` (the estimate: position, velocity,
attitude, body rates without the gyro bias, as ``nav_msgs/Odometry`` with the
filter's covariance, ``StateEstimator.odometry_covariance``) and
``estimator/gyro_bias`` (rad/s, body), stamped t_k. Tick k uses the command
applied over ``[t_{k-1}, t_k]``, the one stamped ``t_{k-1}``, as observer_node
does: lockstep waits for it (at most ``input_timeout_s`` wall, then uses the
newest it has), realtime uses the newest.

The node runs the filter in every run. Who reads it is the run's
``estimator``: with ``shared`` the observer and the position and attitude
nodes of every family subscribe to ``estimator/odom`` instead of
``sensors/odom`` (:func:`aftdo_ros.topics.measurement_topic`); with ``none``
only the recorder does.
"""
import numpy as np

from aftdo_ros import messages as m
from aftdo_ros import topics as tp
from aftdo_ros.core.pipeline import EstimatorStage
from aftdo_ros.nodes.inbox import Inbox
from aftdo_ros.nodes.process import run
from aftdo_ros.nodes.tick_node import TickNode


class EstimatorNode(TickNode):
    """The estimator node (see module docstring)."""

    def __init__(self, **kwargs) -> None:
        super().__init__('estimator_node', **kwargs)
        self.stage = EstimatorStage(self.scenario, 'shared')
        hover = np.full(4, float(self.scenario.params.hover_speed))
        self.warm_up(lambda x0: EstimatorStage(self.scenario, 'shared').update(
            0.0, x0[:13], hover))
        self.cmds = Inbox()
        # Command before tick 0: the hover speed (the plant starts at hover).
        self.cmd_prev = hover
        self.subscribe(tp.SENSORS_ODOM, self._on_y)
        self.subscribe(tp.CONTROL_MOTOR_CMD, self._on_cmd)
        self.publisher(tp.ESTIMATOR_ODOM)
        self.publisher(tp.ESTIMATOR_GYRO_BIAS)

    def _on_y(self, msg) -> None:
        y = m.state_from_odometry(msg)
        if self.finite_or_reject(tp.SENSORS_ODOM, y):
            self.trigger(m.from_time(msg.header.stamp), y)

    def _on_cmd(self, msg) -> None:
        cmd = self.speeds_or_reject(tp.CONTROL_MOTOR_CMD, msg)
        if cmd is not None:
            self.cmds.put(m.from_time(msg.header.stamp), cmd)
            if self.lockstep:
                self.pump()

    def missing(self, t_ns: int) -> list:
        """The previous tick's command is required (none at tick 0)."""
        k = self.tick_of(t_ns)
        if k == 0 or self.cmds.has(self.tick_stamp(k - 1)):
            return []
        return [(tp.CONTROL_MOTOR_CMD.name, True)]

    def process(self, t_ns: int, y: np.ndarray, missing: list) -> None:
        """Run the estimator for tick ``t_ns`` and publish the estimate and the gyro bias."""
        if self.lockstep:
            k = self.tick_of(t_ns)
            prev = self.cmds.get(self.tick_stamp(k - 1)) if k > 0 else None
            if prev is not None:
                self.cmd_prev = prev
            if k > 0:
                self.cmds.drop_before(self.tick_stamp(k - 1))
        elif self.cmds.latest is not None:
            self.cmd_prev = self.cmds.latest
        y_hat = self.stage.update(self.t_of(t_ns), y, self.cmd_prev)
        pose, twist = self.stage.odometry_covariance()
        self.publish(tp.ESTIMATOR_ODOM, m.odometry(y_hat, t_ns, covariance=(
            pose.reshape(-1), twist.reshape(-1))), t_ns)
        self.publish(tp.ESTIMATOR_GYRO_BIAS,
                     m.vector3(self.stage.gyro_bias, t_ns, tp.FRAME_BODY), t_ns)


def main(args=None) -> int:
    """Console script ``estimator_node``."""
    return run(EstimatorNode, args)
