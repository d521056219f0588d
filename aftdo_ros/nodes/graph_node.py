"""The graph node: parameters, publish counters, readiness, stamp epoch, diagnostics, stats.

Every node is a thin adapter (message -> numpy -> pipeline stage -> message).
:class:`GraphNode` is what they have in common: an ``rclpy`` Node that
declares the common parameters (:mod:`aftdo_ros.nodes.parameters`), validates
runtime changes in an on-set callback, creates publishers/subscriptions from
:mod:`aftdo_ros.topics` (so names and QoS come from one table), counts
publishes and receptions per topic, rejects non-finite inputs, and writes a
stats JSON file at shutdown. It owns no process state (signals, timers of
the process, exit): :mod:`aftdo_ros.nodes.process` runs it.

Time
----
Every stamped message of control tick k carries ``t_k`` (sim time, ns). In
``lockstep`` mode the plant waits for the tick's commands, the nodes wait
(with short wall-clock timeouts) for the inputs of the same stamp, and all
nodes run with ``use_sim_time``. In ``realtime`` mode the plant is driven by a
steady wall-clock timer and every consumer uses the newest inputs, treating an
input as stale when its stamp lags the current tick by more than
``stale_periods`` control periods.
"""
import json
import os
import sys
import time
import traceback
from typing import Callable, Dict, Optional

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node

from aftdo_ros import diagnostics, messages, serialized, topics
from aftdo_ros.core.registry import check_observer, CONTROLLERS, MODES
from aftdo_ros.nodes.parameters import (choice, declare_common, EXECUTORS,
                                        load_scenario_parameter, OBSERVER_PARAM_VALUES,
                                        refuse_change, WholeNumberDoubles)
from aftdo_ros.nodes.process import launcher_died, RunHooks
from aftdo_ros.utils import stall_trace_s

MAX_HELD_INPUTS = 1000        # realtime: inputs held until the stamp epoch is known


class LazyMessage:
    """A message taken raw and not read yet: :meth:`read` gives the message (or view).

    Parameters
    ----------
    data : bytes
        The serialized message.
    reader : callable
        ``reader(data)``: its reader of :mod:`aftdo_ros.serialized`.
    """

    __slots__ = ('data', '_reader')

    def __init__(self, data: bytes, reader: Callable) -> None:
        self.data = data
        self._reader = reader

    def read(self):
        """Return the message read from the bytes (raises on malformed bytes)."""
        return self._reader(self.data)


def read_lazy(msg):
    """Return ``msg`` read when it is a :class:`LazyMessage`, else ``msg`` itself."""
    return msg.read() if isinstance(msg, LazyMessage) else msg


