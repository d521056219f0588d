"""sim_node: the plant (``core.pipeline.PlantStage``) on the ROS graph.

Publishes per control tick k (stamp ``t_k``): ``sim/odom`` (true state),
``sim/rotor_speed``, ``sim/disturbance_true``, ``/tf`` (``odom -> base_link``;
the rotor joints and ``joint_states`` on position ticks) and, in lockstep
mode, ``/clock``;
``run/info``, ``robot_description`` and ``/tf_static`` once (transient local;
:mod:`aftdo_ros.nodes.frames`). Subscribes ``control/motor_cmd`` (nominal
command), ``sim/motor_cmd`` (after actuator faults) and ``disturbance/wind``.

Time
----
``lockstep``: the plant advances from ``t_k`` to ``t_{k+1}`` only when the
three inputs stamped ``t_k`` have arrived; after ``input_timeout_s`` of wall
time (tick 0: ``start_timeout_s``, the start-up bound, event ``start_timeout``)
it logs a timeout, advances with the last inputs it has and stops
waiting (one control period of wall time per tick) until a complete tick of
commands arrives again.
``realtime``: a steady wall-clock timer at the control rate advances the plant
with the newest inputs (``Tc / dt`` fixed RK4 substeps inside the stage, never
the measured period). The loop is closed before the clock starts: tick 0 is
published and the plant waits (at most ``start_timeout_s`` wall, then it
starts anyway and logs ``start_timeout``) for the three inputs stamped
``t_0``; the steady schedule starts when they arrived, so no tick runs open
loop however slowly the machine starts the controllers.

Stale-command policy (both modes): when no fresh command has arrived for a
tick, the plant holds the last command; when the newest command is older than
``hold_s`` of sim time, the motors are cut (commanded and applied speeds 0)
until commands resume.

Injector bypass (realtime, ``bypass_s``, default 0.1 s): the fault injector
sits on the command path, so a stalled or dead injector would cut the motors
after ``hold_s`` although the controllers still command (they fly on the
true state then, ``nodes.inputs.measurement.MeasurementInput``). When the
newest faulted command (``sim/motor_cmd``) lags the newest nominal one
(``control/motor_cmd``) by more than ``bypass_s`` of sim time, the plant
applies the nominal command, without actuator faults, and holds the last
wind; it is counted (``bypass_s`` in the stats, event ``injector_bypass``)
and reported by ``aftdo run``: the run's faults were not applied for that
long. It ends when the injector's output is fresh again. 0 turns it off.
Lockstep never bypasses (it waits for the tick).

Loss of control (``stop_on_loss``, default true, as ``core.simulator``; the
rule and its reasons are ``core.loss``): when the state of tick k has tilt >
90 deg, altitude below ``ground_z`` or a non-finite entry, the tick is still
published and its commands awaited, then the run ends (exit 0,
``loss_of_control`` in the stats). The first loss of control is published
once on ``sim/loss_of_control`` (latched JSON ``{"time_s", "reason"}``, so
the bag carries it) whether or not ``stop_on_loss`` ends the run.

Start (readiness handshake, see :mod:`aftdo_ros.topics`): the node waits (at
most ``wait_for_graph_s``) until ``ready_markers`` nodes (default: the four
other graph nodes; with nodes left out, the rest plus the outside nodes,
:mod:`aftdo_ros.outside`, docs/contract.md) have created their ``run/ready``
marker subscription, which a node does once every
one of its publishers is matched by the subscriptions the run expects (graph
sinks, the recorder when ``expect_recorder``, ``extra_subscribers`` such as a
test probe) and its stream inputs have a matched publisher, and until its
own endpoints are matched the same way; it then waits ``start_delay_s``
(default 0) and publishes tick 0. So no subscriber misses tick 0. It exits
(exit code 0) once sim time reaches the duration: the last tick published is
``t_{N-1}``, ``N = duration / Tc``, then the plant advances once more to
``t_N`` (as the offline simulator).
"""
import os
import time
from typing import Optional

import numpy as np
from rclpy.clock import Clock, ClockType

