"""recorder_node: record topics into a rosbag2-compatible MCAP bag (like ``ros2 bag record -a``).

Discovers topics as they appear (steady-clock discovery, independent of sim
time), keeps those matching ``include`` and not ``exclude`` (Python regular
expressions, ``re.search`` on the fully qualified name), subscribes with
``raw=True`` and a QoS adapted to the publishers' offers as rosbag2 does
(reliable only if every publisher is, transient local only if every publisher
is, keep-last ``history_depth``), and writes the CDR bytes through
:class:`aftdo_ros.recording.bag.BagWriter`.

Times: log time = receive time: wall clock, or with ``use_sim_time`` the latest
``/clock`` the recorder received (its own /clock subscription). Under sim time
nothing is stamped before the first ``/clock``: messages that arrive earlier
(the latched ``run/info``, ``fault/active``) are held (up to ``MAX_HELD``) and
written with the first ``/clock``'s time; a recorded ``/clock`` message is
stamped with its own time. Publish time = the publisher's source timestamp when the
message info is read (drained subscriptions, the ``single`` executor), else the log time.

Takes: with ``drain_period`` > 0 (default 10 ms) no executor waits on the
recorded topics' subscriptions: every ``drain_period`` the loop takes each of
them until it is empty (:class:`aftdo_ros.recording.drain.Drain`) and writes
the batch in the order the samples were received, each with its receive
time (wall clock) as log time, or the sim time of the last ``/clock``
received before it; one wake-up of the main thread per period instead of one
per message. Reliable subscriptions of depth ``history_depth`` keep what
arrives between two drains. ``drain_period:=0`` (or ``AFTDO_RECORDER_DRAIN=0``)
takes every message in its own executor callback, stamped when taken.
Executor: ``rclpy.experimental.EventsExecutor`` driven by a
``spin_once(timeout_sec=...)`` loop (the cheapest that works, see
docs/recording.md#recorder-executor);
``executor:=single`` or ``AFTDO_RECORDER_EXECUTOR=single`` selects
the ``SingleThreadedExecutor`` fallback. All writes happen on the main thread.

SIGINT / SIGTERM: the loop stops, pending messages are drained, the bag is
closed (summary, indices, metadata.yaml) and the per-topic counts are logged;
exit code 0.

Parameters (all read-only after start)
--------------------------------------
output : str
    Bag folder ('' = ``aftdo_bag_<YYYY_MM_DD-HH_MM_SS>`` in the working directory).
include : str[]
    Regular expressions; a topic is recorded if one matches (empty = all).
exclude : str[]
    Regular expressions; a matching topic is never recorded.
chunk_size : int
    MCAP chunk size, bytes.
compression : str
    ``zstd`` (default), ``none`` or ``lz4`` (chunk compression).
split_size : int
    Start a new file after this many bytes (0 = never).
split_duration : float
    Start a new file after this many seconds of log time (0 = never).
discovery_period : float
    Seconds (steady clock) between topic discoveries.
history_depth : int
    Subscription history depth (keep last), default 10000.
flush_period : float
    Seconds (steady clock) between chunk flushes: bounds what a crash loses.
drain_period : float
    Seconds between two drains of the subscriptions (default 0.01; ``$AFTDO_RECORDER_DRAIN``);
    0 = one executor callback per message.
executor : str
    ``events`` or ``single`` (default from ``$AFTDO_RECORDER_EXECUTOR``, else events).
cpu_policy : str
    Scheduling policy of every thread of the process (:mod:`aftdo_ros.nodes.priority`):
    ``normal`` (default; ``$AFTDO_RECORDER_POLICY``), ``batch`` or ``idle``. A
    ``SCHED_BATCH`` thread that wakes up does not preempt the graph's running
    thread, and keeps its fair share of the cores (not the default: one
    lockstep run of three lost 3 messages with it under load).
nice : int
    Nice value of every thread, 0..19 (default 0; ``$AFTDO_RECORDER_NICE``). A
    share below the graph's loses messages when the machine is loaded: the
    recorder then falls behind a lockstep graph, which does not wait for it,
    by more than the publishers' history (docs/recording.md#recorder-priority).
allowed_packages : str[]
    Interface packages whose types are recorded (default
    :data:`STANDARD_PACKAGES`); the topic table's types always are. A topic of
    any other type (or a malformed type name) is skipped and logged, and
    nothing is imported for it (:func:`type_refusal`).
metadata_version : int
    9 (Jazzy, default) or 8: the QoS profiles written as the integer-policy
    YAML string that Humble's and Iron's ``ros2 bag`` parse.
tf : bool
    When no node publishes ``/tf`` (``tf2_msgs`` not importable on the
    graph), derive it (``tf2_msgs/msg/TFMessage``) from the recorded vehicle
    odometry (:mod:`aftdo_ros.recording.tf`): ``sim/odom`` gives ``odom ->
    base_link`` (true state), ``sensors/odom`` gives ``odom ->
    base_link_measured``, frames prefixed with the vehicle's namespace; each
    transform has the odometry's stamp and log time. A live ``/tf`` is
    recorded as published instead (decided at the first odometry message:
    :meth:`RecorderNode.derive_tf`). Default true.

Whole numbers are accepted for the double parameters (``split_duration:=60``).
The node publishes ``/diagnostics`` at 1 Hz (:mod:`aftdo_ros.diagnostics`):
messages written per second, topics recorded, messages held or dropped before
the first ``/clock``; it records its own and the graph's diagnostics.
"""
import gc
import json
import os
import re
import struct
import sys
import time
from typing import Dict, List

