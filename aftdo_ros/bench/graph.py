"""``aftdo bench graph``: a real-time run of the whole node graph, measured from outside.

Starts the five nodes and the recorder (``aftdo_ros.launcher``) in realtime
mode for ``--duration`` s (default 20) on a private ROS domain, with a probe
node in this process that subscribes to every stream topic. Prints:

* achieved publish rate per topic (the publishing node's counter over the
  wall-clock span of its publishes) vs the nominal rate, with the deviation
  in % (target within 2 %), and the number of messages the recorder wrote;
* state-to-motor-command latency: receive time at the probe of
  ``control/motor_cmd`` stamped t_k minus that of ``sim/odom`` stamped t_k,
  p50 / p99 (ms);
* CPU per node: (utime + stime) from ``/proc/<pid>/stat`` over the run,
  divided by the wall time, in % of one core.

:class:`Probe` is reused by the whole-graph tests.
"""
import argparse
import json
import os
from pathlib import Path
import sys
import tempfile
import threading
import time
from typing import Dict, List, Optional

import numpy as np
import rclpy
from rclpy.node import Node
import yaml

from aftdo_ros import launcher, topics
from aftdo_ros import messages as m
from aftdo_ros.bench import summary
from aftdo_ros.core.scenario import load_scenario
from aftdo_ros.utils import clean, env_domain_id, fresh_domain_id, injector_matched, print_json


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
        from rclpy.experimental import EventsExecutor   # experimental: may be missing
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


