"""estimator_node: the shared state estimator (``core.pipeline.EstimatorStage``) on the graph.

The role an autopilot's EKF plays (docs/estimation.md). Subscribes
``sensors/odom`` (the raw measurement y, tick k) and ``control/motor_cmd`` (the
nominal command); publishes ``estimator/odom`` (the estimate: position, velocity,
attitude, body rates without the gyro bias, as ``nav_msgs/Odometry`` with the
filter's covariance, ``StateEstimator.odometry_covariance``) and
``estimator/gyro_bias`` (rad/s, body), stamped t_k. Tick k uses the command
applied over ``[t_{k-1}, t_k]``, the one stamped ``t_{k-1}``
(:class:`~aftdo_ros.nodes.inputs.command.CommandInput`, as observer_node):
lockstep waits for it (at most ``input_timeout_s`` wall, then keeps the last
one taken), realtime uses the newest.

Realtime, ``sensors/odom`` silent for ``truth_fallback_s`` (a dead or stalled
fault injector): the ticks run on ``sim/odom``, the true state, until it is back
(:class:`~aftdo_ros.nodes.inputs.measurement.MeasurementInput`, as the
controllers' own fallback). The estimate goes on from where it was, so the
controllers and the observer keep reading ``estimator/odom`` and the
disturbance estimate stays fresh; without the fallback the estimate would stop
with the injector and resume from its state at the injector's death.

The node runs in a run with the shared estimator (``registry.graph_nodes``;
the launch file starts it in every run): the observer and the position and
attitude nodes of every family then subscribe to ``estimator/odom`` instead
of ``sensors/odom`` (:func:`aftdo_ros.topics.measurement_topic`). With
``none`` only the recorder would read it.
"""
import numpy as np

from aftdo_ros import serialized as sz
from aftdo_ros import topics as tp
from aftdo_ros.core.pipeline import EstimatorStage
from aftdo_ros.nodes.inputs.command import CommandInput
from aftdo_ros.nodes.inputs.measurement import MeasurementInput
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
        self.measurement = MeasurementInput(self, self.trigger, topic=tp.SENSORS_ODOM)
        self.command = CommandInput(self)
        self.publisher(tp.ESTIMATOR_ODOM)
        self.publisher(tp.ESTIMATOR_GYRO_BIAS)

    def poll(self) -> None:
        """Lockstep timeouts (:class:`TickNode`), then the realtime truth fallback."""
        super().poll()
        self.measurement.poll()

    def stats(self) -> dict:
        """Add ``truth_ticks`` (ticks run on ``sim/odom``) to the stats."""
        return dict(super().stats(), **self.measurement.stats())

    def missing(self, t_ns: int) -> list:
        """The previous tick's command is required (none at tick 0)."""
        return self.command.missing(t_ns)

    def process(self, t_ns: int, y: np.ndarray, missing: list) -> None:
        """Run the estimator for tick ``t_ns`` and publish the estimate and the gyro bias."""
        self.stage.update(self.t_of(t_ns), y, self.command.for_tick(t_ns))
        pose, twist = self.stage.odometry_covariance()
        self.publish(tp.ESTIMATOR_ODOM, sz.odometry_estimate_cdr(
            self.stage.estimate, t_ns, covariance=(pose.reshape(-1), twist.reshape(-1))), t_ns)
        self.publish(tp.ESTIMATOR_GYRO_BIAS,
                     sz.vector3_cdr(self.stage.gyro_bias, t_ns, tp.FRAME_BODY), t_ns)


def main(args=None) -> int:
    """Console script ``estimator_node``."""
    return run(EstimatorNode, args)
