"""attitude_node: attitude controller and allocation (``core.pipeline.AttitudeStage``).

Runs on every ``sensors/odom`` tick; publishes ``control/motor_cmd`` (nominal
rotor speed commands, rad/s, stamp t_k). Inputs: ``control/attitude_setpoint``
and ``control/thrust_setpoint`` (required on position ticks: lockstep waits
``input_timeout_s`` wall, then reuses the last setpoints; between position
ticks the last setpoints hold) and ``observer/disturbance`` (optional: handled
as in position_node, see :class:`aftdo_ros.nodes.common.DhatMixin`).
Non-finite setpoints are rejected and the previous ones kept. Realtime: a
measurement that arrives before the first setpoints is kept and processed as
soon as they arrive (the setpoints of a tick always arrive after its
measurement, one hop later), so tick 0 gets its command.
``fault/isolation`` (JSON decision of the observer node) switches AFTDO-FTC to
the reduced-attitude mode from the tick after the detection time (as offline);
the switch is published on ``control/mode``. Realtime, ``sensors/odom``
silent for ``truth_fallback_s``: the ticks run on ``sim/odom`` until it is
back (:class:`aftdo_ros.nodes.common.TruthFallbackMixin`).
"""
import numpy as np

from aftdo_ros import messages as m
from aftdo_ros import topics as tp
from aftdo_ros.core.pipeline import AttitudeStage
from aftdo_ros.nodes.common import (DhatMixin, Inbox, IsolationMixin, TickNode,
                                    TruthFallbackMixin, run)


class AttitudeNode(TruthFallbackMixin, IsolationMixin, DhatMixin, TickNode):
    """The attitude controller node (see module docstring)."""

    # both setpoints come from position_node: one dead publisher, one timeout
    stale_groups = ((tp.CONTROL_ATTITUDE_SETPOINT.name, tp.CONTROL_THRUST_SETPOINT.name),)

    def __init__(self, **kwargs) -> None:
        super().__init__('attitude_node', **kwargs)
        self.stage = AttitudeStage(self.scenario, self.controller)
        self.warm_up(lambda x0: AttitudeStage(self.scenario, self.controller).update(
            0.0, x0[:13], np.zeros(6), np.array([0.0, 0.0, 0.0, 1.0]),
            float(self.scenario.params.mass) * 9.81))
        self._init_dhat()
        self.q_sp = Inbox()
        self.f_sp = Inbox()
        self.q_d = None
        self.thrust = None
        self.deferred = None  # realtime: (t_ns, y) waiting for the first setpoints
        self._init_isolation()
        self._init_truth_fallback(self.trigger)
        self.subscribe(tp.CONTROL_ATTITUDE_SETPOINT, self._on_q)
        self.subscribe(tp.CONTROL_THRUST_SETPOINT, self._on_f)
        self.publisher(tp.CONTROL_MOTOR_CMD)
        self.publisher(tp.CONTROL_MODE)

    def _on_q(self, msg) -> None:
        q = m.quaternion_from_msg(msg)
        if self.finite_or_reject(tp.CONTROL_ATTITUDE_SETPOINT, q):
            self.q_sp.put(m.from_time(msg.header.stamp), q)
            self._setpoint_in()

    def _on_f(self, msg) -> None:
        f = np.array([m.thrust_from_msg(msg)])
        if self.finite_or_reject(tp.CONTROL_THRUST_SETPOINT, f):
            self.f_sp.put(m.from_time(msg.header.stamp), float(f[0]))
            self._setpoint_in()

    def _setpoint_in(self) -> None:
        if self.lockstep:
            self.pump()
        elif (self.deferred is not None and self.q_sp.latest is not None
              and self.f_sp.latest is not None):
            t_ns, y = self.deferred
            self.deferred = None
            self.process(t_ns, y, [])

    def missing(self, t_ns: int) -> list:
        """Setpoints of a position tick (required) and d_hat (optional)."""
        miss = []
        if self.tick_of(t_ns) % self.position_every == 0:
            if not self.q_sp.has(t_ns):
                miss.append((tp.CONTROL_ATTITUDE_SETPOINT.name, True))
            if not self.f_sp.has(t_ns):
                miss.append((tp.CONTROL_THRUST_SETPOINT.name, True))
        return miss + self._dhat_missing(t_ns)

    def process(self, t_ns: int, y: np.ndarray, missing: list) -> None:
        """Run the attitude controller for tick ``t_ns`` and publish the motor command."""
        if self.lockstep:
            q, f = self.q_sp.get(t_ns), self.f_sp.get(t_ns)
            self.q_sp.drop_before(t_ns)
            self.f_sp.drop_before(t_ns)
        else:
            q, f = self.q_sp.latest, self.f_sp.latest
        if q is not None:
            self.q_d = q
        if f is not None:
            self.thrust = f
        if self.q_d is None or self.thrust is None:
            self.event('no_setpoint', 'no attitude/thrust setpoint yet: no command')
            if not self.lockstep:
                self.deferred = (t_ns, y)
            return
        d_hat = self._dhat_for(t_ns, missing)
        n_modes = len(self.stage.mode_events)
        cmd = self.stage.update(self.t_of(t_ns), y, d_hat, self.q_d, self.thrust)
        if len(self.stage.mode_events) > n_modes:
            self.publish(tp.CONTROL_MODE, m.json_string(self.stage.mode_events[-1]), t_ns)
        self.publish(tp.CONTROL_MOTOR_CMD, m.joint_state_cdr(cmd, t_ns), t_ns)


def main(args=None) -> int:
    """Console script ``attitude_node``."""
    return run(AttitudeNode, args)