def main(argv=None) -> int:
    """Run the benchmark; print (and optionally save) the figures."""
    ap = argparse.ArgumentParser(prog='aftdo bench graph', description=summary(__doc__))
    ap.add_argument('--scenario', default='paper_b',
                    help='scenario name or YAML path (default paper_b)')
    ap.add_argument('--controller', default='aftdo', help='controller family (default aftdo)')
    ap.add_argument('--duration', type=float, default=20.0,
                    help='run length, s (sim time = wall time in realtime mode; '
                         'default 20)')
    ap.add_argument('--no-record', action='store_true', help='do not start recorder_node')
    ap.add_argument('--out', default=None, help='run folder (default: a temporary one)')
    ap.add_argument('--json', action='store_true',
                    help='print the figures as one line of JSON on stdout (the readable '
                         'lines go to stderr)')
    ap.add_argument('--json-out', default=None, metavar='PATH',
                    help='also write the figures to this JSON file')
    ap.add_argument('--probe-all', action='store_true',
                    help='the probe subscribes to every stream (costs CPU), not just two')
    args = ap.parse_args(argv)

    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    sc = load_scenario(args.scenario, duration=args.duration)
    domain = env_domain_id()      # checked before rclpy (an invalid id aborts it in C++)
    if domain is None:
        domain = fresh_domain_id()
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    tmp = None
    out = args.out
    if out is None:
        tmp = tempfile.TemporaryDirectory(prefix='aftdo_bench_graph_')
        out = str(Path(tmp.name) / 'run')
    cfg = launcher.GraphConfig(scenario=args.scenario, controller=args.controller,
                               mode='realtime', out=out, duration=args.duration,
                               domain_id=domain, record=not args.no_record)
    streams = [t.name for t in topics.TOPICS
               if t.rate in (topics.RATE_CONTROL, topics.RATE_POSITION)
               and t.name != topics.CLOCK.name]
    # The probe only takes what the latency needs (its own CPU competes with the graph);
    # rates come from the publishers' counters and the recorder's bag.
    probe = Probe(streams if args.probe_all
                  else [topics.SIM_ODOM.name, topics.CONTROL_MOTOR_CMD.name])
    cfg.extra_subscribers = probe.names
    graph = launcher.Graph(cfg)
    graph.start()
    cpu0 = {}
    t_first = None
    try:
        # CPU is measured from the first tick (after start-up and JIT warm-up).
        deadline = time.monotonic() + 120.0
        while probe.count(topics.SIM_ODOM.name) == 0 and time.monotonic() < deadline:
            if graph.early_exits():
                break
            time.sleep(0.02)
        t_first = time.monotonic()
        cpu0 = {n: proc_cpu_s(p.pid) for n, p in graph.procs.items()}
        cpu1 = dict(cpu0)
        t_end = {n: t_first for n in graph.procs}
        limit = time.monotonic() + args.duration * 3 + 120.0
        ok = False
        while time.monotonic() < limit:
            for n, p in graph.procs.items():
                c = proc_cpu_s(p.pid) if p.poll() is None else None
                if c is not None:
                    cpu1[n], t_end[n] = c, time.monotonic()
            if graph.sim_done():
                ok = graph.procs['sim_node'].returncode == 0
                break
            if graph.early_exits():
                break
            time.sleep(0.2)
    finally:
        codes = graph.stop()
        probe.close()
    rows = publisher_rates(graph.stats(), streams, sc.control_hz, sc.position_hz,
                           recorded_counts(graph.out / 'bag') if cfg.record else {})
    lat = latency_ms(probe)
    cpu = {n: (100.0 * (cpu1[n] - cpu0[n]) / (t_end[n] - t_first)
               if cpu0.get(n) is not None and t_end[n] > t_first else None)
           for n in graph.procs}
    # --json: stdout holds only the JSON document, the readable lines go to stderr
    write = (lambda *a, **k: print(*a, file=sys.stderr, **k)) if args.json else print
    write(f'aftdo bench graph: {args.scenario}/{args.controller}, realtime, '
          f'{args.duration:g} s, domain {domain}, exit codes {codes}')
    write('achieved publish rate per topic (publisher counters, wall clock) vs nominal;')
    write('"recorded" = messages in the bag (recorder_node):')
    write(f'{"topic":28s} {"nominal":>8s} {"published":>9s} {"Hz":>8s} {"dev %":>7s} '
          f'{"recorded":>8s}')
    for r in rows:
        write(f'{r["topic"]:28s} {r["nominal_hz"] or 0:8.1f} {r["count"]:9d} '
              f'{r.get("rate_hz", 0.0):8.2f} {r.get("deviation_pct", float("nan")):7.2f} '
              f'{r.get("recorded", -1):8d}')
    if lat.size:
        write(f'state -> motor command latency: p50 {np.percentile(lat, 50):.2f} ms, '
              f'p99 {np.percentile(lat, 99):.2f} ms, max {lat.max():.2f} ms (n={lat.size})')
    sim_stats = graph.stats().get('sim_node', {})
    loc = sim_stats.get('loss_of_control')
    odom = probe.snapshot(topics.SIM_ODOM.name)
    err = [float(np.linalg.norm(v[:3] - sc.reference_at(st * 1e-9)[0])) for _r, st, v in odom]
    write(f'flight: {sim_stats.get("ticks")} ticks, loss of control: '
          f'{"none" if not loc else loc}, max position error '
          f'{max(err) if err else float("nan"):.3f} m; real-time factor '
          f'{sim_stats.get("real_time_factor", float("nan")):.3f} (sim time slowed '
          f'{sim_stats.get("slowed_s", 0.0):.2f} s, '
          f'{"degraded" if sim_stats.get("degraded") else "not degraded"})')
    write('CPU per node (% of one core, over the run):')
    for n, c in cpu.items():
        write(f'  {n:22s} {c if c is not None else float("nan"):6.1f}')
    write(f'  {"total":22s} {sum(c for c in cpu.values() if c is not None):6.1f}')
    figures = {'rates': rows, 'cpu_pct': cpu, 'exit_codes': codes, 'ok': ok,
               'loss_of_control': loc, 'max_position_error_m': max(err) if err else None,
               'latency_ms': {'p50': float(np.percentile(lat, 50)) if lat.size else None,
                              'p99': float(np.percentile(lat, 99)) if lat.size else None,
                              'n': int(lat.size)}}
    if args.json_out:
        Path(args.json_out).write_text(json.dumps(clean(figures), indent=1))
    if args.json:
        print_json(figures)
    if tmp is not None:
        tmp.cleanup()
    return 0 if ok and all(c == 0 for c in codes.values()) else 1


if __name__ == '__main__':
    sys.exit(main())