from diagnostic_msgs.msg import DiagnosticArray
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rcl_interfaces.msg import ParameterType
from rosgraph_msgs.msg import Clock as ClockMsg

from aftdo_ros import diagnostics, topics
from aftdo_ros.core.errors import ConfigError
from aftdo_ros.nodes.parameters import WholeNumberDoubles
from aftdo_ros.nodes import priority
from aftdo_ros.nodes.process import launcher_died, run, RunHooks
from aftdo_ros.recording import qos as qosmod
from aftdo_ros.recording.drain import Drain
from aftdo_ros.recording.types import message_class as _message_class
from aftdo_ros.recording.types import STANDARD_PACKAGES, type_refusal  # noqa: F401
from aftdo_ros.recording import tf as tfmod
from aftdo_ros.recording.bag import DEFAULT_CHUNK_SIZE, DEFAULT_COMPRESSION, BagWriter
from aftdo_ros.utils import (DEFAULT_DRAIN_S, DEFAULT_NICE, DRAIN_ENV,  # noqa: F401
                             drain_default, NICE_ENV, nice_default, SettingError)

EXECUTOR_ENV = 'AFTDO_RECORDER_EXECUTOR'
#: environment variables giving the defaults of the parameters cpu_policy and nice
POLICY_ENV = 'AFTDO_RECORDER_POLICY'
#: defaults of cpu_policy and nice without those variables (docs/recording.md#recorder-priority)
DEFAULT_POLICY = 'normal'
# Subscription history (keep last): 10000 rides out a 67 ms stall at 15k msg/s on a loaded
# 2-core machine (1000 loses messages). Memory is only used while a backlog exists.
DEFAULT_DEPTH = 10000
# Messages held (sim time) until the first /clock; beyond this they are dropped.
MAX_HELD = 10000


_CLOCK_LE = struct.Struct('<iI').unpack_from
_CLOCK_BE = struct.Struct('>iI').unpack_from


def _clock_ns(data: bytes) -> int:
    """Return the time in ns of a CDR ``rosgraph_msgs/Clock`` (little or big endian)."""
    sec, nsec = (_CLOCK_LE if data[1] == 1 else _CLOCK_BE)(data, 4)
    return sec * 1_000_000_000 + nsec


