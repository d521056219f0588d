"""Scaffolding shared by the five graph nodes: parameters, publish counters, inboxes, main loop.

Every node is a thin adapter (message -> numpy -> pipeline stage -> message).
This module holds what they have in common:

* :class:`GraphNode`: an ``rclpy`` Node that declares the common parameters
  (each with a ``ParameterDescriptor``), validates runtime changes in an
  on-set callback, creates publishers/subscriptions from :mod:`aftdo_ros.topics`
  (so names and QoS come from one table), counts publishes and receptions per
  topic, rejects non-finite inputs, and writes a stats JSON file at shutdown.
* :class:`Inbox`: messages of one input topic keyed by stamp, for the lockstep
  matching of inputs to ticks.
* :func:`run`: the console-script main loop: the Jazzy shutdown pattern with
  an ``EventsExecutor`` ``spin_once`` loop (``SingleThreadedExecutor`` when the
  ``executor`` parameter or ``AFTDO_EXECUTOR`` says ``single``), SIGINT and
  SIGTERM both ending the loop so the process exits 0 without a traceback.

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
from collections import OrderedDict
import faulthandler
import json
import math
import os
import signal
import sys
import time
from typing import Callable, Dict, Optional

import numpy as np
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                ParameterType, SetParametersResult)
import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from aftdo_ros import diagnostics, messages, topics
from aftdo_ros.core.errors import ConfigError
from aftdo_ros.core.paths import resolve
from aftdo_ros.core.registry import CONTROLLERS, MODES, OBSERVER_CHOICES
from aftdo_ros.core.scenario import load_scenario
from aftdo_ros.nodes import entry

EXECUTORS = ('events', 'single')
OBSERVERS = ('default',) + OBSERVER_CHOICES
MAX_HELD_INPUTS = 1000        # realtime: inputs held until the stamp epoch is known
DEFAULT_SCENARIO = 'paper_b'   # what a bare `ros2 run aftdo_ros sim_node` flies (launch default)


class WholeNumberDoubles:
    """Node mixin: a double parameter also takes a whole number (``-p duration:=3``).

    ROS 2 types a command-line or YAML value ``3`` as INTEGER, and a parameter
    declared with a double default then refuses it ("expecting type 'DOUBLE'").
    Declaring one with a float default converts an INTEGER override to DOUBLE
    first, and a pre-set callback does the same for runtime changes
    (``ros2 param set /sim_node hold_s 1``), so the declared type and its
    ``floating_point_range`` stay as they are.
    """

    def declare_parameter(self, name, value=None, descriptor=None, ignore_override=False):
        """Declare ``name``; an INTEGER override of a float default becomes a double."""
        if isinstance(value, float):
            overrides = getattr(self, '_parameter_overrides', None)
            over = overrides.get(name) if overrides is not None else None
            if over is not None and over.type_ == Parameter.Type.INTEGER:
                overrides[name] = Parameter(name, Parameter.Type.DOUBLE, float(over.value))
        if not getattr(self, '_whole_numbers_hooked', False):
            self._whole_numbers_hooked = True
            self.add_pre_set_parameters_callback(self._integers_to_doubles)
        return super().declare_parameter(name, value, descriptor, ignore_override)

    def _integers_to_doubles(self, params):
        out = []
        for p in params:
            if (p.type_ == Parameter.Type.INTEGER and self.has_parameter(p.name)
                    and self.get_parameter(p.name).type_ == Parameter.Type.DOUBLE):
                p = Parameter(p.name, Parameter.Type.DOUBLE, float(p.value))
            out.append(p)
        return out


def _desc(description: str, *, read_only: bool = False, fmin: Optional[float] = None,
          fmax: Optional[float] = None, imin: Optional[int] = None,
          imax: Optional[int] = None) -> ParameterDescriptor:
    d = ParameterDescriptor(description=description, read_only=read_only)
    if fmin is not None:
        d.floating_point_range = [FloatingPointRange(from_value=float(fmin),
                                                     to_value=float(fmax), step=0.0)]
    if imin is not None:
        d.integer_range = [IntegerRange(from_value=int(imin), to_value=int(imax), step=1)]
    return d


class Inbox:
    """Latest messages of one input, keyed by stamp (ns), bounded in size.

    Parameters
    ----------
    keep : int
        Number of distinct stamps kept (oldest dropped first).
    """

    def __init__(self, keep: int = 256) -> None:
        self._items: 'OrderedDict[int, object]' = OrderedDict()
        self._keep = int(keep)
        self.latest = None
        self.latest_ns: Optional[int] = None
        self.latest_wall: Optional[float] = None

    def put(self, t_ns: int, value) -> None:
        """Store ``value`` stamped ``t_ns`` (ns) and make it the latest."""
        self._items[t_ns] = value
        while len(self._items) > self._keep:
            self._items.popitem(last=False)
        if self.latest_ns is None or t_ns >= self.latest_ns:
            self.latest, self.latest_ns = value, t_ns
        self.latest_wall = time.monotonic()

    def has(self, t_ns: int) -> bool:
        """Return True when a value stamped exactly ``t_ns`` is held."""
        return t_ns in self._items

    def get(self, t_ns: int):
        """Return the value stamped ``t_ns`` or None."""
        return self._items.get(t_ns)

    def drop_before(self, t_ns: int) -> None:
        """Forget values stamped earlier than ``t_ns``."""
        for key in [k for k in self._items if k < t_ns]:
            del self._items[key]

    def fresh(self, t_ns: int, max_lag_ns: int) -> bool:
        """Return True when the latest value is at most ``max_lag_ns`` older than ``t_ns``."""
        return self.latest_ns is not None and t_ns - self.latest_ns <= max_lag_ns


class RunHooks:
    """What :func:`run` asks of a node (defaults: a graph node, see :class:`GraphNode`).

    Class attributes ``run_errors`` (exceptions that end the run with exit code 2
    and a one-line message instead of a traceback) and ``run_error_prefix`` (the
    message's prefix), and the methods below.
    """

    run_errors = (ValueError, ParameterException)   # ConfigError, bad parameters
    run_error_prefix = ''
    run_spin_s = 0.02

    def run_start(self) -> None:
        """Called once the node is in its executor, before the first spin."""

    def run_step(self) -> None:
        """Called after every ``spin_once``."""
        self.check_ready()
        self.check_epoch()
        self.poll()

    def run_drain(self, executor) -> None:
        """Called after the loop ended (a stop signal or ``done``)."""

    def run_close(self) -> None:
        """Called last, before ``destroy_node`` (even after an error)."""
        # the last messages (a finished run's final tick, a stopped node's last
        # /diagnostics) wait up to 1 s to be acked: the launcher stops the recorder
        # after the graph nodes, and 0.2 s lost a stopped node's last two reports
        # on a loaded machine; nobody is waited for when the launcher died (flush)
        self.flush(1.0)
        self._closed = True     # the final stats: what the node did is all written
        self.write_stats()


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
        self._warned = set()

        self.declare_parameter('scenario', DEFAULT_SCENARIO, _desc(
            'scenario YAML: a file path or a name in config/scenarios', read_only=True))
        self.declare_parameter('mode', 'lockstep', _desc(
            'lockstep (plant waits for each tick\'s commands, /clock published) or realtime '
            '(wall-clock timer)', read_only=True))
        self.declare_parameter('controller', 'aftdo', _desc(
            'controller family: aftdo|smc|smc_robust|adrc|pid', read_only=True))
        self.declare_parameter('observer', 'default', _desc(
            'disturbance observer: aftdo|ndo|eso|none|default (the family\'s default)',
            read_only=True))
        self.declare_parameter('seed', -1, _desc(
            'random seed of the run (-1 = the scenario\'s seed)', read_only=True,
            imin=-1, imax=2 ** 31 - 1))
        self.declare_parameter('duration', 0.0, _desc(
            'run duration, s of sim time (<= 0: the scenario\'s)', read_only=True,
            fmin=-1.0, fmax=1e6))
        self.declare_parameter('noise_scale', -1.0, _desc(
            'scale of the scenario\'s sensor noise sigmas (0 = no noise; < 0 = the '
            'scenario\'s)', read_only=True, fmin=-1.0, fmax=1e3))
        self.declare_parameter('model', 'scenario', _desc(
            'nominal model of the controllers: scenario (its model: section) or exact '
            '(the plant itself)', read_only=True))
        self.declare_parameter('executor', os.environ.get('AFTDO_EXECUTOR', 'events'), _desc(
            'executor: events (rclpy.experimental.EventsExecutor) or single '
            '(SingleThreadedExecutor)', read_only=True))
        self.declare_parameter('stats_file', '', _desc(
            'path of a JSON file the node writes its publish/receive counts to at '
            'shutdown (empty: none)', read_only=True))
        self.declare_parameter('input_timeout_s', 2.0, _desc(
            'lockstep: wall-clock seconds to wait for a required input of the current tick '
            'before proceeding with the last one (logged)', fmin=0.01, fmax=60.0))
        self.declare_parameter('optional_timeout_s', 1.0, _desc(
            'lockstep: wall-clock seconds to wait for the disturbance estimate of the current '
            'tick before running without compensation (logged)', fmin=0.0, fmax=60.0))
        self.declare_parameter('stale_periods', 10, _desc(
            'realtime: an input whose stamp lags the current tick by more than this many '
            'control periods is stale', imin=1, imax=10000))
        self.declare_parameter('realtime_depth', 1, _desc(
            'realtime: history depth (messages) of the stream subscriptions, so a consumer '
            'that falls behind skips to the newest inputs (lockstep: the table depth)',
            read_only=True, imin=1, imax=10000))
        self.declare_parameter('sensor_qos', 'auto', _desc(
            'reliability of the stream inputs (sensors/odom, commands, setpoints): auto '
            '(lockstep reliable, every tick counts; realtime best_effort, the newest input '
            'counts: a reliable input that lost a packet delivers nothing newer until the '
            'repair, measured 1.0-1.2 s), reliable, or best_effort (also takes best-effort '
            'sources: PX4, MAVROS, Aerostack2 odometry)', read_only=True))
        self.realtime_depth = int(self.get_parameter('realtime_depth').value)
        self.declare_parameter('expect_recorder', False, _desc(
            'readiness handshake: the run records, so every publisher waits for the '
            'recorder\'s subscription too', read_only=True))
        self.declare_parameter('extra_subscribers', '', _desc(
            'readiness handshake: comma-separated topic names, one more expected subscriber '
            'per occurrence (e.g. a test probe), waited for before tick 0', read_only=True))
        self.expect_recorder = bool(self.get_parameter('expect_recorder').value)
        self.extra_subscribers = [n.strip() for n in
                                  str(self.get_parameter('extra_subscribers').value).split(',')
                                  if n.strip()]
        self.ready = False
        self._ready_sub = None
        self._validators: Dict[str, Callable] = {}
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self.mode = self._choice('mode', MODES)
        self.controller = self._choice('controller', CONTROLLERS)
        self.observer = self._choice('observer', OBSERVERS)
        if self.observer == 'default':
            from aftdo_ros.core.pipeline import check_observer
            self.observer = check_observer('default', self.controller)
        self.executor_kind = self._choice('executor', EXECUTORS)
        self.sensor_qos = self._choice('sensor_qos', ('auto',) + topics.SENSOR_QOS)
        self.lockstep = self.mode == 'lockstep'
        if self.sensor_qos == 'auto':
            self.sensor_qos = 'reliable' if self.lockstep else 'best_effort'
        self.input_timeout_s = float(self.get_parameter('input_timeout_s').value)
        self.optional_timeout_s = float(self.get_parameter('optional_timeout_s').value)
        self.stale_periods = int(self.get_parameter('stale_periods').value)
        self.scenario = self._load_scenario()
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
        from rclpy.clock import Clock, ClockType
        self._diag_timer = self.guarded_timer(
            1.0 / topics.DIAGNOSTICS_HZ, self.publish_diagnostics,
            clock=Clock(clock_type=ClockType.STEADY_TIME))

    # ---------------------------------------------------------------- params

    def _choice(self, name: str, allowed) -> str:
        value = str(self.get_parameter(name).value)
        if value not in allowed:
            raise ConfigError(f'parameter {name}: {value!r} is not one of {", ".join(allowed)}')
        return value

    def add_validator(self, name: str, check: Callable) -> None:
        """Register ``check(value) -> reason | None`` for runtime changes of ``name``."""
        self._validators[name] = check

    def _on_set_parameters(self, params) -> SetParametersResult:
        for p in params:
            if p.type_ in (ParameterType.PARAMETER_DOUBLE,) and not math.isfinite(p.value):
                return SetParametersResult(successful=False,
                                           reason=f'{p.name}: {p.value} is not finite')
            check = self._validators.get(p.name)
            if check is not None:
                reason = check(p.value)
                if reason:
                    return SetParametersResult(successful=False, reason=f'{p.name}: {reason}')
        for p in params:
            if p.name == 'input_timeout_s':
                self.input_timeout_s = float(p.value)
            elif p.name == 'optional_timeout_s':
                self.optional_timeout_s = float(p.value)
            elif p.name == 'stale_periods':
                self.stale_periods = int(p.value)
        return SetParametersResult(successful=True)

    def _load_scenario(self):
        """Load the scenario parameter (with the seed/duration overrides)."""
        path = str(self.get_parameter('scenario').value)
        if not path:
            raise ConfigError('parameter scenario: empty (give a scenario name or path)')
        seed = int(self.get_parameter('seed').value)
        duration = float(self.get_parameter('duration').value)
        noise_scale = float(self.get_parameter('noise_scale').value)
        model = str(self.get_parameter('model').value)
        sc = load_scenario(str(resolve('scenarios', path)), seed=None if seed < 0 else seed,
                           duration=None if duration <= 0 else duration)
        return sc.with_benchmark(noise_scale=None if noise_scale < 0 else noise_scale,
                                 model=model)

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
        self.publisher(topic).publish(msg)
        self.pub_counts[topic.name] += 1
        if t_ns is not None:
            self._first_ns.setdefault(topic.name, t_ns)
            self._last_ns[topic.name] = t_ns
            now = time.monotonic()
            self._first_wall.setdefault(topic.name, now)
            self._last_wall[topic.name] = now

    def subscribe(self, topic: topics.Topic, callback: Callable, ready_check: bool = True):
        """Subscribe to ``topic`` (table QoS) with a one-argument callback, counting receptions.

        ``ready_check``: the readiness handshake waits until the subscription has
        a matched publisher (stream inputs); False for one made mid-flight (a
        fallback). Returns the subscription.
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
        # odometry is taken serialized and read by messages.odometry_from_cdr (rclpy's
        # deserialization of its covariances costs several times more)
        reader = messages.FAST_READERS.get(topic.type_name)
        reader = getattr(messages, reader) if reader else None

        def _cb(msg, _name=topic.name):
            self.sub_counts[_name] += 1
            if reader is not None:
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
            try:
                _cb(msg)
            except Exception as exc:  # noqa: BLE001 - no message may kill the node
                self.callback_failed(_topic, exc)
        sub = self.create_subscription(topics.message_class(topic), topic.name, _cb, qos,
                                       raw=reader is not None)
        self._subs.append(sub)
        if ready_check:
            self._input_subs.append((topic, sub))
        return sub

    def unsubscribe(self, sub) -> None:
        """Destroy a subscription made by :meth:`subscribe` (not from inside a callback)."""
        if sub in self._subs:
            self._subs.remove(sub)
        self._input_subs = [(t, s) for t, s in self._input_subs if s is not sub]
        self.destroy_subscription(sub)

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
            out[name] = topics.graph_subscribers(t) + rec + self.extra_subscribers.count(name)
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
        from rclpy.duration import Duration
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

    def callback_failed(self, topic: Optional[topics.Topic], exc: BaseException) -> None:
        """Count a callback that raised: reject its message, log the first tracebacks.

        Every subscription and timer callback goes through this guard, so no
        input can end the node; the count is in the stats (``rejected`` and
        ``events.callback_error``).
        """
        import traceback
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


class TickNode(GraphNode):
    """A consumer triggered by ``sensors/odom``, processing ticks in stamp order.

    Subclasses implement :meth:`missing` (the inputs of tick ``t_ns`` not yet
    received, each flagged required or optional) and :meth:`process`. In
    lockstep a tick is processed once nothing is missing, or when the head
    tick has waited ``optional_timeout_s`` (only optional inputs missing) or
    ``input_timeout_s`` (a required one missing) of wall time. In realtime
    every tick is processed at once with the newest inputs.

    A dead publisher is detected once: a required input that timed out is
    marked stale and no longer waited for (the node goes on with its last
    value, as the stage allows), until a message of that topic arrives again
    (then it is waited for again, logged). So a dead ``position_node`` costs
    ``attitude_node`` one ``input_timeout_s``, not one per position tick.
    Inputs listed together in :attr:`stale_groups` (topics of one publisher)
    are marked stale together, so a publisher that died between two of its
    publishes of a tick still costs one timeout.
    """

    #: tuples of input topic names from one publisher, marked stale together
    stale_groups: tuple = ()

    def __init__(self, name: str, **kwargs) -> None:
        super().__init__(name, **kwargs)
        self.pending: 'OrderedDict[int, object]' = OrderedDict()
        self._head_since: Optional[float] = None
        #: stale required inputs: {topic name: reception count when marked}
        self.stale_inputs: Dict[str, int] = {}

    def _waiting_for(self, t_ns: int) -> list:
        """:meth:`missing` without the inputs marked stale (those back are unmarked)."""
        for name, count in list(self.stale_inputs.items()):
            if self.sub_counts.get(name, 0) > count:
                del self.stale_inputs[name]
                self.get_logger().info(f'{name} back: waiting for it again')
        return [(n, req) for n, req in self.missing(t_ns) if n not in self.stale_inputs]

    def missing(self, t_ns: int) -> list:
        """Return ``[(input name, required: bool), ...]`` not yet received for tick ``t_ns``."""
        return []

    def process(self, t_ns: int, y: np.ndarray, missing: list) -> None:
        """Run the stage for tick ``t_ns`` (``missing``: inputs that timed out)."""
        raise NotImplementedError

    def trigger(self, t_ns: int, y: np.ndarray) -> None:
        """Queue tick ``t_ns`` with its measurement ``y`` and process what is ready."""
        if not self.lockstep:
            self.process(t_ns, y, [])
            return
        self.pending[t_ns] = y
        self.pump()

    def pump(self) -> None:
        """Process queued ticks, oldest first, while their inputs are complete."""
        while self.pending:
            t_ns, y = next(iter(self.pending.items()))
            if self._waiting_for(t_ns):
                if self._head_since is None:
                    self._head_since = time.monotonic()
                return
            del self.pending[t_ns]
            self._head_since = None
            self.process(t_ns, y, [])

    def poll(self) -> None:
        """Lockstep: release the head tick when its wait exceeded the timeout."""
        if not self.pending or self._head_since is None:
            return
        t_ns, y = next(iter(self.pending.items()))
        miss = self._waiting_for(t_ns)
        if not miss:
            self.pump()
            return
        limit = (self.input_timeout_s if any(req for _n, req in miss)
                 else self.optional_timeout_s)
        if time.monotonic() - self._head_since >= limit:
            del self.pending[t_ns]
            self._head_since = None
            names = ', '.join(n for n, _r in miss)
            self.event('timeout_' + '_'.join(n for n, _r in miss),
                       f'tick {self.tick_of(t_ns)}: no {names} after {limit:.2f} s: '
                       'proceeding without it')
            stale = [n for n, req in miss if req]
            # inputs of one publisher go stale together: a node killed between its two
            # setpoint publishes of a tick cost one timeout per topic before (2 x 1 s)
            for group in self.stale_groups:
                if any(n in group for n in stale):
                    stale += [n for n in group if n not in stale]
            for n in stale:
                if n not in self.stale_inputs:
                    self.stale_inputs[n] = self.sub_counts.get(n, 0)
                    self.event('stale_' + n.replace('/', '_'),
                               f'{n}: publisher silent, no longer waiting for it')
            self.process(t_ns, y, miss)
            self.pump()


class DhatMixin:
    """``observer/disturbance`` for the two controller nodes (position, attitude)."""

    def _init_dhat(self) -> None:
        self.dhats = Inbox()
        self.dhat_stale = self.observer == 'none'
        self.subscribe(topics.OBSERVER_DISTURBANCE, self._on_dhat)

    def _on_dhat(self, msg) -> None:
        d = messages.disturbance_from_accel(msg)
        if not self.finite_or_reject(topics.OBSERVER_DISTURBANCE, d):
            return
        self.dhats.put(messages.from_time(msg.header.stamp), d)
        if self.dhat_stale and self.observer != 'none':
            self.get_logger().info('disturbance estimate back: compensation resumed')
            self.dhat_stale = False
        if self.lockstep:
            self.pump()

    def _dhat_missing(self, t_ns: int) -> list:
        if self.dhat_stale or self.dhats.has(t_ns):
            return []
        return [(topics.OBSERVER_DISTURBANCE.name, False)]

    def _dhat_for(self, t_ns: int, missing: list):
        """Return d_hat for tick ``t_ns`` or None (stale / none), updating the stale flag."""
        if self.observer == 'none':
            return None
        if self.lockstep:
            d = self.dhats.get(t_ns)
            self.dhats.drop_before(t_ns)
            if d is None and any(n == topics.OBSERVER_DISTURBANCE.name for n, _r in missing):
                self.dhat_stale = True
                self.event('dhat_stale', 'disturbance estimate stale: running without '
                           'compensation')
            return d
        if self.dhats.fresh(t_ns, self.stale_periods * self.tc_ns):
            return self.dhats.latest
        self.event('dhat_stale', 'disturbance estimate stale: running without compensation')
        return None


class TruthFallbackMixin:
    """Realtime: fly on the true state (``sim/odom``) while ``sensors/odom`` is silent.

    The fault injector makes ``sensors/odom`` from ``sim/odom``, so a stalled or
    dead injector would leave the controllers without a measurement and the
    plant would cut the motors after ``hold_s``. When no ``sensors/odom`` came
    for ``truth_fallback_s`` of wall time (default 0.1 s; 0 = never; lockstep
    never), the node subscribes to ``sim/odom`` and runs its ticks on it, the
    true state without sensor faults or noise (event ``truth_fallback``,
    ``truth_ticks`` in the stats, reported by ``aftdo run``). The first
    ``sensors/odom`` that arrives again ends it (the ``sim/odom`` subscription
    is destroyed at the next poll). Either way a measurement stamped at or
    before the newest one processed is dropped, so no tick runs twice.

    The subclass calls :meth:`_init_truth_fallback` with its measurement
    handler ``on_measurement(t_ns, y)`` instead of subscribing to
    ``sensors/odom`` itself.
    """

    def _init_truth_fallback(self, on_measurement: Callable) -> None:
        self.declare_parameter('truth_fallback_s', 0.1, _desc(
            'realtime: wall seconds without sensors/odom after which the node runs on '
            'sim/odom (the true state) until sensors/odom arrives again; 0 = never',
            read_only=True, fmin=0.0, fmax=60.0))
        self.truth_fallback_s = float(self.get_parameter('truth_fallback_s').value)
        self._on_measurement = on_measurement
        self._meas_wall: Optional[float] = None
        self._truth_sub = None
        self._truth_on = False     # sim/odom messages are used (sensors/odom silent)
        self._truth_used = False   # ... and at least one was used since the switch
        self._last_y_ns: Optional[int] = None
        self.truth_ticks = 0
        self.subscribe(topics.SENSORS_ODOM, self._on_y)

    def _on_y(self, msg) -> None:
        y = messages.state_from_odometry(msg)
        if not self.finite_or_reject(topics.SENSORS_ODOM, y):
            return
        self._meas_wall = time.monotonic()
        if self._truth_on:
            self._truth_on = False
            if self._truth_used:
                self.get_logger().info(f'sensors/odom back: truth fallback over '
                                       f'({self.truth_ticks} ticks on sim/odom so far)')
        self._measurement(messages.from_time(msg.header.stamp), y, False)

    def _on_truth(self, msg) -> None:
        if not self._truth_on:
            return
        y = messages.state_from_odometry(msg)
        if not self.finite_or_reject(topics.SIM_ODOM, y):
            return
        if not self._truth_used:
            self._truth_used = True
            self.event('truth_fallback', f'no sensors/odom for more than '
                       f'{self.truth_fallback_s:.2f} s: running on sim/odom (true state, '
                       'no sensor faults or noise)')
        self._measurement(messages.from_time(msg.header.stamp), y, True)

    def _measurement(self, t_ns: int, y: np.ndarray, truth: bool) -> None:
        if not self.lockstep:
            if self._last_y_ns is not None and t_ns <= self._last_y_ns:
                return          # a tick already run (on the other source)
            self._last_y_ns = t_ns
        if truth:
            self.truth_ticks += 1
        self._on_measurement(t_ns, y)

    def poll(self) -> None:
        """Switch the ``sim/odom`` fallback on or off (realtime), then the base poll."""
        super().poll()
        if self.lockstep or self.truth_fallback_s <= 0.0:
            return
        if self._truth_sub is not None and not self._truth_on:
            self.unsubscribe(self._truth_sub)
            self._truth_sub = None
        elif (self._truth_sub is None and self._meas_wall is not None and not self.done
              and time.monotonic() - self._meas_wall > self.truth_fallback_s):
            self._truth_on, self._truth_used = True, False
            self._truth_sub = self.subscribe(topics.SIM_ODOM, self._on_truth,
                                             ready_check=False)

    def stats(self) -> dict:
        """Add ``truth_ticks`` (ticks run on ``sim/odom``) to the stats."""
        st = super().stats()
        st['truth_ticks'] = self.truth_ticks
        return st


class IsolationMixin:
    """``fault/isolation`` for the two controller nodes: hand the JSON decision to
    ``self.stage.on_isolation`` (the stage switches from the tick after
    ``t_detect``, as offline). Subscribed before ``sensors/odom`` so that a
    decision waiting with a measurement is taken first."""

    def _init_isolation(self) -> None:
        self.subscribe(topics.FAULT_ISOLATION, self._on_isolation)

    def _on_isolation(self, msg) -> None:
        try:
            dec = messages.json_from_string(msg)
            float(dec['t_detect'])
            int(dec['motor'])
        except (ValueError, KeyError, TypeError) as exc:
            self.event('bad_isolation', f'fault/isolation rejected: {exc!r}')
            return
        self.stage.on_isolation(dec)


PARENT_PID_ENV = 'AFTDO_PARENT_PID'
PR_SET_PDEATHSIG = 1   # linux/prctl.h


def die_with_parent(sig: int = signal.SIGTERM) -> bool:
    """Have the kernel send ``sig`` to this process when its launcher dies.

    Linux ``prctl(PR_SET_PDEATHSIG)`` through ctypes, armed only when the
    launcher said who it is (``$AFTDO_PARENT_PID``, set by
    :mod:`aftdo_ros.launcher`). A launcher that died before this call (the
    process already re-parented) is caught by comparing ``getppid()`` with it:
    the signal is then sent at once. Call after the signal handlers are
    installed, so ``sig`` ends the node the clean way (stats written, bag
    closed). Returns True when armed.
    """
    want = os.environ.get(PARENT_PID_ENV, '')
    if not want.isdigit():
        return False
    try:
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, int(sig), 0, 0, 0)
    except (OSError, AttributeError):
        return False   # not Linux: the launcher's own stop is the only way out
    if os.getppid() != int(want):
        os.kill(os.getpid(), sig)
    return True