class GraphNode(RunHooks, WholeNumberDoubles, Node):
    """Base class of the graph nodes.

    Stamps: lockstep ``t_k`` (sim time); realtime ``epoch + t_k`` on the ROS
    clock the nodes run on (system time), where ``epoch`` is the plant's ROS
    time at tick 0, sent in ``run/info`` (``stamp_epoch_ns``): a realtime
    consumer holds its inputs (at most :data:`MAX_HELD_INPUTS`) until
    ``run/info`` gave it the epoch.

    Common parameters (all read-only unless noted): ``scenario`` (path or
    name of the scenario YAML, default ``paper_b``), ``mode`` (lockstep|realtime), ``controller``,
    ``observer``, ``seed`` (-1 = the scenario's), ``duration`` (s, <= 0 = the
    scenario's), ``noise_scale`` (< 0 = the scenario's), ``model``
    (scenario|exact), ``executor`` (events|single), ``stats_file`` (JSON written
    at shutdown, '' = none), and the runtime-settable timeouts
    ``input_timeout_s`` (wall s a lockstep consumer waits for a required input),
    ``optional_timeout_s`` (wall s it waits for an optional one: the
    disturbance estimate) and ``stale_periods`` (control periods after which a
    realtime input counts as stale), and ``sensor_qos`` (reliability of the
    stream subscriptions: ``auto``, the default: reliable in lockstep, best
    effort in realtime; or ``reliable`` or ``best_effort``). Doubles take
    whole numbers (:class:`WholeNumberDoubles`).

    Diagnostics: every node publishes ``/diagnostics`` once per second of
    wall time (:mod:`aftdo_ros.diagnostics`); subclasses add key/values with
    :meth:`diagnostic_extra`.
    """

    epoch_source = False   # True for the node that sets the epoch (sim_node)

    def __init__(self, name: str, **kwargs) -> None:
        super().__init__(name, **kwargs)
        self.pub_counts: Dict[str, int] = {}
        self.sub_counts: Dict[str, int] = {}
        self.rejected: Dict[str, int] = {}
        self.events: Dict[str, int] = {}
        self._pubs = {}
        self._subs = []
        self._input_subs = []
        self.done = False
        self.exit_code = 0
        self._closed = False    # set by run_close once the final stats are being written
        self._t_start_wall = time.monotonic()
        self._cpu_start = time.process_time()
        self._first_ns: Dict[str, int] = {}
        self._last_ns: Dict[str, int] = {}
        self._first_wall: Dict[str, float] = {}
        self._last_wall: Dict[str, float] = {}
        self.stall_trace_s = stall_trace_s()
        declare_common(self)
        self.realtime_depth = int(self.get_parameter('realtime_depth').value)
        self.expect_recorder = bool(self.get_parameter('expect_recorder').value)
        self.extra_subscribers = [n.strip() for n in
                                  str(self.get_parameter('extra_subscribers').value).split(',')
                                  if n.strip()]
        self.absent_nodes = tuple(n.strip() for n in
                                  str(self.get_parameter('absent_nodes').value).split(',')
                                  if n.strip())
        self.ready = False
        self._ready_sub = None
        self._validators: Dict[str, Callable] = {}
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self.mode = choice(self, 'mode', MODES)
        self.controller = choice(self, 'controller', CONTROLLERS)
        self.observer = choice(self, 'observer', OBSERVER_PARAM_VALUES)
        self.observer = check_observer(self.observer, self.controller)
        self.executor_kind = choice(self, 'executor', EXECUTORS)
        self.sensor_qos = choice(self, 'sensor_qos', ('auto',) + topics.SENSOR_QOS)
        self.lockstep = self.mode == 'lockstep'
        if self.sensor_qos == 'auto':
            self.sensor_qos = 'reliable' if self.lockstep else 'best_effort'
        self.input_timeout_s = float(self.get_parameter('input_timeout_s').value)
        self.optional_timeout_s = float(self.get_parameter('optional_timeout_s').value)
        self.start_timeout_s = float(self.get_parameter('start_timeout_s').value)
        self.stale_periods = int(self.get_parameter('stale_periods').value)
        self.scenario = load_scenario_parameter(self)
        # Stamps: lockstep t_k (sim time); realtime epoch + t_k on the ROS (system) clock, the
        # epoch from run/info (sim_node sets its own); inputs before it are held.
        self.epoch_ns: Optional[int] = 0 if self.lockstep else None
        self._held_inputs = []
        self._held_since: Optional[float] = None
        self.control_rate_hz = float(self.scenario.control_hz)
        self.position_rate_hz = float(self.scenario.position_hz)
        self.tc = 1.0 / self.control_rate_hz
        self.tc_ns = int(round(self.tc * 1e9))
        self.position_every = int(self.scenario.position_every)
        self._diag_prev = diagnostics.first_snapshot(time.monotonic())
        self.publisher(topics.DIAGNOSTICS)
        if self.epoch_ns is None and not self.epoch_source:
            self._run_info_sub = self.create_subscription(
                topics.message_class(topics.RUN_INFO), topics.RUN_INFO.name, self._on_run_info,
                topics.qos_profile(topics.RUN_INFO))
        self._diag_timer = self.guarded_timer(
            1.0 / topics.DIAGNOSTICS_HZ, self.publish_diagnostics,
            clock=Clock(clock_type=ClockType.STEADY_TIME))

    # ---------------------------------------------------------------- params

    def add_validator(self, name: str, check: Callable) -> None:
        """Register ``check(value) -> reason | None`` for runtime changes of ``name``."""
        self._validators[name] = check

    def _on_set_parameters(self, params) -> SetParametersResult:
        refused = refuse_change(params, self._validators)
        if refused is not None:
            return refused
        for p in params:
            if p.name == 'input_timeout_s':
                self.input_timeout_s = float(p.value)
            elif p.name == 'optional_timeout_s':
                self.optional_timeout_s = float(p.value)
            elif p.name == 'stale_periods':
                self.stale_periods = int(p.value)
        return SetParametersResult(successful=True)

    # ------------------------------------------------------------ pub / sub

    def publisher(self, topic: topics.Topic):
        """Create (once) and return the publisher of ``topic`` with the table's QoS."""
        if topic.name not in self._pubs:
            self._pubs[topic.name] = self.create_publisher(
                topics.message_class(topic), topic.name, topics.qos_profile(topic))
            self.pub_counts[topic.name] = 0
        return self._pubs[topic.name]

    def publish(self, topic: topics.Topic, msg, t_ns: Optional[int] = None) -> None:
        """Publish ``msg`` on ``topic`` and count it (``t_ns``: its stamp, for rate stats)."""
        if self.stall_trace_s:
            t0 = time.perf_counter()
            self.publisher(topic).publish(msg)
            self.trace_stall(f'publish on {topic.name}', time.perf_counter() - t0)
        else:
            self.publisher(topic).publish(msg)
        self.pub_counts[topic.name] += 1
        if t_ns is not None:
            self._first_ns.setdefault(topic.name, t_ns)
            self._last_ns[topic.name] = t_ns
            now = time.monotonic()
            self._first_wall.setdefault(topic.name, now)
            self._last_wall[topic.name] = now

    def subscribe(self, topic: topics.Topic, callback: Callable, ready_check: bool = True,
                  lazy: bool = False):
        """Subscribe to ``topic`` (table QoS) with a one-argument callback, counting receptions.

        ``ready_check``: the readiness handshake waits until the subscription has
        a matched publisher (stream inputs); False for one made mid-flight (a
        fallback). ``lazy``: a topic taken raw (``serialized.FAST_READERS``) is
        given to the callback unread, as a :class:`LazyMessage` (a subscription
        whose messages are mostly dropped: the truth fallback's). Returns the
        subscription.
        """
        self.sub_counts.setdefault(topic.name, 0)
        stream = topic.qos == topics.QOS_STREAM
        qos = topics.qos_profile(topic, self.sensor_qos if stream else None)
        if not self.lockstep and stream:
            # realtime: a consumer that falls behind skips to the newest inputs
            qos.depth = self.realtime_depth

        # a user command carries no stamp and is applied at the node's own time, so it
        # never waits for the stamp epoch (holding it could drop it past MAX_HELD_INPUTS)
        held = topic.qos != topics.QOS_COMMAND
        # odometry is taken serialized and read by serialized.odometry_view_from_cdr (rclpy's
        # deserialization of its covariances, or building the message, costs several times more)
        reader = serialized.FAST_READERS.get(topic.type_name)
        reader = getattr(serialized, reader) if reader else None

        def _cb(msg, _name=topic.name):
            self.sub_counts[_name] += 1
            if reader is not None and isinstance(msg, bytes):   # (a message: given as is)
                if lazy:
                    msg = LazyMessage(msg, reader)
                else:
                    try:
                        msg = reader(msg)
                    except Exception as exc:  # noqa: BLE001 - no message may kill the node
                        self.callback_failed(topic, exc)
                        return
            if held and self.epoch_ns is None:
                if len(self._held_inputs) < MAX_HELD_INPUTS:
                    self._held_inputs.append((_guarded, msg))
                return
            _guarded(msg)

        def _guarded(msg, _topic=topic, _cb=callback):
            t0 = time.perf_counter() if self.stall_trace_s else 0.0
            try:
                _cb(msg)
            except Exception as exc:  # noqa: BLE001 - no message may kill the node
                self.callback_failed(_topic, exc)
            if self.stall_trace_s:
                self.trace_stall(f'callback of {_topic.name}', time.perf_counter() - t0)
        sub = self.create_subscription(topics.message_class(topic), topic.name, _cb, qos,
                                       raw=reader is not None)
        self._subs.append(sub)
        if ready_check:
            self._input_subs.append((topic, sub))
        return sub

    # ------------------------------------------------------------ readiness

    def expected_subscribers(self) -> Dict[str, int]:
        """Return ``{topic name: matched subscriptions wanted}`` for each volatile publisher.

        Graph sinks of the topic (:func:`aftdo_ros.topics.graph_subscribers`),
        plus one for the recorder (``expect_recorder``), plus one per
        occurrence in ``extra_subscribers``. Transient-local topics,
        ``/diagnostics`` and ``/clock`` are left out: a late subscriber of the
        first still gets the history, a health report may be missed, and the
        clock is only sim time for rclpy's time source.
        """
        rec = 1 if self.expect_recorder else 0
        out = {}
        for name in self._pubs:
            t = topics.get(name)
            if t.qos == topics.QOS_LATCHED or t.name in (topics.CLOCK.name,
                                                         topics.DIAGNOSTICS.name):
                continue   # /diagnostics: health reports, no reason to hold the start
            out[name] = (topics.graph_subscribers(t, self.absent_nodes, self.scenario.estimator)
                         + rec
                         + self.extra_subscribers.count(name))
        return out

    def unmatched(self) -> list:
        """Return the endpoints not yet matched: ``[(topic, have, want), ...]``.

        Publisher side: ``get_subscription_count()`` (subscriptions matched by
        this node's writer, which is what makes a volatile message reach them)
        against :meth:`expected_subscribers`. Subscription side: every stream
        input has a matched publisher (``get_publisher_count()``).
        """
        out = []
        for name, want in self.expected_subscribers().items():
            have = self._pubs[name].get_subscription_count()
            if have < want:
                out.append((name, have, want))
        for t, sub in self._input_subs:
            if t.qos != topics.QOS_STREAM:
                continue
            have = sub.get_publisher_count()
            if have < 1:
                out.append((t.name, have, 1))
        return out

    def check_ready(self) -> None:
        """Create the ``run/ready`` marker subscription once every endpoint is matched."""
        if self.ready or self.unmatched():
            return
        self.ready = True
        self._ready_sub = self.create_subscription(
            topics.message_class(topics.RUN_READY), topics.RUN_READY.name, lambda _msg: None,
            topics.qos_profile(topics.RUN_READY))
        self.get_logger().info('endpoints matched: ready ('
                               + ', '.join(f'{k} {v}' for k, v in
                                           sorted(self.expected_subscribers().items())) + ')')

    def flush(self, timeout_s: float = 1.0) -> bool:
        """Wait (at most ``timeout_s`` wall s in all) until every published message is acked.

        Called before the node is destroyed, so the last messages of a run
        (sim_node's final tick) reach every reliable subscriber, the recorder
        included, instead of dying with the writer. Returns False (and logs)
        when some publisher was not fully acknowledged in time.
        """
        if launcher_died():
            timeout_s = 0.0     # every peer dies with the launcher: nobody left to ack
        deadline = time.monotonic() + timeout_s
        late = []
        for name, pub in self._pubs.items():
            left = max(0.0, deadline - time.monotonic())
            try:
                acked = pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))
            except Exception:  # noqa: BLE001 - context already shut down: nothing to wait for
                acked = True
            if not acked:
                late.append(name)
        if late:
            self.get_logger().warning(f'not acknowledged by every subscriber within '
                                      f'{timeout_s:.1f} s: {", ".join(late)}')
        return not late

    def trace_stall(self, what: str, took_s: float) -> None:
        """Log ``what`` when it took more than ``$AFTDO_STALL_TRACE_S`` (wall s), with the
        wall time (``time.time()``) at its end, so the logs of several nodes line up."""
        if self.stall_trace_s and took_s > self.stall_trace_s:
            self.get_logger().warning(f'stall trace: {what} took {took_s * 1e3:.1f} ms '
                                      f'(ended at wall {time.time():.3f})')

    def callback_failed(self, topic: Optional[topics.Topic], exc: BaseException) -> None:
        """Count a callback that raised: reject its message, log the first tracebacks.

        Every subscription and timer callback goes through this guard, so no
        input can end the node; the count is in the stats (``rejected`` and
        ``events.callback_error``).
        """
        n = self.events.get('callback_error', 0) + 1
        self.events['callback_error'] = n
        if topic is not None:
            self.reject(topic, f'error handling the message: {type(exc).__name__}: '
                               f'{str(exc)[:200]}')
        if n <= 3:
            self.get_logger().error('callback error (#%d):\n%s' % (
                n, ''.join(traceback.format_exception(type(exc), exc, exc.__traceback__))))

    def guarded_timer(self, period_s: float, callback: Callable, **kwargs):
        """``create_timer`` with the callback guarded like the subscriptions'."""
        def _cb(_fn=callback):
            try:
                _fn()
            except Exception as exc:  # noqa: BLE001 - a timer error must not kill the node
                self.callback_failed(None, exc)
        return self.create_timer(period_s, _cb, **kwargs)

    def reject(self, topic: topics.Topic, why: str) -> None:
        """Count and log (throttled to the first few) an input rejected from ``topic``."""
        n = self.rejected.get(topic.name, 0) + 1
        self.rejected[topic.name] = n
        if n <= 5 or n % 1000 == 0:
            self.get_logger().warning(f'rejected input #{n} on {topic.name}: {why}')

    def event(self, key: str, text: str) -> None:
        """Count an event (timeout, stale input...) and log its first occurrences."""
        n = self.events.get(key, 0) + 1
        self.events[key] = n
        if n <= 3 or n % 1000 == 0:
            self.get_logger().warning(f'{text} (#{n})')

    def finite_or_reject(self, topic: topics.Topic, *arrays) -> bool:
        """Return True when all arrays are finite, else reject the message and return False."""
        if messages.all_finite(*arrays):
            return True
        self.reject(topic, 'non-finite value (NaN or inf)')
        return False

    def speeds_or_reject(self, topic: topics.Topic, msg) -> Optional[np.ndarray]:
        """Return the rotor speeds (4,) rad/s of a JointState, or None after rejecting it.

        Rejected (counted and logged): a message without exactly motor1..motor4,
        or with a NaN/inf speed.
        """
        try:
            w = messages.speeds_from_joint_state(msg)
        except ValueError as exc:
            self.reject(topic, str(exc))
            return None
        return w if self.finite_or_reject(topic, w) else None

    def tick_stamp(self, k: int) -> int:
        """Return the stamp (ns) of control tick ``k``: ``epoch + round(k * Tc * 1e9)``."""
        return self.epoch_ns + messages.tick_stamp(k, self.tc)

    def tick_of(self, t_ns: int) -> int:
        """Return the control-tick index of stamp ``t_ns``."""
        return messages.tick_index(t_ns - self.epoch_ns, self.tc)

    # ------------------------------------------------------- realtime epoch

    def set_epoch(self, epoch_ns: int) -> None:
        """Fix the stamp epoch (ns on the ROS clock) and deliver the inputs held until now."""
        self.epoch_ns = int(epoch_ns)
        held, self._held_inputs = self._held_inputs, []
        if held:
            self.get_logger().info(f'stamp epoch {self.epoch_ns} ns: delivering {len(held)} '
                                   'input(s) held until run/info')
        for cb, msg in held:
            cb(msg)

    def check_epoch(self) -> None:
        """Realtime without ``run/info`` (an external odometry source, no sim_node).

        When inputs have waited ``input_timeout_s`` of wall time for the epoch,
        the stamp of the first held input becomes the epoch (``t = 0`` there).
        """
        if self.epoch_ns is not None or self.epoch_source or not self._held_inputs:
            return
        now = time.monotonic()
        if self._held_since is None:
            self._held_since = now
            return
        if now - self._held_since < self.input_timeout_s:
            return
        stamp = next((messages.from_time(m.header.stamp) for _cb, m in self._held_inputs
                      if hasattr(m, 'header')), 0)
        self.event('no_run_info', f'no run/info after {self.input_timeout_s:.2f} s: the first '
                   f'input stamp {stamp} ns is t = 0')
        self.set_epoch(stamp)

    def _on_run_info(self, msg) -> None:
        if self.epoch_ns is not None:
            return
        try:
            epoch = int(json.loads(msg.data).get('stamp_epoch_ns', 0))
        except (ValueError, TypeError, AttributeError):
            self.reject(topics.RUN_INFO, 'run/info without a readable stamp_epoch_ns')
            return
        self.set_epoch(epoch)

    def t_of(self, t_ns: int) -> float:
        """Return ``t_k`` (s) of stamp ``t_ns`` exactly as the plant stage computes it."""
        return messages.tick_time(self.tick_of(t_ns), self.tc)

    def warm_up(self, call: Callable) -> None:
        """Run ``call(x0)`` on a scratch stage so JIT compilation happens before tick 0.

        ``x0`` is the scenario's initial state (17,). Keeps the first lockstep
        tick from timing out while numba compiles.
        """
        t0 = time.monotonic()
        call(np.asarray(self.scenario.initial_state(), dtype=np.float64))
        self.get_logger().info(f'warm-up (JIT) {time.monotonic() - t0:.2f} s')

    # ----------------------------------------------------------- diagnostics

    def diagnostic_extra(self) -> dict:
        """Return node-specific key/values of the diagnostics (override)."""
        return {}

    def diagnostic_nominal(self) -> Dict[str, float]:
        """Return ``{topic: nominal Hz}`` of the periodic topics this node publishes."""
        out = {}
        for name in self.pub_counts:
            rate = topics.nominal_rate_hz(topics.get(name), self.control_rate_hz,
                                          self.position_rate_hz)
            if rate is not None and name != topics.DIAGNOSTICS.name:
                out[name] = rate
        return out

    def diagnostic_inputs(self) -> Dict[str, float]:
        """Return ``{topic: nominal Hz}`` of the periodic inputs that drive this node.

        A consumer's output rate is judged against what its inputs delivered;
        a source node (sim_node) returns ``{}`` and is judged against nominal.
        A fallback subscription made mid-flight (``sim/odom``) does not count.
        """
        out = {}
        for name in dict.fromkeys(t.name for t, _sub in self._input_subs):
            rate = topics.nominal_rate_hz(topics.get(name), self.control_rate_hz,
                                          self.position_rate_hz)
            if rate is not None:
                out[name] = rate
        return out

    def publish_diagnostics(self) -> None:
        """Publish this node's ``/diagnostics`` status of the last window (1 Hz timer)."""
        now = diagnostics.snapshot(time.monotonic(), self.pub_counts, self.rejected,
                                   self.events, self.sub_counts)
        window = diagnostics.Window(self._diag_prev, now, self.diagnostic_nominal(),
                                    realtime=not self.lockstep,
                                    extra=self.diagnostic_extra(),
                                    inputs=self.diagnostic_inputs())
        self._diag_prev = now
        name = self.get_fully_qualified_name()
        self.publish(topics.DIAGNOSTICS, diagnostics.diagnostic_array(
            name, window, self.get_clock().now().nanoseconds))

    # ----------------------------------------------------------------- loop

    def poll(self) -> None:
        """Called after every executor wake-up: check wall-clock deadlines (override)."""

    def stats(self) -> dict:
        """Return the node's counters as a JSON-able dict."""
        wall = time.monotonic() - self._t_start_wall
        rates = {}
        for name, first in self._first_ns.items():
            span = (self._last_ns[name] - first) * 1e-9
            if span > 0:
                rates[name] = (self.pub_counts[name] - 1) / span
        wall_rates = {}
        for name, first in self._first_wall.items():
            span = self._last_wall[name] - first
            if span > 0:
                wall_rates[name] = (self.pub_counts[name] - 1) / span
        return {'node': self.get_name(), 'wall_rates_hz': wall_rates,
                'namespace': self.get_namespace(),
                'mode': self.mode, 'published': dict(self.pub_counts),
                'received': dict(self.sub_counts), 'rejected': dict(self.rejected),
                'events': dict(self.events), 'stamp_rates_hz': rates,
                'wall_s': wall, 'cpu_s': time.process_time() - self._cpu_start,
                'exit_code': self.exit_code, 'closed': self._closed}

    def write_stats(self) -> None:
        """Log the publish counts and write ``stats_file`` if set."""
        st = self.stats()
        rates = st['wall_rates_hz']
        counts = ', '.join(f'{k}={v}' + (f' ({rates[k]:.1f} Hz)' if k in rates else '')
                           for k, v in sorted(st['published'].items()))
        print(f'[{self.get_name()}] published: {counts or "nothing"}; '
              f'rejected: {st["rejected"] or 0}; events: {st["events"] or 0}',
              file=sys.stderr, flush=True)
        self.save_stats(st)

    def save_stats(self, st: Optional[dict] = None) -> None:
        """Write ``st`` (default: :meth:`stats`) to ``stats_file`` if set, atomically
        (a reader sees the previous or the new file, never half of one)."""
        path = str(self.get_parameter('stats_file').value)
        if not path:
            return
        st = self.stats() if st is None else st
        try:
            os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
            tmp = f'{path}.tmp'
            with open(tmp, 'w') as fh:
                json.dump(st, fh, indent=1, sort_keys=True)
            os.replace(tmp, path)
        except OSError as exc:   # disk full, read-only folder: one line, no traceback
            print(f'[{self.get_name()}] error: stats not written to {path}: '
                  f'{exc.strerror or exc}', file=sys.stderr, flush=True)
