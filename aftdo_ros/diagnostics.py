"""``/diagnostics`` of the graph nodes: one ``diagnostic_msgs/DiagnosticStatus`` per node, 1 Hz.

Every node (the five graph nodes and the recorder) publishes a
``DiagnosticArray`` once per second of wall time (steady clock, so also in
lockstep before ``/clock`` starts) with one status named after the node's
fully qualified name (``/uav2/sim_node``), ``hardware_id`` ``aftdo_ros``, and
the key/values below. :class:`Window` turns two snapshots of a node's
counters into those values, the level and a one-line message; it is pure
Python (no rclpy), so the rules are tested without a graph.

Values (all strings, as ``diagnostic_msgs/KeyValue`` wants):

* ``mode``; ``rate <topic>``: publish rate over the last window, Hz (wall
  clock); ``nominal <topic>``: the table's nominal rate (realtime) or the
  sim-time rate (lockstep, where the wall rate divided by it is the real-time
  factor);
* ``rejected``: inputs rejected (NaN/inf, malformed) so far, and
  ``rejected <topic>`` per input topic;
* ``stale``: stale or timed-out inputs so far (the node's ``*stale*``,
  ``*timeout*`` and ``motor_cut`` events) and ``event <name>`` per event;
* per node extras (``extra``): ``active_faults`` for the injector, the tick
  and sim time for the plant, messages written for the recorder.

Level: OK; WARN when in this window inputs were rejected, an input went
stale or timed out, or (realtime only, once the stream has started) a
stream's rate is more than :data:`RATE_TOLERANCE` below what the node's
inputs allowed: for a source node (no periodic inputs: the plant) its
nominal rate, for a consumer its nominal rate scaled by the fraction of its
fastest input that arrived (a consumer starved by its upstream is not
blamed; the upstream is); ERROR when a realtime stream published nothing for
a whole window while the node's inputs kept arriving. A consumer that got no
input for a whole window reports ``idle (no inputs)``, level OK: the end of a
run, or an upstream that is reported on its own.
"""
from dataclasses import dataclass, field
import json
from typing import Dict, List, Optional, Tuple

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from aftdo_ros import topics
from aftdo_ros.recording.bag import bag_files

OK, WARN, ERROR = 0, 1, 2
LEVEL_NAMES = {OK: 'OK', WARN: 'WARN', ERROR: 'ERROR'}
RATE_TOLERANCE = 0.05
HARDWARE_ID = 'aftdo_ros'
STALE_MARKS = ('stale', 'timeout', 'motor_cut')


def is_stale_event(name: str) -> bool:
    """True for an event key that counts as a stale / timed-out input."""
    return any(mark in name for mark in STALE_MARKS)


@dataclass
class Snapshot:
    """A node's counters at one instant (``wall`` s, steady clock)."""

    wall: float
    published: Dict[str, int]
    rejected: Dict[str, int]
    events: Dict[str, int]
    received: Dict[str, int] = field(default_factory=dict)


