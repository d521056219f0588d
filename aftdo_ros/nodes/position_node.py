"""position_node: reference trajectory and position controller (``core.pipeline.PositionStage``).

Runs on every position tick (k a multiple of ``control_rate / position_rate``,
default 250/50 = 5) of ``sensors/odom`` (``estimator/odom`` with ``estimator: shared``,
:func:`aftdo_ros.topics.measurement_topic`); publishes ``control/reference``,
``control/attitude_setpoint`` (q_d) and ``control/thrust_setpoint`` (N, body z)
stamped t_k. ``fault/isolation`` puts AFTDO-FTC's position loop into the
reduced-attitude mode (tilt from the reference yaw, yaw given up).

Disturbance compensation: lockstep waits for ``observer/disturbance`` stamped
t_k at most ``optional_timeout_s`` wall; on a timeout the observer is marked
stale and the controller runs without compensation (``d_hat = None``) without
waiting again until an estimate arrives. Realtime uses the newest estimate if
its stamp lags t_k by at most ``stale_periods`` control periods, else None.
Realtime, ``sensors/odom`` silent for ``truth_fallback_s``: the ticks run on
``sim/odom`` until it is back (:class:`aftdo_ros.nodes.inputs.measurement.MeasurementInput`).
Goals from ROS (``control/goal``, ``control/path``, answered on
``control/goal_status``) replace the scenario's reference from their stamps on
(:class:`aftdo_ros.nodes.inputs.goals.GoalInput`). The law's gains are runtime
parameters ``gains.<key>`` with ranges, applied from the next tick
(:mod:`aftdo_ros.nodes.gain_params`).
"""
import numpy as np

from aftdo_ros import messages as m
from aftdo_ros import serialized as sz
from aftdo_ros import topics as tp
from aftdo_ros.core.pipeline import PositionStage
from aftdo_ros.nodes.gain_params import GainParameters
from aftdo_ros.nodes.inputs.dhat import DhatInput
from aftdo_ros.nodes.inputs.goals import GoalInput
from aftdo_ros.nodes.inputs.isolation_input import IsolationInput
from aftdo_ros.nodes.inputs.measurement import MeasurementInput
from aftdo_ros.nodes.process import run
from aftdo_ros.nodes.tick_node import TickNode


class PositionNode(TickNode):
    """The position controller node (see module docstring).

    Inputs, subscribed in this order: :attr:`dhat`, :attr:`isolation` (taken
    before a measurement waiting with it), :attr:`measurement`, :attr:`goals`.
    """

    def __init__(self, **kwargs) -> None:
        super().__init__('position_node', **kwargs)
        self.stage = PositionStage(self.scenario, self.controller)
        self.gain_params = GainParameters(self, self.stage.ctrl, 'position')  # gains.*
        self.warm_up(lambda x0: PositionStage(self.scenario, self.controller).update(
            0.0, x0[:13], np.zeros(6)))
        self.dhat = DhatInput(self)
        self.isolation = IsolationInput(self, self.stage.on_isolation)
        self.measurement = MeasurementInput(self, self._on_measure)
        for t in (tp.CONTROL_REFERENCE, tp.CONTROL_ATTITUDE_SETPOINT,
                  tp.CONTROL_THRUST_SETPOINT):
            self.publisher(t)
        # goals from ROS (control/goal, control/path): the stage's reference follows them
        self.goals = GoalInput(self)
        self.stage.scenario = self.goals.reference

    def _on_measure(self, t_ns: int, y: np.ndarray) -> None:
        if self.tick_of(t_ns) % self.position_every == 0:
            self.trigger(t_ns, y)

    def poll(self) -> None:
        """Lockstep timeouts (:class:`TickNode`), then the realtime truth fallback."""
        super().poll()
        self.measurement.poll()

    def stats(self) -> dict:
        """Add ``truth_ticks`` (ticks run on ``sim/odom``) and the goal counts to the stats."""
        return dict(super().stats(), **self.measurement.stats(), **self.goals.stats())

    def missing(self, t_ns: int) -> list:
        """Only the (optional) disturbance estimate."""
        return self.dhat.missing(t_ns)

    def process(self, t_ns: int, y: np.ndarray, missing: list) -> None:
        """Run the position controller for tick ``t_ns`` and publish the setpoints."""
        t = self.t_of(t_ns)
        d_hat = self.dhat.for_tick(t_ns, missing)
        q_d, thrust = self.stage.update(t, y, d_hat)
        p_ref, yaw_ref = self.stage.last_reference     # the shaped reference the law used
        self.publish(tp.CONTROL_REFERENCE, m.reference(p_ref, yaw_ref, t_ns), t_ns)
        self.publish(tp.CONTROL_ATTITUDE_SETPOINT, sz.quaternion_cdr(q_d, t_ns), t_ns)
        self.publish(tp.CONTROL_THRUST_SETPOINT, sz.thrust_cdr(thrust, t_ns), t_ns)


def main(args=None) -> int:
    """Console script ``position_node``."""
    return run(PositionNode, args)
