"""fault_injector_node: faults on the wires (``core.pipeline.InjectorStage``).

Between plant and controllers: ``sim/odom`` (true state, tick k) ->
``InjectorStage.measure`` -> ``sensors/odom`` (and ``odom -> base_link_measured``
on ``/tf``). Between controllers and plant:
``control/motor_cmd`` -> ``InjectorStage.actuate`` -> ``sim/motor_cmd``, plus
``disturbance/wind`` (``InjectorStage.wind``) with the same stamp. The fault
schedule comes from the scenario; runtime commands arrive as JSON on
``fault/command`` (docs/internals.md), are applied atomically by the stage and
answered on ``fault/status``; ``fault/active`` (transient local) is published
whenever the active set changes.

Bad input never crashes the node and never half-applies: a command the stage
refuses (malformed JSON, unknown kind, motor out of range, efficiency outside
[0, 1], NaN/inf...) leaves the state unchanged and is reported on
``fault/status`` with ``ok: false``. Non-finite or malformed state/command
messages are dropped and counted.
"""

from aftdo_ros import diagnostics
from aftdo_ros import messages as m
from aftdo_ros import serialized as sz
from aftdo_ros import topics as tp
from aftdo_ros.core.faults import injector as injmod
from aftdo_ros.core.pipeline import InjectorStage
from aftdo_ros.nodes.frames import MeasuredFrame
from aftdo_ros.nodes.graph_node import GraphNode
from aftdo_ros.nodes.params import desc
from aftdo_ros.nodes.process import run


MAX_ECHO_CHARS = 256   # characters of the request quoted in its fault/status reply


class FaultInjectorNode(GraphNode):
    """The fault injector node (see module docstring)."""

    def __init__(self, **kwargs) -> None:
        super().__init__('fault_injector_node', **kwargs)
        self.stage = InjectorStage(self.scenario)
        # sensors/odom's covariances: the scenario's sensor noise (messages.odometry_covariance)
        self.meas_cov = m.odometry_covariance(self.scenario.describe_noise())

        def _warm(x0):
            scratch = InjectorStage(self.scenario)
            scratch.measure(0.0, x0[:13])
            scratch.actuate(0.0, x0[13:17])
            scratch.wind(0.0)
        self.warm_up(_warm)
        self.t = 0.0
        self.t_ns = 0
        self.active_now = None
        self.subscribe(tp.SIM_ODOM, self._on_odom)
        self.subscribe(tp.CONTROL_MOTOR_CMD, self._on_cmd)
        self.declare_parameter('commands_enabled', True, desc(
            'accept runtime fault commands on fault/command (false: every command is '
            'refused unparsed, with a reply); aftdo compare turns it off', read_only=True))
        self.commands_enabled = bool(self.get_parameter('commands_enabled').value)
        self.subscribe(tp.FAULT_COMMAND, self._on_command)
        for t in (tp.SENSORS_ODOM, tp.SIM_MOTOR_CMD, tp.DISTURBANCE_WIND, tp.FAULT_ACTIVE,
                  tp.FAULT_STATUS):
            self.publisher(t)
        self.measured_frame = MeasuredFrame(self)
        self._publish_active()

    def _time(self, msg) -> tuple:
        t_ns = m.from_time(msg.header.stamp)
        return t_ns, self.t_of(t_ns)

    def _publish_active(self) -> None:
        self.active_now = self.stage.active(self.t)
        self.publish(tp.FAULT_ACTIVE, m.json_string(self.active_now))

    def diagnostic_extra(self) -> dict:
        """Active faults (``id:kind(motor|channel)``, wind included) for ``/diagnostics``."""
        faults = diagnostics.active_fault_summary(self.active_now)
        return {'active_faults': ', '.join(faults) or 'none',
                'active_fault_count': str(len(faults)), 'sim_time_s': f'{self.t:.3f}'}

    def _on_odom(self, msg) -> None:
        x = m.state_from_odometry(msg)
        if not self.finite_or_reject(tp.SIM_ODOM, x):
            return
        t_ns, t = self._time(msg)
        self.t_ns, self.t = t_ns, t
        y = self.stage.measure(t, x)
        self.publish(tp.SENSORS_ODOM, sz.odometry_cdr(y, t_ns, covariance=self.meas_cov),
                     t_ns)
        self.measured_frame.publish(y, t_ns)
        if self.stage.changed(t):
            self._publish_active()

    def _on_cmd(self, msg) -> None:
        cmd = self.speeds_or_reject(tp.CONTROL_MOTOR_CMD, msg)
        if cmd is None:
            return
        t_ns, t = self._time(msg)
        app = self.stage.actuate(t, cmd)
        wind = self.stage.wind(t)
        self.publish(tp.SIM_MOTOR_CMD, sz.joint_state_cdr(app, t_ns), t_ns)
        self.publish(tp.DISTURBANCE_WIND, sz.wind_cdr(wind, t_ns), t_ns)

    def _on_command(self, msg) -> None:
        """Apply one runtime command and answer it on ``fault/status`` (never raises).

        The command's limits (size, nesting, id length) are checked before it
        is parsed (:func:`aftdo_ros.core.faults.injector.parse_command`); the
        reply quotes at most ``MAX_ECHO_CHARS`` of the request.
        """
        text = str(msg.data)
        if not self.commands_enabled:
            status = {'ok': False, 'message': 'runtime fault commands are disabled on this '
                      'run (parameter commands_enabled is false)', 't': round(self.t, 9),
                      'request': injmod.clip(text, MAX_ECHO_CHARS)}
            self.reject(tp.FAULT_COMMAND, 'refused: commands disabled')
            self.publish(tp.FAULT_STATUS, m.json_string(status))
            return
        try:
            ok, reason = self.stage.command(text)
        except Exception as exc:  # noqa: BLE001 - a bad command must never kill the node
            ok, reason = False, injmod.clip(f'internal error: {type(exc).__name__}: {exc}',
                                            injmod.MAX_REASON_CHARS)
        # 't' rounded to whole nanoseconds: k * Tc as a float prints 56.172000000000004
        status = {'ok': bool(ok), 'message': str(reason), 't': round(self.t, 9),
                  'request': injmod.clip(text, MAX_ECHO_CHARS)}
        fid = injmod.request_id(text)
        if fid is not None:
            status['id'] = fid
        if ok:
            self.get_logger().info(f'fault command accepted at t={self.t:.3f} s: {reason}')
        else:
            self.reject(tp.FAULT_COMMAND, f'refused: {reason}')
        self.publish(tp.FAULT_STATUS, m.json_string(status))
        if ok and self.stage.changed(self.t):
            self._publish_active()


def main(args=None) -> int:
    """Console script ``fault_injector_node``."""
    return run(FaultInjectorNode, args)