@dataclass
class Window:
    """The health of one node between two snapshots.

    Parameters
    ----------
    prev, now : Snapshot
        Counters at the start and the end of the window.
    nominal : dict
        ``{topic: nominal rate Hz}`` of the node's periodic publications.
    realtime : bool
        Rates are checked against the nominal ones only in realtime mode.
    extra : dict
        Further key/values of the node (strings or JSON-able values).
    inputs : dict
        ``{topic: nominal rate Hz}`` of the node's periodic inputs (empty for a
        source node).
    """

    def input_fraction(self) -> Optional[float]:
        """Return the fraction of its nominal rate the fastest input achieved, or None."""
        dt = self.now.wall - self.prev.wall
        best = None
        for topic, nominal in self.inputs.items():
            if nominal <= 0 or dt <= 0:
                continue
            n = self.now.received.get(topic, 0) - self.prev.received.get(topic, 0)
            frac = n / dt / nominal
            best = frac if best is None else max(best, frac)
        return best

    prev: Snapshot
    now: Snapshot
    nominal: Dict[str, float]
    realtime: bool
    extra: Dict[str, object] = field(default_factory=dict)
    inputs: Dict[str, float] = field(default_factory=dict)

    def rates(self) -> Dict[str, float]:
        """Return the publish rate (Hz) of every nominal topic over the window."""
        dt = self.now.wall - self.prev.wall
        out = {}
        for topic in self.nominal:
            n = self.now.published.get(topic, 0) - self.prev.published.get(topic, 0)
            out[topic] = n / dt if dt > 0 else 0.0
        return out

    def level_and_message(self) -> Tuple[int, str]:
        """Return ``(level, message)`` of the window (module docstring rules)."""
        level, notes = OK, []
        rej = sum(self.now.rejected.values()) - sum(self.prev.rejected.values())
        if rej > 0:
            level = WARN
            notes.append(f'{rej} input(s) rejected')
        stale = sorted(k for k, v in self.now.events.items()
                       if is_stale_event(k) and v > self.prev.events.get(k, 0))
        if stale:
            level = WARN
            notes.append('stale/timed out: ' + ', '.join(stale))
        if self.realtime:
            frac = self.input_fraction()
            if frac is not None and frac == 0.0:
                return level, ('; '.join(notes + ['idle (no inputs)']))
            allowed = 1.0 if frac is None else min(frac, 1.0)
            for topic, rate in self.rates().items():
                nominal = self.nominal[topic]
                started = self.prev.published.get(topic, 0) > 0
                if not started or nominal <= 0:
                    continue
                if rate == 0.0:
                    level = ERROR
                    notes.append(f'{topic}: nothing published'
                                 + ('' if frac is None else ' while inputs arrive'))
                elif (rate < (1.0 - RATE_TOLERANCE) * allowed * nominal
                      or (frac is None and rate > (1.0 + RATE_TOLERANCE) * nominal)):
                    level = max(level, WARN)
                    notes.append(f'{topic} {rate:.1f} Hz of {nominal:g} Hz')
        return level, ('; '.join(notes) if notes else 'ok')

    def values(self) -> List[Tuple[str, str]]:
        """Return the key/value pairs of the status, in a fixed order."""
        out = [('mode', 'realtime' if self.realtime else 'lockstep')]
        for topic, rate in self.rates().items():
            out.append((f'rate {topic}', f'{rate:.2f}'))
            out.append((f'nominal {topic}', f'{self.nominal[topic]:g}'))
        out.append(('rejected', str(sum(self.now.rejected.values()))))
        for topic in sorted(self.now.rejected):
            out.append((f'rejected {topic}', str(self.now.rejected[topic])))
        out.append(('stale', str(sum(v for k, v in self.now.events.items()
                                     if is_stale_event(k)))))
        for name in sorted(self.now.events):
            out.append((f'event {name}', str(self.now.events[name])))
        for key, value in self.extra.items():
            text = value if isinstance(value, str) else json.dumps(value,
                                                                   separators=(',', ':'))
            out.append((key, text))
        return out


def diagnostic_array(node_name: str, window: Window, stamp_ns: int):
    """Return the ``diagnostic_msgs/DiagnosticArray`` of one node's window.

    Parameters
    ----------
    node_name : str
        Fully qualified node name (the status ``name``).
    window : Window
    stamp_ns : int
        Header stamp, ns (the node's ROS clock: sim time in lockstep).
    """
    # ROS messages: the bag analysis runs without rclpy
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from aftdo_ros.messages import to_time   # rclpy messages, as above
    level, message = window.level_and_message()
    status = DiagnosticStatus(level=bytes([level]), name=node_name, message=message,
                              hardware_id=HARDWARE_ID,
                              values=[KeyValue(key=k, value=v) for k, v in window.values()])
    arr = DiagnosticArray(status=[status])
    arr.header.stamp = to_time(max(0, int(stamp_ns)))
    return arr