def launcher_died() -> bool:
    """True when this node was started by the aftdo launcher and that launcher is gone."""
    want = os.environ.get(PARENT_PID_ENV, '')
    return want.isdigit() and os.getppid() != int(want)


def end_process(code: int) -> int:
    """When the launcher died, end the process now with ``code``; else return it.

    Called after the node's own cleanup (stats written, bag closed, node
    destroyed, rclpy shut down). The interpreter's teardown after that (module
    and DDS finalizers) took seconds on a loaded machine, which a node whose
    launcher died (``die_with_parent``) should not spend, so such a node
    flushes stdout/stderr and leaves with ``os._exit``. With the launcher
    alive the normal exit runs: it deletes the DDS participant, so the node's
    endpoints leave the graph at once instead of lingering as matched ghosts
    until their lease expires (which let a next run's readiness handshake
    count them).
    """
    if not launcher_died():
        # the launcher is alive: the normal exit, whose teardown deletes the DDS
        # participant (its endpoints leave the graph at once, no ghost until lease expiry)
        return code
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(int(code))


#: wall s the DDS teardown (destroy_node, rclpy shutdown) may take once the launcher died
TEARDOWN_GRACE_S = 0.5


#: wall s after the node's own cleanup after which a still running teardown dumps
#: the stacks of every thread into the node's log (faulthandler; the process goes on)
TEARDOWN_REPORT_S = 5.0


