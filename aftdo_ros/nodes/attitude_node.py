"""attitude_node: attitude controller and allocation (``core.pipeline.AttitudeStage``).

Runs on every ``sensors/odom`` tick (``estimator/odom`` with ``estimator: shared``,
:func:`aftdo_ros.topics.measurement_topic`); publishes ``control/motor_cmd`` (nominal
rotor speed commands, rad/s, stamp t_k). Inputs: ``control/attitude_setpoint``
and ``control/thrust_setpoint`` (required on position ticks: lockstep waits
``input_timeout_s`` wall, then reuses the last setpoints; between position
ticks the last setpoints hold) and ``observer/disturbance`` (optional: handled
as in position_node, see :class:`aftdo_ros.nodes.inputs.dhat.DhatInput`).
Non-finite setpoints are rejected and the previous ones kept. Realtime: a
measurement that arrives before the first setpoints is kept and processed as
soon as they arrive (the setpoints of a tick always arrive after its
measurement, one hop later), so tick 0 gets its command.
``fault/isolation`` (JSON decision of the observer node) switches AFTDO-FTC to
the reduced-attitude mode from the tick after the detection time (as offline);
the switch is published on ``control/mode``. Realtime, ``sensors/odom``
silent for ``truth_fallback_s``: the ticks run on ``sim/odom`` until it is
back (:class:`aftdo_ros.nodes.inputs.measurement.MeasurementInput`).
The law's gains are runtime parameters ``gains.<key>`` with ranges, applied from
the next tick (:mod:`aftdo_ros.nodes.gain_params`).
"""
import numpy as np

from aftdo_ros import messages as m
from aftdo_ros import serialized as sz
from aftdo_ros import topics as tp
from aftdo_ros.core.pipeline import AttitudeStage
from aftdo_ros.nodes.gain_params import GainParameters
from aftdo_ros.nodes.inputs.dhat import DhatInput
from aftdo_ros.nodes.inputs.isolation_input import IsolationInput
from aftdo_ros.nodes.inputs.measurement import MeasurementInput
from aftdo_ros.nodes.inputs.setpoints_input import SetpointsInput
from aftdo_ros.nodes.process import run
from aftdo_ros.nodes.tick_node import TickNode


class AttitudeNode(TickNode):
    """The attitude controller node (see module docstring).

    Inputs, subscribed in this order: :attr:`dhat`, :attr:`isolation` (taken
    before a measurement waiting with it), :attr:`measurement`,
    :attr:`setpoints`.
    """

    stale_groups = (SetpointsInput.STALE_GROUP,)

    def __init__(self, **kwargs) -> None:
        super().__init__('attitude_node', **kwargs)
        self.stage = AttitudeStage(self.scenario, self.controller)
        self.gain_params = GainParameters(self, self.stage.ctrl, 'attitude')  # gains.*
        self.warm_up(lambda x0: AttitudeStage(self.scenario, self.controller).update(
            0.0, x0[:13], np.zeros(6), np.array([0.0, 0.0, 0.0, 1.0]),
            float(self.scenario.params.mass) * 9.81))
        self.deferred = None  # realtime: (t_ns, y) waiting for the first setpoints
        self.dhat = DhatInput(self)
        self.isolation = IsolationInput(self, self.stage.on_isolation)
        self.measurement = MeasurementInput(self, self.trigger)
        self.setpoints = SetpointsInput(self, self._setpoint_in)
        self.publisher(tp.CONTROL_MOTOR_CMD)
        self.publisher(tp.CONTROL_MODE)

    def _setpoint_in(self) -> None:
        if self.lockstep:
            self.pump()
        elif self.deferred is not None and self.setpoints.any_latest():
            t_ns, y = self.deferred
            self.deferred = None
            self.process(t_ns, y, [])

    def poll(self) -> None:
        """Lockstep timeouts (:class:`TickNode`), then the realtime truth fallback."""
        super().poll()
        self.measurement.poll()

    def stats(self) -> dict:
        """Add ``truth_ticks`` (ticks run on ``sim/odom``) to the stats."""
        return dict(super().stats(), **self.measurement.stats())

    def missing(self, t_ns: int) -> list:
        """Setpoints of a position tick (required) and d_hat (optional)."""
        return self.setpoints.missing(t_ns) + self.dhat.missing(t_ns)

    def process(self, t_ns: int, y: np.ndarray, missing: list) -> None:
        """Run the attitude controller for tick ``t_ns`` and publish the motor command."""
        if not self.setpoints.take(t_ns):
            self.event('no_setpoint', 'no attitude/thrust setpoint yet: no command')
            if not self.lockstep:
                self.deferred = (t_ns, y)
            return
        d_hat = self.dhat.for_tick(t_ns, missing)
        n_modes = len(self.stage.mode_events)
        cmd = self.stage.update(self.t_of(t_ns), y, d_hat, self.setpoints.q_d,
                                self.setpoints.thrust)
        if len(self.stage.mode_events) > n_modes:
            self.publish(tp.CONTROL_MODE, m.json_string(self.stage.mode_events[-1]), t_ns)
        self.publish(tp.CONTROL_MOTOR_CMD, sz.joint_state_cdr(cmd, t_ns), t_ns)


def main(args=None) -> int:
    """Console script ``attitude_node``."""
    return run(AttitudeNode, args)