def status_dict(status) -> dict:
    """Return a decoded ``DiagnosticStatus`` (any reader) as a plain dict.

    ``{'name', 'level' (int), 'message', 'values': {key: value}}``.
    """
    level = status.level
    if isinstance(level, (bytes, bytearray)):
        level = level[0]
    return {'name': str(status.name), 'level': int(level), 'message': str(status.message),
            'values': {str(kv.key): str(kv.value) for kv in status.values}}


def summarise(arrays: List[Tuple[int, object]]) -> Dict[str, dict]:
    """Summarise recorded ``/diagnostics`` per node.

    Parameters
    ----------
    arrays : list of (log_time_ns, DiagnosticArray)
        Decoded messages in log-time order.

    Returns
    -------
    dict
        ``{node name: {'reports': n, 'worst': 'OK'|'WARN'|'ERROR', 'warn_reports': n,
        'last_message': str, 'rejected': int, 'stale': int, 'median_rate': {topic: Hz},
        'nominal': {topic: Hz}, 'extra': {key: value of the last report}}}``;
        ``median_rate`` is the median over the windows in which the topic was
        published, leaving out the first and the last of them (partial start-up
        and end-of-run windows).
    """
    per: Dict[str, List[dict]] = {}
    for _t, arr in arrays:
        for st in arr.status:
            d = status_dict(st)
            per.setdefault(d['name'], []).append(d)
    out = {}
    for name, reps in per.items():
        last = reps[-1]['values']
        series: Dict[str, List[float]] = {}
        nominal: Dict[str, float] = {}
        for rep in reps:
            for key, value in rep['values'].items():
                if key.startswith('rate ') and float(value) > 0:
                    series.setdefault(key[5:], []).append(float(value))
        median_rate = {}
        for topic, rates in series.items():
            core = rates[1:-1] if len(rates) > 2 else rates
            median_rate[topic] = float(sorted(core)[len(core) // 2]) if len(core) % 2 else \
                0.5 * (sorted(core)[len(core) // 2 - 1] + sorted(core)[len(core) // 2])
        for key, value in last.items():
            if key.startswith('nominal '):
                nominal[key[8:]] = float(value)
        skip = ('mode', 'rejected', 'stale')
        prefixes = ('rate ', 'nominal ', 'rejected ', 'event ')
        extra = {k: v for k, v in last.items() if not k.startswith(prefixes) and k not in skip}
        worst = max(r['level'] for r in reps)
        out[name] = {'reports': len(reps), 'worst': LEVEL_NAMES.get(worst, str(worst)),
                     'warn_reports': sum(1 for r in reps if r['level'] >= WARN),
                     'last_message': reps[-1]['message'],
                     'rejected': int(last.get('rejected', 0)),
                     'stale': int(last.get('stale', 0)),
                     'median_rate': median_rate, 'nominal': nominal, 'extra': extra}
    return out


#: a realtime run is degraded when sim time ran this much slower than the wall clock
DEGRADED_RTF = 0.98
#: ... or when the plant slowed sim time by more than this (s) in all
DEGRADED_SLOWED_S = 0.05


def is_degraded(real_time_factor: float, slowed_s: float) -> bool:
    """True when a realtime run's sim time ran measurably slower than the wall clock.

    Parameters
    ----------
    real_time_factor : float
        Sim time over wall time since tick 0 (1 = real time).
    slowed_s : float
        Sim seconds the plant gave up to stay in step with its inputs (s).
    """
    return bool(real_time_factor < DEGRADED_RTF or slowed_s > DEGRADED_SLOWED_S)


def real_time_summary(per_node: Dict[str, dict]) -> Optional[dict]:
    """The real-time factor a recorded realtime run ran at, from :func:`summarise`.

    Returns ``{'node', 'real_time_factor', 'sim_time_slowed_s', 'degraded'}`` of the
    node whose last report carries ``real_time_factor`` (the plant), or None
    (lockstep and offline runs have no real-time factor).
    """
    for name in sorted(per_node):
        extra = per_node[name].get('extra', {})
        if 'real_time_factor' not in extra:
            continue
        try:
            rtf = float(extra['real_time_factor'])
            slowed = float(extra.get('sim_time_slowed_s', 0.0))
        except (TypeError, ValueError):
            continue
        return {'node': name, 'real_time_factor': rtf, 'sim_time_slowed_s': slowed,
                'degraded': is_degraded(rtf, slowed)}
    return None


def real_time_lines(summaries: Dict[str, Dict[str, dict]]) -> List[str]:
    """Report lines, one per realtime run: its real-time factor and whether it degraded."""
    lines = []
    for label, per in summaries.items():
        rt = real_time_summary(per)
        if rt is None:
            continue
        state = ('**degraded**: the machine could not keep up, sim time ran slower than '
                 'the wall clock' if rt['degraded'] else 'not degraded')
        lines.append(f'- {label}: real-time factor {rt["real_time_factor"]:.3f} (sim time '
                     f'slowed {rt["sim_time_slowed_s"]:.3f} s in all), {state}.')
    return lines


def snapshot(wall: float, published: Dict[str, int], rejected: Dict[str, int],
             events: Dict[str, int], received: Optional[Dict[str, int]] = None) -> Snapshot:
    """Return a :class:`Snapshot` holding copies of the given counters."""
    return Snapshot(wall=float(wall), published=dict(published), rejected=dict(rejected),
                    events=dict(events), received=dict(received or {}))


def first_snapshot(wall: float) -> Snapshot:
    """Return the empty snapshot a node starts from."""
    return Snapshot(wall=float(wall), published={}, rejected={}, events={})


def active_fault_summary(active: Optional[dict]) -> List[str]:
    """Return ``['id:kind(motor|channel)', ...]`` of a ``fault/active`` dict (wind included)."""
    out = []
    for spec in (active or {}).get('faults', []):
        where = spec.get('motor', spec.get('channel', ''))
        out.append(f"{spec.get('id', '?')}:{spec.get('kind', '?')}"
                   + (f'({where})' if where != '' else ''))
    return out


def read_bag(bag_path, topic: str = topics.DIAGNOSTICS.name) -> List[Tuple[int, object]]:
    """Return ``[(log_time_ns, DiagnosticArray), ...]`` of a bag (mcap + mcap_ros2, no rclpy).

    Empty when the bag has no ``/diagnostics`` (offline bags) or cannot be read.
    """
    out = []
    for path in bag_files(bag_path):
        try:
            with open(path, 'rb') as fh:
                reader = make_reader(fh, decoder_factories=[DecoderFactory()])
                decoded = reader.iter_decoded_messages(topics=[topic], log_time_order=True)
                for _s, _c, msg, dec in decoded:
                    out.append((msg.log_time, dec))
        except Exception:  # noqa: BLE001 - damaged file: diagnostics are a summary only
            continue
    return out


def markdown_summary(summaries: Dict[str, Dict[str, dict]]) -> List[str]:
    """Return the report's "Graph health" table lines from ``{run label: summarise(...)}``."""
    lines = ['| run | node | reports | worst | WARN/ERROR reports | rejected | stale '
             '| median rate Hz (nominal) | last message |',
             '|---|---|---|---|---|---|---|---|---|']
    for label, per in summaries.items():
        for node in sorted(per):
            s = per[node]
            rates = ', '.join(f'{t} {r:.1f} ({s["nominal"].get(t, 0):g})'
                              for t, r in sorted(s['median_rate'].items())[:3]) or '-'
            lines.append(f'| {label} | `{node}` | {s["reports"]} | {s["worst"]} | '
                         f'{s["warn_reports"]} | {s["rejected"]} | {s["stale"]} | {rates} | '
                         f'{s["last_message"]} |')
    return lines