def bound_teardown(seconds: float = TEARDOWN_GRACE_S) -> bool:
    """When the launcher died, have the kernel end this process ``seconds`` wall s from now.

    Armed by :func:`run` after the node's own cleanup (stats written, bag
    closed), before the DDS teardown: a participant's deletion waits on peers
    (acks, shared-memory ports) that are all dying with the launcher, which a
    loaded machine stretched to seconds. ``setitimer(ITIMER_REAL)`` with
    ``SIGALRM`` at its default action ends the process in the kernel even
    while a C++ call holds the GIL (exit status: killed by SIGALRM; nobody is
    left to read it). With the launcher alive nothing is armed. Returns True
    when armed.
    """
    if not launcher_died():
        return False
    signal.signal(signal.SIGALRM, signal.SIG_DFL)
    signal.setitimer(signal.ITIMER_REAL, max(float(seconds), 1e-3))
    return True


def make_executor(kind: str):
    """Return a fresh executor: ``events`` (rclpy's EventsExecutor, falling back to the
    single-threaded one where the experimental API is missing) or ``single``."""
    if kind == 'events':
        try:
            from rclpy.experimental import EventsExecutor  # experimental: may be missing
            return EventsExecutor()
        except Exception:  # noqa: BLE001 - pragma: no cover - experimental API missing
            pass
    return rclpy.executors.SingleThreadedExecutor()


