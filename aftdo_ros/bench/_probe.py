"""The probe and the per-run figures of the graph benchmarks (:mod:`aftdo_ros.bench.graph`).

:class:`Probe` (an rclpy node in this process recording what the graph
publishes; the whole-graph tests use it too), CPU per process from
``/proc``, achieved rates, recorded counts and the state-to-command latency.
"""
import json
import os
from pathlib import Path
import threading
import time
from typing import Dict, List, Optional

import numpy as np
import rclpy
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
import yaml

from aftdo_ros import messages as m
from aftdo_ros import topics
from aftdo_ros.utils import injector_matched


#: history depth of the probe's subscriptions: deeper than any test run's messages
#: per topic, so a probe thread starved of CPU falls behind without losing any (a
#: lockstep graph outran the table's depth of 1000 on a loaded machine: the reliable
#: reader's KEEP_LAST history dropped the oldest samples)
PROBE_DEPTH = 50_000


class Probe:
    """An rclpy node in this process that records what the graph publishes.

    For each topic it keeps ``(receive_ns (monotonic), stamp_ns, value)``
    tuples, where ``value`` is the numpy conversion of the message (state (13,)
    for odometry, speeds (4,) for joint states, d (6,) for accelerations,
    vector (3,) for Vector3Stamped, the parsed JSON for strings, the raw message
    otherwise). Spins in a background thread; call :meth:`close` at the end.

    Stamps are sim time (``t_k``, ns): in realtime runs the graph stamps on
    the ROS clock (``run/info`` ``stamp_epoch_ns`` + ``t_k``), and the probe
    subtracts the epoch it reads from ``run/info``; stamped records are
    visible once it has.

    Parameters
    ----------
    topic_names : list of str
        Relative topic names (:mod:`aftdo_ros.topics`).
    namespace : str
        Namespace of the vehicle.
    """

    def __init__(self, topic_names: List[str], namespace: str = '') -> None:

        self._rclpy = rclpy
        self._ctx = rclpy.Context()
        rclpy.init(context=self._ctx)
        self.node = Node('aftdo_probe', namespace=namespace or '/', context=self._ctx)
        self.data: Dict[str, list] = {n: [] for n in topic_names}
        #: the subscribed topic names: a run's ``GraphConfig.extra_subscribers``, so
        #: tick 0 waits until the graph's publishers matched this probe
        self.names: List[str] = list(topic_names)
        self._lock = threading.Lock()
        self._pubs = {}
        self._subs = {}
        for name in topic_names:
            t = topics.get(name)
            qos = topics.qos_profile(t)
            qos.depth = max(qos.depth, PROBE_DEPTH)
            self._subs[t.name] = self.node.create_subscription(
                topics.message_class(t), t.name, self._cb(t), qos)
        self.epoch_ns: Optional[int] = None
        self.node.create_subscription(topics.message_class(topics.RUN_INFO),
                                      topics.RUN_INFO.name, self._on_run_info,
                                      topics.qos_profile(topics.RUN_INFO))
        self._ex = EventsExecutor(context=self._ctx)
        self._ex.add_node(self.node)
        self._stop = False
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _cb(self, topic):
        conv = {
            'nav_msgs/msg/Odometry': m.state_from_odometry,
            'sensor_msgs/msg/JointState': m.speeds_from_joint_state,
            'geometry_msgs/msg/AccelStamped': m.disturbance_from_accel,
            'geometry_msgs/msg/Vector3Stamped': m.vector_from_msg,
            'geometry_msgs/msg/QuaternionStamped': m.quaternion_from_msg,
            'std_msgs/msg/String': m.json_from_string,
        }.get(topic.type_name)
        store = self.data[topic.name]

        def cb(msg):
            now = time.monotonic_ns()
            hdr = getattr(msg, 'header', None)
            if hdr is not None:
                stamp = m.from_time(hdr.stamp)
            elif topic.name == topics.CLOCK.name:
                stamp = m.from_time(msg.clock)
            else:
                stamp = None
            try:
                value = conv(msg) if conv else msg
            except ValueError:
                value = msg
            with self._lock:
                store.append((now, stamp, value))
        return cb

    def _spin(self) -> None:
        while not self._stop and self._ctx.ok():
            try:
                self._ex.spin_once(timeout_sec=0.05)
            except Exception:  # noqa: BLE001 - context shut down under us
                break

    def publish(self, topic_name: str, msg) -> None:
        """Publish ``msg`` on a topic of the table (e.g. ``fault/command``)."""
        t = topics.get(topic_name)
        if t.name not in self._pubs:
            self._pubs[t.name] = self.node.create_publisher(
                topics.message_class(t), t.name, topics.qos_profile(t))
        self._pubs[t.name].publish(msg)

    def wait_subscribers(self, topic_name: str, n: int = 1, timeout: float = 20.0) -> bool:
        """Wait until the probe's publisher on ``topic_name`` is matched by ``n`` subscribers."""
        self.publish_prepare(topic_name)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self._pubs[topic_name].get_subscription_count() >= n:
                return True
            time.sleep(0.05)
        return False

    def wait_injector(self, timeout: float = 60.0) -> bool:
        """Wait until a fault_injector_node is matched both ways (``fault/command`` from
        the probe, ``fault/status`` to it): :func:`aftdo_ros.utils.injector_matched`.
        The probe must subscribe ``fault/status``."""
        self.publish_prepare(topics.FAULT_COMMAND.name)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if injector_matched(self.node, self._pubs[topics.FAULT_COMMAND.name],
                                self._subs[topics.FAULT_STATUS.name]):
                return True
            time.sleep(0.05)
        return False

    def publish_prepare(self, topic_name: str) -> None:
        """Create the publisher of ``topic_name`` now (so discovery can start)."""
        t = topics.get(topic_name)
        if t.name not in self._pubs:
            self._pubs[t.name] = self.node.create_publisher(
                topics.message_class(t), t.name, topics.qos_profile(t))

    def _on_run_info(self, msg) -> None:
        if self.epoch_ns is None:
            try:
                self.epoch_ns = int(json.loads(msg.data).get('stamp_epoch_ns', 0) or 0)
            except (ValueError, TypeError, AttributeError):
                self.epoch_ns = 0

    def snapshot(self, topic_name: str) -> list:
        """Copy of the records of one topic, stamps in sim time (see the class docstring)."""
        with self._lock:
            recs = list(self.data[topic_name])
        epoch = self.epoch_ns
        if epoch is None:
            return [r for r in recs if r[1] is None]
        if epoch == 0:
            return recs
        return [(now, None if st is None else st - epoch, v) for now, st, v in recs]

    def count(self, topic_name: str) -> int:
        """Number of messages received on ``topic_name``."""
        return len(self.snapshot(topic_name))

    def wait_for(self, topic_name: str, pred, timeout: float, start: int = 0):
        """Wait until a record (index >= start) of ``topic_name`` satisfies ``pred(value)``.

        Returns the record or None on timeout.
        """
        deadline = time.monotonic() + timeout
        i = start
        while time.monotonic() < deadline:
            recs = self.snapshot(topic_name)
            while i < len(recs):
                if pred(recs[i][2]):
                    return recs[i]
                i += 1
            time.sleep(0.02)
        return None

    def latest_stamp(self, topic_name: str) -> Optional[int]:
        """Stamp (ns) of the newest message on ``topic_name``."""
        recs = self.snapshot(topic_name)
        return recs[-1][1] if recs else None

    def close(self) -> None:
        """Stop spinning and shut the probe's context down."""
        self._stop = True
        self._thread.join(timeout=5.0)
        # the executor holds the node's subscriptions: without its shutdown, destroy_node
        # left them (and the DDS participant) alive, matched to every later run's writers
        self._ex.remove_node(self.node)
        self._ex.shutdown()
        self.node.destroy_node()
        self._rclpy.shutdown(context=self._ctx)