from aftdo_ros import diagnostics
from aftdo_ros import messages as m
from aftdo_ros import serialized as sz
from aftdo_ros import topics as tp
from aftdo_ros.core.loss import crash_code, crash_reason
from aftdo_ros.core.pipeline import PlantStage
from aftdo_ros.nodes.frames import VehicleFrames
from aftdo_ros.nodes.graph_node import GraphNode
from aftdo_ros.nodes.inbox import Inbox
from aftdo_ros.nodes.parameters import desc
from aftdo_ros.nodes.process import run

#: environment variable: ``now`` publishes a realtime tick's side outputs with ``sim/odom``
SIDE_ENV = 'AFTDO_SIM_SIDE'


class SimNode(GraphNode):
    """The plant node (see module docstring)."""

    epoch_source = True

    def __init__(self, **kwargs) -> None:
        super().__init__('sim_node', **kwargs)
        self.declare_parameter('hold_s', 0.5, desc(
            'sim seconds the plant holds the last motor command when none arrives; '
            'after that the motors are cut', fmin=0.0, fmax=60.0))
        self.declare_parameter('wait_for_graph_s', 60.0, desc(
            'wall seconds to wait for the other nodes before giving up (exit code 3)',
            fmin=0.0, fmax=600.0))
        self.declare_parameter('start_delay_s', 0.0, desc(
            'wall seconds to wait after the readiness handshake before tick 0 (not needed '
            'for matching: the handshake waits for matched endpoints)',
            fmin=0.0, fmax=60.0))
        self.declare_parameter('stop_on_loss', True, desc(
            'end the run (exit 0) at a loss of control, as the offline simulator: tilt > 90 '
            'deg or true altitude below ground_z; the crash tick is still published',
            read_only=True))
        self.declare_parameter('ground_z', 0.0, desc(
            'ground altitude for stop_on_loss, m (world z)', read_only=True,
            fmin=-1e6, fmax=1e6))
        self.declare_parameter('bypass_s', 0.1, desc(
            'realtime: when the faulted command (sim/motor_cmd) lags the nominal one '
            '(control/motor_cmd) by more than this many sim seconds, the fault injector is '
            'silent and the nominal command is applied without faults (counted in the '
            'stats as bypass_s); 0 = never', read_only=True, fmin=0.0, fmax=60.0))
        self.declare_parameter('ready_markers', -1, desc(
            'readiness handshake: run/ready marker subscriptions to wait for before tick 0 '
            '(-1: one per other graph node; with outside nodes, aftdo_ros.outside)',
            read_only=True, imin=-1, imax=1000))
        self.declare_parameter('controller_name', '', desc(
            'controller name in run/info ("": the controller family; "external" for an '
            'outside controller, docs/contract.md)', read_only=True))
        self.ready_markers = int(self.get_parameter('ready_markers').value)
        if self.ready_markers < 0:
            # estimator_node runs only with the shared estimator (topics.ready_markers)
            self.ready_markers = tp.ready_markers(self.scenario.estimator)
        self.hold_s = float(self.get_parameter('hold_s').value)
        self.bypass_ns = int(round(float(self.get_parameter('bypass_s').value) * 1e9))
        self.bypassing = False
        self.bypass_ticks = 0
        # read-only: read once, not on every tick
        self.stop_on_loss = bool(self.get_parameter('stop_on_loss').value)
        self.ground_z = float(self.get_parameter('ground_z').value)
        self.loss_of_control = None
        self.add_validator('hold_s', lambda v: None if v >= 0.0 else 'must be >= 0 s')

        self.plant = PlantStage(self.scenario)
        self.warm_up(lambda x0: PlantStage(self.scenario).advance(
            x0[13:17], x0[13:17], np.zeros(3)))
        self.n_ticks = int(self.scenario.n_ticks)
        self.k = 0
        self.inbox = {name: Inbox() for name in ('cmd', 'app', 'wind')}
        state = np.asarray(self.plant.state, dtype=np.float64)
        self.last = {'cmd': state[13:17].copy(), 'app': state[13:17].copy(),
                     'wind': np.zeros(3)}
        self.last_cmd_k = 0
        self.started = False
        self.wait_since = None
        self.inputs_stale = False
        self._t_graph = time.monotonic()
        self._graph_ok_at = None
        self._timer = None
        self.handshake = False  # realtime: waiting for tick 0's inputs
        self.tick_walls = []
        self._side = None       # (state, true disturbance, stamp, joints) not yet published
        #: realtime: the side outputs wait for the tick's command (``$AFTDO_SIM_SIDE=now``: not)
        self.defer_side = os.environ.get(SIDE_ENV, '') != 'now'
        self.declare_parameter('max_lag_ticks', 2, desc(
            'realtime: ticks the plant may advance at once to catch up a late timer; when it '
            'is further behind the wall clock, sim time slows (the schedule is re-based) '
            'instead of jumping ahead', read_only=True, imin=1, imax=100))
        self.declare_parameter('command_wait_s', 0.05, desc(
            'realtime: wall seconds a due tick waits for its inputs (motor commands and '
            'wind stamped at the tick) before it advances with the held ones; after one such '
            'timeout it no longer waits until fresh inputs arrive', fmin=0.0, fmax=10.0,
            read_only=True))
        self.max_lag_ticks = int(self.get_parameter('max_lag_ticks').value)
        self.command_wait_s = float(self.get_parameter('command_wait_s').value)
        self.slowed_s = 0.0          # wall time the schedule was re-based by (sim time slowed)
        self.late_wait_s = 0.0       # wall time spent waiting for late inputs
        self.rt_start_wall = None
        self._late_since = None
        self.inputs_late = False     # realtime: inputs timed out; not waited for until new
        self._late_count = 0         # ... motor commands arrive (reception count then)

        self.subscribe(tp.CONTROL_MOTOR_CMD, lambda msg: self._on_js('cmd', tp.CONTROL_MOTOR_CMD,
                                                                     msg))
        self.subscribe(tp.SIM_MOTOR_CMD, lambda msg: self._on_js('app', tp.SIM_MOTOR_CMD, msg))
        self.subscribe(tp.DISTURBANCE_WIND, self._on_wind)
        for t in (tp.SIM_ODOM, tp.SIM_ROTOR_SPEED, tp.SIM_DISTURBANCE_TRUE, tp.RUN_INFO,
                  tp.SIM_LOSS_OF_CONTROL):
            self.publisher(t)
        if self.lockstep:
            self.publisher(tp.CLOCK)
        self.frames = VehicleFrames(self, self.scenario.params, self.tc)
        self.get_logger().info(
            f'{self.mode} plant, scenario {self.get_parameter("scenario").value}, '
            f'{self.n_ticks} ticks of {self.tc * 1e3:.3f} ms')

    # ------------------------------------------------------------- inputs

    def _on_js(self, key: str, topic, msg) -> None:
        w = self.speeds_or_reject(topic, msg)
        if w is None:
            return
        self.inbox[key].put(m.from_time(msg.header.stamp), w)
        if key == 'cmd' and self._side is not None:
            self._publish_side()
        self._on_input()

    def _on_input(self) -> None:
        if self.lockstep:
            self._try_advance()
        elif self.handshake:
            t_ns = self.tick_stamp(0)
            if all(box.has(t_ns) for box in self.inbox.values()):
                self._begin_realtime()

    def _on_wind(self, msg) -> None:
        w = m.vector_from_msg(msg)
        if not self.finite_or_reject(tp.DISTURBANCE_WIND, w):
            return
        self.inbox['wind'].put(m.from_time(msg.header.stamp), w)
        self._on_input()

    # --------------------------------------------------------------- start

    def _graph_ready(self) -> bool:
        """True once the readiness handshake is complete (``topics`` module docstring).

        Every other graph node has created its ``run/ready`` marker
        subscription (so each of its publishers is matched by every expected
        subscriber: graph sinks, the recorder when ``expect_recorder``, the
        ``extra_subscribers``) and this node's own endpoints are matched the
        same way.
        """
        want = self.ready_markers
        return self.count_subscribers(tp.RUN_READY.name) >= want and not self.unmatched()

    def check_ready(self) -> None:
        """sim_node is the one that waits for the markers; it creates none itself."""

    def run_start(self) -> None:
        """``wait_for_graph_s`` counts from here: in a composed graph the nodes built
        after this one (their JIT warm-up) are in the process by now."""
        self._t_graph = time.monotonic()

    def _start(self) -> None:
        self.started = True
        if not self.lockstep:
            # realtime stamps: the ROS (system) clock at tick 0 + t_k
            self.set_epoch(self.get_clock().now().nanoseconds)
        info = run_info(self)
        self.publish(tp.RUN_INFO, m.json_string(info))
        self.frames.publish_model(self.tick_stamp(0))
        self.get_logger().info('graph ready: starting tick 0')
        self.t0_wall = time.monotonic()
        self._publish_tick()
        if not self.lockstep:
            self.handshake = True

    def _begin_realtime(self) -> None:
        """Realtime: tick 0's inputs are in (or timed out); start the steady schedule.

        Tick 0 is advanced now and tick 1 published now, so the schedule is
        ``t0_wall + k Tc`` with ``t0_wall`` one period back.
        """
        self.handshake = False
        self.tick_walls = []
        self._advance()
        self.t0_wall = time.monotonic() - self.tc
        self.rt_start_wall = self.t0_wall
        if not self.done:
            self._timer = self.guarded_timer(0.5 * self.tc, self._on_timer,
                                             clock=Clock(clock_type=ClockType.STEADY_TIME))

    def poll(self) -> None:
        """Start once the graph is up; in lockstep, enforce the input timeout."""
        now = time.monotonic()
        if not self.started:
            if self._graph_ok_at is None:
                if self._graph_ready():
                    self._graph_ok_at = now
                elif now - self._t_graph > float(self.get_parameter('wait_for_graph_s').value):
                    have = self.count_subscribers(tp.RUN_READY.name)
                    miss = ', '.join(f'{t} {h}/{w}' for t, h, w in self.unmatched())
                    self.get_logger().error(
                        f'graph not ready in time ({have}/{self.ready_markers} nodes '
                        f'ready; unmatched here: {miss or "none"}): giving up')
                    self.exit_code = 3
                    self.done = True
            elif now - self._graph_ok_at >= float(self.get_parameter('start_delay_s').value):
                self._start()
            return
        if self.handshake and now - self.wait_since > self.start_timeout_s:
            self.event('start_timeout', f'tick 0: no {", ".join(self._missing())} after '
                       f'{self.start_timeout_s:.2f} s (start_timeout_s, the start-up bound): '
                       'starting the clock without them')
            self._begin_realtime()
            return
        if self.lockstep and self.wait_since is not None and not self.done:
            limit = (self.tc if self.inputs_stale else
                     self.start_timeout_s if self.k == 0 else self.input_timeout_s)
            if now - self.wait_since > limit:
                if not self.inputs_stale:
                    bound = ('start_timeout_s, the start-up bound; later ticks wait '
                             f'input_timeout_s, {self.input_timeout_s:.2f} s' if self.k == 0
                             else 'input_timeout_s')
                    self.event('start_timeout' if self.k == 0 else 'input_timeout',
                               f'tick {self.k}: no {", ".join(self._missing())} after '
                               f'{limit:.2f} s ({bound}): holding the last command and no '
                               'longer waiting')
                self.inputs_stale = True
                self._advance()

    def _missing(self) -> list:
        """The inputs (cmd, app, wind) of the current tick not yet received."""
        t_ns = self.tick_stamp(self.k)
        return [k for k, box in self.inbox.items() if not box.has(t_ns)]

    # ---------------------------------------------------------------- ticks

    def _publish_tick(self) -> None:
        self._publish_side()
        t_ns = self.tick_stamp(self.k)
        x = np.asarray(self.plant.state, dtype=np.float64)
        if self.lockstep:
            self.publish(tp.CLOCK, sz.clock_cdr(t_ns), t_ns)
        self.publish(tp.SIM_ODOM, sz.odometry_cdr(x, t_ns), t_ns)
        self._side = (x.copy(), np.array(self.plant.d_true, dtype=np.float64), t_ns,
                      self.k % self.position_every == 0)
        if self.lockstep or not self.defer_side:
            self._publish_side()
        self.wait_since = time.monotonic()
        self.tick_walls.append(self.wait_since)
        if self.k % max(1, int(round(self.control_rate_hz))) == 0 and self.k:
            self.get_logger().info(f'sim time {self.k * self.tc:.2f} s')
            self.save_stats()   # the launcher's progress signal (sim_time_s)

    def _publish_side(self) -> None:
        """Publish the pending tick's outputs no graph node takes (rotor speeds, true
        disturbance, ``/tf``, ``joint_states``).

        Lockstep: right after ``sim/odom``. Realtime: once the tick's motor command
        is in (or before the next tick, or at the end), so their publishes are not
        on the state-to-command path: the single-threaded executor runs the
        controllers' callbacks only after this node's timer callback returned.
        """
        side, self._side = self._side, None
        if side is None:
            return
        x, d_true, t_ns, joints = side
        self.publish(tp.SIM_ROTOR_SPEED, sz.joint_state_cdr(x[13:17], t_ns), t_ns)
        self.publish(tp.SIM_DISTURBANCE_TRUE, sz.accel_cdr(d_true, t_ns), t_ns)
        self.frames.publish_tick(x, t_ns, joints=joints)

    def run_drain(self, executor) -> None:
        """A stopped realtime run: the last tick's outputs are published too."""
        self._publish_side()

    def _try_advance(self) -> None:
        if not self.started or self.done:
            return
        t_ns = self.tick_stamp(self.k)
        if all(box.has(t_ns) for box in self.inbox.values()):
            if self.inputs_stale:
                self.get_logger().info(f'tick {self.k}: commands back: waiting for them again')
                self.inputs_stale = False
            self._advance()

    def _injector_silent(self) -> bool:
        """Realtime: True when the newest faulted command lags the newest nominal one by
        more than ``bypass_s`` (the injector stopped forwarding; never in lockstep)."""
        if self.lockstep or self.bypass_ns <= 0:
            return False
        cmd, app = self.inbox['cmd'].latest_ns, self.inbox['app'].latest_ns
        if cmd is None:
            return False
        return app is None or cmd - app > self.bypass_ns

    def _inputs(self):
        """Return (applied, nominal, wind) for tick k by the hold/cut and bypass policies."""
        t_ns = self.tick_stamp(self.k)
        silent = self._injector_silent()
        if silent != self.bypassing:
            self.bypassing = silent
            if silent:
                self.event('injector_bypass', f'tick {self.k}: no faulted command '
                           f'(sim/motor_cmd) for more than {self.bypass_ns * 1e-9:.2f} s while '
                           'nominal commands arrive: applying them without faults')
            else:
                self.get_logger().info(f'tick {self.k}: faulted commands back: bypass over '
                                       f'({self.bypass_ticks * self.tc:.3f} s bypassed so far)')
        vals = {}
        for key, box in self.inbox.items():
            if self.lockstep:
                v = box.get(t_ns)
            else:
                v = box.latest if box.latest_ns is not None else None
            if v is not None:
                self.last[key] = v
                if key == 'cmd':
                    self.last_cmd_k = (self.tick_of(box.latest_ns) if not self.lockstep
                                       else self.k)
            vals[key] = self.last[key]
            box.drop_before(t_ns)
        if (self.k - self.last_cmd_k) * self.tc > self.hold_s:
            self.event('motor_cut', f'tick {self.k}: no motor command for more than '
                       f'{self.hold_s:.2f} s: motors cut')
            zero = np.zeros(4)
            return zero, zero, vals['wind']
        if silent:
            self.bypass_ticks += 1
            return vals['cmd'], vals['cmd'], vals['wind']
        return vals['app'], vals['cmd'], vals['wind']

    def _crashed(self):
        """Return the loss-of-control reason of the current state (``core.loss``), or None."""
        return crash_reason(crash_code(self.plant.state, self.ground_z), self.ground_z)

    def _advance(self) -> None:
        reason = self._crashed() if self.loss_of_control is None else None
        if reason is not None:
            # the event goes on the graph (and into the bag) whether or not the run stops
            self.loss_of_control = {'time_s': self.k * self.tc, 'reason': reason}
            self.publish(tp.SIM_LOSS_OF_CONTROL, m.json_string(self.loss_of_control))
            self.get_logger().warning(
                f'loss of control at t={self.k * self.tc:.3f} s ({reason})'
                + (': ending the run' if self.stop_on_loss else ': going on (stop_on_loss off)'))
            if self.stop_on_loss:
                self.k += 1
                self._finish()
                return
        app, cmd, wind = self._inputs()
        self.plant.advance(app, cmd, wind)
        self.k += 1
        self.wait_since = None
        if self.k >= self.n_ticks:
            self._finish()
            return
        self._publish_tick()

    def _fresh(self) -> bool:
        """Realtime: True when every input of tick k (stamped at or after ``t_k``) is in
        (only the nominal command while the injector is bypassed)."""
        t_ns = self.tick_stamp(self.k)
        boxes = [self.inbox['cmd']] if self._injector_silent() else self.inbox.values()
        return all(box.latest_ns is not None and box.latest_ns >= t_ns for box in boxes)

    def _on_timer(self) -> None:
        """Realtime: advance the ticks that are due, never ahead of the inputs.

        Ticks are due at ``t0_wall + k Tc``. A due tick waits (at most
        ``command_wait_s`` of wall time) for its inputs, the commands the
        controllers computed from its state; after one such timeout it stops
        waiting until motor commands arrive again (a dead controller costs one
        wait, then the hold/cut policy applies; a stalled one costs one wait,
        then every tick waits for its inputs again). A late timer catches up at most
        ``max_lag_ticks`` ticks at once, and only tick by tick as their inputs
        arrive; when the plant is further behind the wall clock the schedule is
        re-based: sim time slows (real-time factor < 1, ``slowed_s`` counted)
        instead of jumping ahead with stale commands.
        """
        now = time.monotonic()
        behind = int((now - self.t0_wall) / self.tc) - self.k
        steps = 0
        arrived = self.sub_counts.get(tp.CONTROL_MOTOR_CMD.name, 0)
        if self.inputs_late and arrived > self._late_count:
            # commands flow again (late or not): wait for each tick's inputs again, so a
            # stall costs one wait and the plant does not run on with held commands
            self.get_logger().info(f'tick {self.k}: commands arriving again')
            self.inputs_late = False
        while behind > 0 and steps < self.max_lag_ticks and not self.done:
            if self._fresh():
                self._late_since = None
            elif not self.inputs_late:
                if self._late_since is None:
                    self._late_since = now
                if now - self._late_since < self.command_wait_s:
                    break                         # wait for this tick's commands
                self.late_wait_s += now - self._late_since
                self._late_since = None
                self.inputs_late = True
                self._late_count = self.sub_counts.get(tp.CONTROL_MOTOR_CMD.name, 0)
                self.event('inputs_late', f'tick {self.k}: no inputs of the tick after '
                           f'{self.command_wait_s:.3f} s: holding the last ones')
            self._advance()
            steps += 1
            behind -= 1
        if behind > self.max_lag_ticks:
            slip = (behind - 1) * self.tc
            self.t0_wall += slip
            self.slowed_s += slip
            self.event('slowed', f'tick {self.k}: {behind} ticks behind the wall clock: sim '
                       'time slowed (real-time factor < 1)')

    def real_time_factor(self) -> Optional[float]:
        """Realtime: sim time over wall time since tick 0 (None before the clock runs).

        While the run goes: ``k Tc`` over the wall time since tick 0. Once it is
        done: over the ticks only (sim time between the first and the last
        published tick over their wall-clock span, i.e. ``wall_tick_rate_hz x
        Tc``), so the time the node takes to stop does not count (the stats of a
        6 s run, written 0.2 s after its last tick, read 0.83 for a tick rate of
        214 Hz = 0.86).
        """
        if self.rt_start_wall is None:
            return None
        if self.done and len(self.tick_walls) > 1:
            rate = self.wall_tick_rate_hz()
            return rate * self.tc if rate > 0 else None
        wall = time.monotonic() - self.rt_start_wall
        return (self.k * self.tc) / wall if wall > 0 else None

    def wall_tick_rate_hz(self) -> float:
        """Ticks per wall s between the first and the last published tick (0 when
        fewer than two ticks or no wall time between them)."""
        if len(self.tick_walls) < 2:
            return 0.0
        span = self.tick_walls[-1] - self.tick_walls[0]
        return (len(self.tick_walls) - 1) / span if span > 0 else 0.0

    def _finish(self) -> None:
        self._publish_side()
        self.done = True
        wall = time.monotonic() - self.t0_wall
        self.get_logger().info(
            f'done: sim time {self.k * self.tc:.3f} s in {wall:.2f} s wall '
            f'(achieved tick rate {self.k / wall if wall > 0 else 0.0:.1f} Hz)')
        if self._timer is not None:
            self._timer.cancel()

    def diagnostic_inputs(self) -> dict:
        """The plant is the source of the tick: judged against its nominal rates."""
        return {}

    def diagnostic_extra(self) -> dict:
        """Tick, sim time and loss of control for ``/diagnostics``."""
        extra = {'tick': str(self.k), 'sim_time_s': f'{self.k * self.tc:.3f}',
                 'started': 'yes' if self.started else 'waiting for the graph'}
        if self.loss_of_control:
            extra['loss_of_control'] = self.loss_of_control
        rtf = self.real_time_factor()
        if rtf is not None:
            extra['real_time_factor'] = f'{rtf:.3f}'
            extra['sim_time_slowed_s'] = f'{self.slowed_s:.3f}'
        return extra

    def stats(self) -> dict:
        """Add the tick count and wall-clock tick rate to the common stats."""
        st = super().stats()
        st['ticks'] = self.k
        st['loss_of_control'] = self.loss_of_control
        st['sim_time_s'] = self.k * self.tc
        rtf = self.real_time_factor()
        if rtf is not None:
            st['real_time_factor'] = rtf
            st['slowed_s'] = self.slowed_s
            st['late_wait_s'] = self.late_wait_s
            # degraded: sim time ran measurably slower than the wall clock
            st['degraded'] = diagnostics.is_degraded(rtf, self.slowed_s)
        if not self.lockstep:
            # sim seconds the nominal commands were applied without faults (injector silent)
            st['bypass_s'] = self.bypass_ticks * self.tc
        if len(self.tick_walls) > 1:
            st['wall_tick_rate_hz'] = self.wall_tick_rate_hz()
        return st


def run_info(node: GraphNode) -> dict:
    """Return the ``run/info`` JSON of the node's scenario and parameters."""
    info = dict(node.scenario.info())
    name = str(node.get_parameter('controller_name').value) \
        if node.has_parameter('controller_name') else ''
    info['controller'] = name or node.controller
    info['observer'] = node.observer
    info['mode'] = node.mode
    info['source'] = 'graph'
    info['stamp_epoch_ns'] = int(node.epoch_ns or 0)
    # the true plant's parameters, for an outside controller (docs/contract.md)
    p = node.scenario.params
    info['vehicle_model'] = {
        'mass': p.mass, 'gravity': p.gravity, 'arm_length': p.arm_length,
        'inertia': [float(v) for v in p.inertia_array], 'k_f': p.k_f, 'k_m': p.k_m,
        'layout': p.layout, 'spin': [int(s) for s in p.spin],
        'omega_min': p.omega_min, 'omega_max': p.omega_max,
        'motor_time_constant': p.motor_time_constant}
    return info


def main(args=None) -> int:
    """Console script ``sim_node``."""
    return run(SimNode, args)