def run(node_factory: Callable[[], Node], args=None) -> int:
    """Run one node (a graph node or the recorder) until done or SIGINT/SIGTERM.

    Jazzy pattern: ``try: spin except (KeyboardInterrupt,
    ExternalShutdownException): pass finally: destroy_node(); try_shutdown()``,
    with our own SIGINT/SIGTERM handlers (rclpy's are disabled) that end the
    ``spin_once`` loop, so both signals give exit code 0 and no traceback. The
    node's :class:`RunHooks` say what happens around each spin; the previous
    signal handlers are put back at the end. Returns the node's ``exit_code``
    (under the aftdo launcher the process ends there: :func:`end_process`).
    When the launcher died, the teardown after the node's own cleanup is
    bounded by :func:`bound_teardown`.
    """
    stop = {'flag': False}

    def request_stop(signum, _frame) -> None:
        stop['flag'] = True

    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    old_int = signal.signal(signal.SIGINT, request_stop)
    old_term = signal.signal(signal.SIGTERM, request_stop)
    # a signal while the node module loaded (entry's handler), or since the line above
    stop['flag'] = stop['flag'] or entry.stop_requested()
    die_with_parent(signal.SIGTERM)
    errors = getattr(node_factory, 'run_errors', RunHooks.run_errors)
    prefix = getattr(node_factory, 'run_error_prefix', '')
    node = None
    code = 0
    try:
        node = node_factory()
        executor = make_executor(node.executor_kind)
        executor.add_node(node)
        node.run_start()
        while rclpy.ok() and not node.done and not stop['flag']:
            executor.spin_once(timeout_sec=node.run_spin_s)
            node.run_step()
        node.run_drain(executor)
        code = node.exit_code
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except errors as exc:
        print(f'{prefix}error: {exc}', file=sys.stderr, flush=True)
        code = 2
    finally:
        if node is not None:
            try:
                node.run_close()
            finally:
                bound_teardown()    # launcher dead: the DDS teardown gets TEARDOWN_GRACE_S
                # a DDS teardown that hangs (seen: > 15 s once in a loaded suite run)
                # leaves every thread's stack in the node's log
                faulthandler.dump_traceback_later(TEARDOWN_REPORT_S, exit=False)
                node.destroy_node()
        rclpy.try_shutdown()
        faulthandler.cancel_dump_traceback_later()   # the teardown is over: no report
        # put the previous handlers back only now: rclpy's shutdown resets SIGINT and
        # SIGTERM to the default action (a second SIGTERM during the exit gave -15)
        signal.signal(signal.SIGINT, old_int)
        signal.signal(signal.SIGTERM, old_term)
    return end_process(code)


def finite(a) -> bool:
    """Return True when the array ``a`` holds only finite values."""
    return bool(np.all(np.isfinite(a)))