def proc_cpu_s(pid: int) -> Optional[float]:
    """Return utime + stime (s) of process ``pid`` from ``/proc/<pid>/stat``, or None."""
    try:
        with open(f'/proc/{pid}/stat') as fh:
            fields = fh.read().rsplit(')', 1)[1].split()
    except OSError:
        return None
    ticks = os.sysconf('SC_CLK_TCK')
    return (int(fields[11]) + int(fields[12])) / ticks


def rate_table(probe: Probe, names: List[str], control_hz: float,
               position_hz: float) -> List[dict]:
    """Achieved vs nominal rate of each topic seen by the probe."""
    rows = []
    for name in names:
        recs = probe.snapshot(name)
        nominal = topics.nominal_rate_hz(topics.get(name), control_hz, position_hz)
        row = {'topic': name, 'nominal_hz': nominal, 'count': len(recs)}
        if len(recs) > 2:
            stamps = [r[1] for r in recs if r[1] is not None]
            if len(stamps) > 2 and stamps[-1] > stamps[0]:
                row['stamp_rate_hz'] = (len(stamps) - 1) / ((stamps[-1] - stamps[0]) * 1e-9)
            recv = [r[0] for r in recs]
            row['recv_rate_hz'] = (len(recv) - 1) / ((recv[-1] - recv[0]) * 1e-9)
            if nominal:
                row['deviation_pct'] = 100.0 * (row['recv_rate_hz'] - nominal) / nominal
        rows.append(row)
    return rows


def publisher_rates(stats: Dict[str, dict], names: List[str], control_hz: float,
                    position_hz: float, recorded: Optional[Dict[str, int]] = None) -> List[dict]:
    """Achieved publish rate of each topic from the nodes' stats (wall-clock span)."""
    rows = []
    for name in names:
        nominal = topics.nominal_rate_hz(topics.get(name), control_hz, position_hz)
        row = {'topic': name, 'nominal_hz': nominal, 'count': 0}
        for st in stats.values():
            if name in st.get('published', {}):
                row['count'] = st['published'][name]
                rate = st.get('wall_rates_hz', {}).get(name)
                if rate is not None:
                    row['rate_hz'] = rate
                    if nominal:
                        row['deviation_pct'] = 100.0 * (rate - nominal) / nominal
        if recorded is not None and recorded:
            row['recorded'] = int(recorded.get('/' + name, 0))
        rows.append(row)
    return rows


def recorded_counts(bag: Path) -> Dict[str, int]:
    """Message count per topic of a bag folder (its metadata.yaml), {} if absent."""
    try:
        info = yaml.safe_load((Path(bag) / 'metadata.yaml').read_text())
    except OSError:
        return {}
    info = info.get('rosbag2_bagfile_information', {})
    return {t['topic_metadata']['name']: int(t['message_count'])
            for t in info.get('topics_with_message_count', [])}


def latency_ms(probe: Probe) -> np.ndarray:
    """State-to-command latencies (ms): recv(control/motor_cmd, t_k) - recv(sim/odom, t_k)."""
    odom = {s: r for r, s, _v in probe.snapshot(topics.SIM_ODOM.name)}
    lat = [(r - odom[s]) * 1e-6 for r, s, _v in probe.snapshot(topics.CONTROL_MOTOR_CMD.name)
           if s in odom]
    return np.asarray(lat)