class RecorderNode(RunHooks, WholeNumberDoubles, Node):
    """Discover topics and record them into one bag; see the module docstring."""

    run_errors = (ConfigError, SettingError, OSError)   # bad parameter or setting, output a bag
    run_error_prefix = 'recorder_node: '
    run_spin_s = 0.05
    done = False        # records until SIGINT/SIGTERM
    exit_code = 0

    def __init__(self, **kwargs):
        super().__init__('recorder_node', **kwargs)
        ro = {'read_only': True}
        s = ParameterType.PARAMETER_STRING
        sa = ParameterType.PARAMETER_STRING_ARRAY
        i = ParameterType.PARAMETER_INTEGER
        d = ParameterType.PARAMETER_DOUBLE
        self.declare_parameter('output', '', ParameterDescriptor(
            type=s, description='bag folder; empty = aftdo_bag_<date-time> here', **ro))
        self.declare_parameter('include', [''], ParameterDescriptor(
            type=sa, description='regexes (re.search on the full topic name); a topic is '
                                 'recorded if one matches; [""] or [] = all', **ro))
        self.declare_parameter('exclude', [''], ParameterDescriptor(
            type=sa, description='regexes; a matching topic is never recorded ([""] = none)',
            **ro))
        self.declare_parameter('chunk_size', DEFAULT_CHUNK_SIZE, ParameterDescriptor(
            type=i, description='MCAP chunk size [bytes]', **ro,
            integer_range=[IntegerRange(from_value=1024, to_value=1 << 30, step=1)]))
        self.declare_parameter('compression', DEFAULT_COMPRESSION, ParameterDescriptor(
            type=s, description='chunk compression: zstd, none or lz4', **ro))
        self.declare_parameter('split_size', 0, ParameterDescriptor(
            type=i, description='new file after this many bytes [bytes]; 0 = never', **ro,
            integer_range=[IntegerRange(from_value=0, to_value=1 << 62, step=1)]))
        self.declare_parameter('split_duration', 0.0, ParameterDescriptor(
            type=d, description='new file after this much log time [s]; 0 = never', **ro,
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=1e9)]))
        self.declare_parameter('discovery_period', 0.5, ParameterDescriptor(
            type=d, description='topic discovery period, steady clock [s]', **ro,
            floating_point_range=[FloatingPointRange(from_value=0.01, to_value=3600.0)]))
        self.declare_parameter('history_depth', DEFAULT_DEPTH, ParameterDescriptor(
            type=i, description='subscription history depth (keep last) [messages]', **ro,
            integer_range=[IntegerRange(from_value=1, to_value=100000, step=1)]))
        self.declare_parameter('flush_period', 1.0, ParameterDescriptor(
            type=d, description='flush chunks at least this often, steady clock [s]', **ro,
            floating_point_range=[FloatingPointRange(from_value=0.01, to_value=3600.0)]))
        self.declare_parameter('drain_period', drain_default(),
                               ParameterDescriptor(
                                   type=d, description='take every subscription until empty '
                                                       'this often [s]; 0 = a callback per '
                                                       'message', **ro,
                                   floating_point_range=[FloatingPointRange(from_value=0.0,
                                                                            to_value=1.0)]))
        self.declare_parameter('executor', os.environ.get(EXECUTOR_ENV, 'events'),
                               ParameterDescriptor(
                                   type=s, description='events (EventsExecutor) or single '
                                                       '(SingleThreadedExecutor)', **ro))
        self.declare_parameter('metadata_version', 9, ParameterDescriptor(
            type=i, description='rosbag2 metadata version: 9 (Jazzy) or 8 (QoS as the '
                                'integer-policy string Humble and Iron parse)', **ro,
            integer_range=[IntegerRange(from_value=8, to_value=9, step=1)]))
        self.declare_parameter('tf', True, ParameterDescriptor(
            type=ParameterType.PARAMETER_BOOL,
            description='when nobody publishes /tf: write it (odom -> base_link true, '
                        'odom -> base_link_measured) derived from the recorded odometry',
            **ro))
        self.declare_parameter('allowed_packages', list(STANDARD_PACKAGES), ParameterDescriptor(
            type=sa, description='interface packages whose message types are recorded (the '
                                 'graph\'s own types always are); any other type is skipped '
                                 'without importing anything', **ro))
        self.declare_parameter('cpu_policy', os.environ.get(POLICY_ENV, DEFAULT_POLICY),
                               ParameterDescriptor(
                                   type=s, description='scheduling policy of every thread: '
                                                       'normal, batch or idle', **ro))
        self.declare_parameter('nice', nice_default(),
                               ParameterDescriptor(
                                   type=i, description='nice value of every thread (0..19)',
                                   **ro, integer_range=[IntegerRange(from_value=0, to_value=19,
                                                                     step=1)]))
        gp = self.get_parameter
        self.cpu_policy = gp('cpu_policy').value
        self.nice = int(gp('nice').value)
        if self.cpu_policy not in priority.POLICIES:
            raise ConfigError(f'cpu_policy: {self.cpu_policy!r} is not one of '
                              f'{", ".join(priority.POLICIES)}')
        self.allowed_packages = tuple(p for p in gp('allowed_packages').value if p)
        self.tf = bool(gp('tf').value)
        self.tf_written = 0
        self.tf_source = None   # 'live' or 'derived', decided at the first odometry message
        self.include = self._patterns('include', gp('include').value)
        self.exclude = self._patterns('exclude', gp('exclude').value)
        self.executor_kind = gp('executor').value
        if self.executor_kind not in ('events', 'single'):
            raise ConfigError(f'executor: {self.executor_kind!r} is not events or single')
        self.discovery_period = float(gp('discovery_period').value)
        self.history_depth = int(gp('history_depth').value)
        self.drain_period = float(gp('drain_period').value)
        self._drain = Drain(self) if self.drain_period > 0 else None
        if self._drain is not None:
            self.run_spin_s = self.drain_period
        self.use_sim_time = bool(gp('use_sim_time').value)
        output = gp('output').value or time.strftime('aftdo_bag_%Y_%m_%d-%H_%M_%S')
        split_size = int(gp('split_size').value) or None
        split_duration = float(gp('split_duration').value) or None
        self.writer = BagWriter(output, chunk_size=int(gp('chunk_size').value),
                                compression=gp('compression').value, split_size=split_size,
                                split_duration=split_duration,
                                flush_period=float(gp('flush_period').value),
                                metadata_version=int(gp('metadata_version').value))
        self.received: Dict[str, int] = {}
        self.dropped_before_clock = 0
        self.held_before_clock = 0
        self._held = []  # (topic, cdr) received before the first /clock
        self._subs = {}
        self._skipped = set()
        self.subscribe_user_topics()
        # Sim time: log times come from our own /clock subscription, so "no /clock yet"
        # is known exactly (a sim clock at 0 s is valid) and no clock call is needed.
        self._sim_ns = None
        self._clock_sub = None
        if self.use_sim_time and self._drain is not None:
            self._clock_sub = self._drain.subscribe(
                ClockMsg, topics.CLOCK.name,
                QoSProfile(depth=self.history_depth, reliability=ReliabilityPolicy.BEST_EFFORT),
                lambda data, _rx, _src: self._set_sim_time(_clock_ns(data)))
        elif self.use_sim_time:
            self._clock_sub = self.create_subscription(
                ClockMsg, topics.CLOCK.name, self._on_clock,
                QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT), raw=True)
        self._diag_pub = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS.name,
                                               topics.qos_profile(topics.DIAGNOSTICS))
        self._diag_prev = diagnostics.first_snapshot(time.monotonic())
        self._diag_timer = self.create_timer(1.0 / topics.DIAGNOSTICS_HZ,
                                             self.publish_diagnostics,
                                             clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(
            f'recording to {self.writer.folder} (executor {self.executor_kind}, drain '
            f'{self.drain_period:g} s, '
            f'sim time {"on" if self.use_sim_time else "off"})')

    @staticmethod
    def _patterns(key: str, values) -> List[re.Pattern]:
        out = []
        for v in values or []:
            if not v:
                continue
            try:
                out.append(re.compile(v))
            except re.error as exc:
                raise ConfigError(f'{key}: bad regular expression {v!r}: {exc}') from None
        return out

    def subscribe_user_topics(self) -> None:
        """Subscribe now to the topics a user publishes (fault commands, goals, paths).

        Their publisher appears only when a command is sent, and a subscription made
        by the periodic discovery after that could miss the first message, so these
        topics are taken with the QoS of the topic table from the start.
        """
        ns = self.get_namespace().rstrip('/')
        for t in topics.TOPICS:
            if t.source != 'user':
                continue
            name = t.name if t.name.startswith('/') else f'{ns}/{t.name}'
            if not self.wanted(name):
                continue
            try:
                cls = _message_class(t.type_name, self.allowed_packages)
            except (ConfigError, ImportError, AttributeError):
                continue
            profile = topics.qos_profile(t)
            self.writer.add_topic(name, t.type_name, qosmod.profiles_to_yaml([profile]))
            request = qosmod.adapt_request_to_offers([profile], self.history_depth)
            self._subscribe(cls, name, request)

    def _subscribe(self, cls, name: str, request) -> None:
        self.received[name] = 0
        if self._drain is not None:
            self._subs[name] = self._drain.subscribe(cls, name, request, self._recorder(name))
        else:
            self._subs[name] = self.create_subscription(
                cls, name, self._callback(name), request, raw=True)

    def wanted(self, topic: str) -> bool:
        """True if ``topic`` passes the include and exclude patterns."""
        if self.include and not any(p.search(topic) for p in self.include):
            return False
        return not any(p.search(topic) for p in self.exclude)

    def publish_diagnostics(self) -> None:
        """Publish the recorder's ``/diagnostics`` status (messages written per second...)."""
        written = self.writer.message_count if not self.writer.closed else 0
        events = {}
        if self.dropped_before_clock:
            events['dropped_before_clock'] = self.dropped_before_clock
        now = diagnostics.snapshot(time.monotonic(), {'written': written}, {}, events)
        prev = self._diag_prev
        dt = max(now.wall - prev.wall, 1e-9)
        rate = (written - prev.published.get('written', 0)) / dt
        window = diagnostics.Window(prev, now, {}, realtime=False, extra={
            'topics': str(len(self._subs)), 'messages_written': str(written),
            'write_rate_hz': f'{rate:.1f}',
            'held_until_first_clock': str(self.held_before_clock + len(self._held)),
            'tf_written': str(self.tf_written), 'output': self.writer.folder})
        self._diag_prev = now
        stamp = (self._sim_ns or 0) if self.use_sim_time else time.time_ns()
        self._diag_pub.publish(diagnostics.diagnostic_array(
            self.get_fully_qualified_name(), window, stamp))

    # ---------------------------------------------------------------- discovery
    def discover(self) -> None:
        """Subscribe to every new wanted topic that has publishers."""
        for name, types in self.get_topic_names_and_types():
            if name in self._subs or name in self._skipped or not self.wanted(name):
                continue
            infos = self.get_publishers_info_by_topic(name)
            if not infos:
                continue  # no publisher yet: QoS unknown, try again next time
            if name == tfmod.TF_TOPIC and self.tf_source == 'derived':
                self.get_logger().warning('/tf published live after the recorder began to '
                                          'derive it from the odometry: not recorded')
                self._skipped.add(name)
                continue
            type_name = types[0]
            if len(types) > 1:
                self.get_logger().warning(f'{name}: several types {types}; recording '
                                          f'{type_name}')
            infos = [x for x in infos if x.topic_type == type_name] or infos
            offers = [x.qos_profile for x in infos]
            type_hash = None
            th = getattr(infos[0], 'topic_type_hash', None)
            if th is not None and str(th).startswith('RIHS01_'):
                type_hash = str(th)
            try:
                cls = _message_class(type_name, self.allowed_packages)
                self.writer.add_topic(name, type_name, qosmod.profiles_to_yaml(offers),
                                      type_hash=type_hash)
            except (ConfigError, ImportError, AttributeError) as exc:
                self.get_logger().warning(f'{name}: not recorded: {exc}')
                self._skipped.add(name)
                continue
            request = qosmod.adapt_request_to_offers(offers, self.history_depth)
            self._subscribe(cls, name, request)
            self.get_logger().info(
                f'recording {name} [{type_name}] {request.reliability.name.lower()} '
                f'{request.durability.name.lower()}')

    def derive_tf(self) -> bool:
        """At the first odometry message: derive ``/tf`` unless it is published live.

        Decided once: ``tf_source`` becomes ``'live'`` when ``/tf`` is already
        recorded from its publishers (the graph's nodes publish it before tick
        0, and tick 0 waits for the recorder's subscription), else
        ``'derived'`` (the ``/tf`` topic is added to the bag and written from
        each odometry message). Returns True when derived.
        """
        if self.tf_source is None:
            if tfmod.TF_TOPIC in self._subs:
                self.tf_source = 'live'
            else:
                self.tf_source = 'derived'
                self.writer.add_topic(tfmod.TF_TOPIC, tfmod.TF_TYPE, tfmod.tf_qos_yaml())
                self.get_logger().info('no live /tf: deriving it from the odometry')
        return self.tf_source == 'derived'

    def _on_clock(self, data: bytes) -> None:
        self._set_sim_time(_clock_ns(data))

    def _set_sim_time(self, now: int) -> None:
        """Advance the recorder's sim time; at the first /clock write what was held."""
        first = self._sim_ns is None
        self._sim_ns = now
        if first and self._held:
            # Latched messages (run/info, fault/active) typically arrive before the first
            # /clock: they are recorded with the first /clock's time, never earlier.
            for topic, data in self._held:
                self.received[topic] += 1
                self.writer.write(topic, data, now, now)
            self.held_before_clock = len(self._held)
            self._held = []

    def _recorder(self, topic: str):
        """Return ``record(data, received_ns, source_ns)`` writing one message of ``topic``.

        Log time: the receive time (wall clock), or under sim time the last
        ``/clock`` received (a ``/clock`` message: its own time); publish time:
        the source timestamp (0: the log time).
        """
        write = self.writer.write
        received = self.received
        node = self
        if self.tf and tfmod.split_odometry_topic(topic) is not None:
            write_msg = write
            tf_topic = tfmod.TF_TOPIC
            tf_of = tfmod.tf_from_odometry_cdr

            def write(name, data, log_ns, pub_ns):  # noqa: F811 - odometry: + its /tf
                write_msg(name, data, log_ns, pub_ns)
                if node.tf_source != 'derived' and not node.derive_tf():
                    return
                tf = tf_of(name, data)
                if tf is not None:
                    write_msg(tf_topic, tf, log_ns, pub_ns)
                    node.tf_written += 1
        if self.use_sim_time and topic == topics.CLOCK.name:
            # Stamp a recorded /clock message with its own time (what the clock becomes).
            def clock_record(data, _rx, _src):
                now = _clock_ns(data)
                node._set_sim_time(now)
                received[topic] += 1
                write(topic, data, now, now)
            return clock_record
        if self.use_sim_time:
            def sim_record(data, _rx, _src):
                now = node._sim_ns
                if now is None:
                    if len(node._held) < MAX_HELD:
                        node._held.append((topic, data))
                    else:
                        node.dropped_before_clock += 1
                    return
                received[topic] += 1
                write(topic, data, now, now)
            return sim_record
        time_ns = time.time_ns

        def wall_record(data, rx, src):
            rx = rx or time_ns()
            received[topic] += 1
            write(topic, data, rx, src or rx)
        return wall_record

    def _callback(self, topic: str):
        """Return the executor callback of ``topic`` (``drain_period`` 0), stamped when taken."""
        record = self._recorder(topic)
        if self.executor_kind == 'single':
            def info_cb(data, info):
                record(data, 0, info.get('source_timestamp', 0) if isinstance(info, dict) else 0)
            return info_cb
        return lambda data: record(data, 0, 0)

    # ------------------------------------------------------------ run hooks
    def run_start(self) -> None:
        """The recorder's process (:func:`aftdo_ros.nodes.process.run`): every thread to
        ``cpu_policy`` and ``nice``; the start-up objects out of the collector's way
        (shorter GC pauses). A node built in another process changes nothing there."""
        done = priority.lower_priority(self.cpu_policy, self.nice)
        self.get_logger().info(f'cpu policy {self.cpu_policy}, nice {self.nice}: '
                               f'{done["changed"]} of {done["threads"]} threads')
        self._next_discovery = 0.0
        gc.freeze()

    def run_step(self) -> None:
        """Drain the subscriptions; discover new topics every ``discovery_period`` s; flush
        the bag when due."""
        if self._drain is not None:
            self._drain.drain(self.history_depth)
        now = time.monotonic()
        if now >= self._next_discovery:
            self.discover()
            self._next_discovery = now + self.discovery_period
        self.writer.flush_if_due()

    def run_drain(self, executor) -> None:
        """Take what already arrived before the bag is closed: spin until 0.2 s pass
        with no new message (at most 2 s in all; nothing when the launcher died)."""
        if launcher_died():
            return
        now = time.monotonic()
        quiet_until, hard = now + 0.2, now + 2.0
        count = sum(self.received.values())
        while rclpy.ok() and time.monotonic() < min(quiet_until, hard):
            executor.spin_once(timeout_sec=0.01)
            if self._drain is not None:
                self._drain.drain(self.history_depth)
            n = sum(self.received.values())
            if n != count:
                count, quiet_until = n, time.monotonic() + 0.2

    def run_close(self) -> None:
        """Close the bag; destroy the drained subscriptions."""
        self.finish()
        if self._drain is not None:
            self._drain.destroy()

    # ---------------------------------------------------------------- shutdown
    def finish(self) -> None:
        """Close the bag (idempotent) and log what was received per topic."""
        if self.writer.closed:
            return
        self.writer.custom_data['aftdo.received'] = json.dumps(self.received, sort_keys=True)
        if self.tf_written:
            self.writer.custom_data['aftdo.tf_written'] = str(self.tf_written)
        if self._held:  # no /clock ever came: nothing can be stamped, nothing recorded
            self.dropped_before_clock += len(self._held)
            self._held = []
        if self.held_before_clock:
            self.writer.custom_data['aftdo.held_until_first_clock'] = str(
                self.held_before_clock)
        if self.dropped_before_clock:
            self.writer.custom_data['aftdo.dropped_before_clock'] = str(
                self.dropped_before_clock)
        self.writer.close()
        lines = ', '.join(f'{k}: {v}' for k, v in sorted(self.received.items()))
        self.get_logger().info(
            f'closed {self.writer.folder}: {self.writer.message_count} messages '
            f'({lines or "no topics"})'
            + (f'; {self.held_before_clock} held until the first /clock'
               if self.held_before_clock else '')
            + (f'; {self.dropped_before_clock} dropped (no /clock for them)'
               if self.dropped_before_clock else ''))


def main(args=None) -> int:
    """Console script ``recorder_node``: record until SIGINT/SIGTERM; return 0."""
    return run(RecorderNode, args)


if __name__ == '__main__':
    sys.exit(main())
