"""Helpers shared by the whole-graph and recorder tests (not a test module).

Bag readers: two independent decoders of a recorded bag folder, each
deserializing every message:

* :func:`bag_messages` - ``mcap`` + ``mcap_ros2.decoder.DecoderFactory``
  (types from the MCAP schemas);
* :func:`bag_messages_rosbags` - ``rosbags.highlevel.AnyReader`` with an EMPTY
  typestore, so every type comes only from the bag's own schemas.

Scenario: :func:`hover_scenario` writes the calm/windy hover scenario the
graph tests fly. A probed run: :func:`run_probed`. Waiting on a running
graph: :func:`wait_sim_time`, :func:`wait_sim_done`. Domains:
:func:`fresh_domain` gives every graph run of a test process a ROS domain of
its own.
"""
import dataclasses
import os
import time
from pathlib import Path
from typing import Dict, Iterator, List, Optional, Sequence, Tuple

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import yaml


DOMAINS = range(5, 96)
_domains = {'runs': 0, 'start': 0}


def worker_domains() -> List[int]:
    """The ROS domains of this test process: all of 5..95, or an xdist worker's share.

    Worker ``w`` of ``n`` (``PYTEST_XDIST_WORKER`` gw<w>, ``PYTEST_XDIST_WORKER_COUNT``)
    has the domains ``d`` with ``(d - 5) % n == w``.
    """
    n = int(os.environ.get('PYTEST_XDIST_WORKER_COUNT', '1'))
    w = int(os.environ.get('PYTEST_XDIST_WORKER', 'gw0')[2:] or 0)
    return [d for d in DOMAINS if (d - DOMAINS[0]) % n == w % n]


def fresh_domain() -> int:
    """A ROS domain no earlier graph run of this test process used; also set in the env.

    Two graph runs in one domain, one after the other, can see each other: a
    participant that left without its DDS clean-up stays in discovery until its
    lease ends, and the next run's readiness handshake may count its endpoints
    as matched subscribers that never take a message. Each call steps to the
    next of the process's domains (:func:`worker_domains`: no repeat for 45
    calls or more) from the process's first ``ROS_DOMAIN_ID`` (conftest.py), and
    sets ``ROS_DOMAIN_ID`` so that probes and rclpy contexts made afterwards join
    the same domain.
    """
    mine = worker_domains()
    if not _domains['runs']:
        start = int(os.environ.get('ROS_DOMAIN_ID', mine[0]))
        _domains['start'] = mine.index(start) if start in mine else 0
    _domains['runs'] += 1
    dom = mine[(_domains['start'] + _domains['runs']) % len(mine)]
    os.environ['ROS_DOMAIN_ID'] = str(dom)
    return dom


def run_probed(cfg, probed: Sequence[str], timeout: float):
    """Run a graph with a :class:`~aftdo_ros.bench.graph.Probe` on ``probed``.

    The probe is one of the run's ``extra_subscribers``, so tick 0 waits until
    every publisher of a probed topic matched it: the probe sees the run from
    the first tick however slowly discovery goes (a probe that is not counted
    missed the first 1.3 s of a lockstep run on a loaded machine).

    Returns
    -------
    res : launcher.RunResult
    data : dict
        ``{topic: (stamps_ns (n,), values (n, ...))}`` sorted by stamp.
    """
    from aftdo_ros import launcher
    from aftdo_ros.bench.graph import Probe
    probe = Probe(list(probed))
    cfg.extra_subscribers = probe.names
    try:
        res = launcher.run_graph(cfg, timeout=timeout)
        drain_probe(probe, res, probed)
    finally:
        probe.close()
    data = {}
    for topic in probed:
        recs = sorted(probe.snapshot(topic), key=lambda r: r[1])
        data[topic] = (np.array([r[1] for r in recs]), np.array([r[2] for r in recs]))
    return res, data


def drain_probe(probe, res, probed: Sequence[str], timeout: float = 30.0) -> None:
    """Wait (at most ``timeout`` wall s) until the probe took every message of ``probed``.

    The graph's publishers' counts (``res.stats``) are what the probe must hold: a
    probe thread starved of CPU on a loaded machine is still taking the end of the
    run (reliable, :data:`~aftdo_ros.bench.graph.PROBE_DEPTH` deep) when the graph
    has ended.
    """
    want = {t: sum(st.get('published', {}).get(t, 0) for st in res.stats.values())
            for t in probed}
    deadline = time.monotonic() + timeout
    while (any(probe.count(t) < n for t, n in want.items())
           and time.monotonic() < deadline):
        time.sleep(0.05)


def iter_mcap(folder: Path, topics: Optional[Sequence[str]] = None
              ) -> Iterator[Tuple[str, str, int, object]]:
    """Yield ``(topic, schema name, log_time_ns, decoded message)`` of every message.

    Reader: ``mcap`` + ``mcap_ros2.decoder.DecoderFactory``, each file of
    ``metadata.yaml``'s ``relative_file_paths`` in log-time order. ``topics``
    (fully qualified names): only the messages of these topics, the others are
    neither read nor decoded (a pass over a few topics of a long bag).
    """
    folder = Path(folder)
    meta = bag_metadata(folder)
    wanted = None if topics is None else list(topics)
    for rel in meta['relative_file_paths']:
        with open(folder / rel, 'rb') as fh:
            reader = make_reader(fh, decoder_factories=[DecoderFactory()])
            for schema, ch, msg, dec in reader.iter_decoded_messages(topics=wanted,
                                                                     log_time_order=True):
                yield ch.topic, schema.name, msg.log_time, dec


def bag_metadata(folder: Path) -> dict:
    """Return ``rosbag2_bagfile_information`` of a bag folder's ``metadata.yaml``."""
    text = (Path(folder) / 'metadata.yaml').read_text()
    return yaml.safe_load(text)['rosbag2_bagfile_information']


def bag_messages(folder: Path, topics: Optional[Sequence[str]] = None
                 ) -> Tuple[dict, Dict[str, list]]:
    """Decode every message of a bag folder with mcap + mcap_ros2 (``topics``: only
    theirs, :func:`iter_mcap`).

    Returns
    -------
    meta : dict
        ``rosbag2_bagfile_information`` of ``metadata.yaml``.
    messages : dict
        ``{topic: [(log_time_ns, decoded message), ...]}`` in log-time order.
    """
    out = {}
    for topic, _schema, log_ns, dec in iter_mcap(folder, topics):
        out.setdefault(topic, []).append((log_ns, dec))
    return bag_metadata(folder), out


def bag_schemas(folder: Path) -> Dict[str, str]:
    """Return ``{topic: schema name}`` of every channel of a bag folder (MCAP summaries)."""
    folder = Path(folder)
    out = {}
    for f in sorted(folder.glob('*.mcap')):
        with open(f, 'rb') as fh:
            summary = make_reader(fh).get_summary()
        for ch in summary.channels.values():
            out[ch.topic] = summary.schemas[ch.schema_id].name
    return out


def iter_rosbags(folder: Path, types: Optional[Dict[str, str]] = None
                 ) -> Iterator[Tuple[str, str, int, object]]:
    """Yield ``(topic, type, log_time_ns, message)`` of every message, deserialized by rosbags.

    Reader: ``rosbags.highlevel.AnyReader`` with an EMPTY typestore, so every
    type definition comes from the bag's own schemas. ``types`` (if given) is
    filled with ``{topic: 'pkg/msg/Type'}`` of every connection.
    """
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    with AnyReader([Path(folder)], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        if types is not None:
            types.update({conn.topic: conn.msgtype for conn in reader.connections})
        for conn, log_ns, raw in reader.messages():
            yield conn.topic, conn.msgtype, log_ns, reader.deserialize(raw, conn.msgtype)


def bag_messages_rosbags(folder: Path) -> Tuple[Dict[str, str], Dict[str, list]]:
    """Decode every message of a bag folder with rosbags' AnyReader and an EMPTY typestore.

    Returns
    -------
    types : dict
        ``{topic: 'pkg/msg/Type'}`` of every connection.
    messages : dict
        ``{topic: [(log_time_ns, deserialized message), ...]}`` in bag order.
    """
    types, out = {}, {}
    for topic, _type, log_ns, msg in iter_rosbags(folder, types):
        out.setdefault(topic, []).append((log_ns, msg))
    return types, out


def plain(obj):
    """Return a message of either reader as nested dicts/lists of Python scalars.

    rosbags gives dataclasses (with ``__msgtype__``) and numpy arrays, mcap_ros2
    gives slotted objects and lists; both become the same structure, so the two
    readers' decodings of one message compare equal with ``==``.
    """
    if obj is None or isinstance(obj, (str, bytes, bool, int, float)):
        return obj
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (list, tuple)):
        return [plain(x) for x in obj]
    if dataclasses.is_dataclass(obj):
        return {f.name: plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)
                if f.name != '__msgtype__'}
    slots = getattr(type(obj), '__slots__', None)
    if slots:
        return {k: plain(getattr(obj, k)) for k in slots}
    return {k: plain(v) for k, v in vars(obj).items()}


def hover_scenario(path: Path, name: str, duration: float,
                   wind: Optional[Sequence[float]] = None) -> Path:
    """Write a hover-at-5-m scenario (realistic preset, seed 1) to ``path``; return ``path``.

    Parameters
    ----------
    path : Path
        YAML file to write.
    name : str
        Scenario name.
    duration : float
        Duration, s.
    wind : sequence of 3 floats or None
        Constant wind velocity, world frame, m/s (None: no wind).
    """
    wind_text = ('wind: []\n' if wind is None else
                 f'wind:\n  - {{kind: constant, velocity: [{", ".join(map(str, wind))}]}}\n')
    path = Path(path)
    path.write_text(f'name: {name}\npreset: realistic\nduration: {duration}\nseed: 1\n'
                    'rates: {plant_dt: 0.001, control_hz: 250.0, position_hz: 50.0}\n'
                    'reference: {kind: hover, position: [0.0, 0.0, 5.0], yaw: 0.0}\n'
                    f'{wind_text}faults: []\n')
    return path


def published_counts(stats: Dict[str, dict]) -> Dict[str, Tuple[str, int]]:
    """Return ``{fully qualified topic: (publishing node, count)}`` from the nodes' stats.

    ``/diagnostics`` (published by every node) and ``/tf`` (by sim_node and
    fault_injector_node) are left out: see :func:`diagnostics_counts` and
    :func:`tf_counts`.
    """
    out = {}
    for node, st in stats.items():
        for name, n in st.get('published', {}).items():
            if name in ('/diagnostics', '/tf'):
                continue
            fq = name if name.startswith('/') else '/' + name
            assert fq not in out, f'{fq} published by {out[fq][0]} and {node}'
            out[fq] = (node, int(n))
    return out


def diagnostics_counts(stats: Dict[str, dict]) -> Dict[str, int]:
    """Return ``{node: /diagnostics messages it published}`` from the nodes' stats."""
    return {node: int(st.get('published', {}).get('/diagnostics', 0))
            for node, st in stats.items()}


def tf_counts(stats: Dict[str, dict]) -> Dict[str, int]:
    """Return ``{node: /tf messages it published}`` of the nodes that published any."""
    out = {node: int(st.get('published', {}).get('/tf', 0)) for node, st in stats.items()}
    return {k: v for k, v in out.items() if v}


#: events of a lockstep node that waited out a wall-clock bound and went on without an
#: input (docs/nodes.md "Stale inputs"): a run with one took the degraded path
LOCKSTEP_FALLBACKS = ('start_timeout', 'input_timeout', 'inputs_late', 'dhat_stale')


def lockstep_fallbacks(stats: Dict[str, dict]) -> Dict[str, Dict[str, int]]:
    """Return ``{node: {event: count}}`` of the wall-clock fallbacks a lockstep run took.

    Empty in a run that waited for every input: one that is not no longer equals
    ``aftdo sim`` because a node was starved of CPU past ``input_timeout_s`` or
    ``optional_timeout_s`` (wall s), whatever its code does.
    """
    out = {}
    for node, st in stats.items():
        got = {k: int(v) for k, v in st.get('events', {}).items()
               if k in LOCKSTEP_FALLBACKS or k.startswith(('timeout_', 'stale_'))}
        if got:
            out[node] = got
    return out


def stamps_ns(records: List[tuple]) -> List[int]:
    """Header stamps (ns) of ``[(log, msg), ...]`` (works for both readers' messages)."""
    return [m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec for _l, m in records]


def wait_sim_time(probe, t_s: float, timeout: float = 60.0, graph=None,
                  poll_s: float = 0.05) -> int:
    """Return the first ``sim/odom`` stamp (ns) at or past ``t_s`` seen by ``probe``.

    Raises AssertionError after ``timeout`` wall seconds, or at once when
    ``graph`` is given and one of its nodes exited early.
    """
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        s = probe.latest_stamp('sim/odom')
        if s is not None and s >= t_s * 1e9:
            return s
        if graph is not None:
            assert not graph.early_exits()
        time.sleep(poll_s)
    raise AssertionError(f'sim time {t_s} s not reached')


def wait_sim_done(graph, timeout: float = 90.0) -> None:
    """Wait until the graph's sim_node finished its run (AssertionError after ``timeout``)."""
    deadline = time.monotonic() + timeout
    while not graph.sim_done() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert graph.sim_done()


# ------------------------------------------------------------ Foxglove layout

FOXGLOVE_LAYOUT = Path(__file__).resolve().parent.parent / 'config' / 'foxglove' / 'aftdo.json'


def layout_references(path: Path = FOXGLOVE_LAYOUT) -> Tuple[List[Tuple[str, list]], set, set]:
    """Return what a Foxglove layout names: message paths, topics and TF frames.

    Returns
    -------
    paths : list of (topic, [field or index, ...])
        Every message path of every panel (``/sim/rotor_speed.velocity[0]`` ->
        ``('/sim/rotor_speed', ['velocity', 0])``).
    topics : set of str
        Every topic a panel names (paths, 3D topics, diagnostics topic).
    frames : set of str
        TF frames the 3D panel follows or lists.
    """
    import json
    import re
    doc = json.loads(Path(path).read_text())
    paths, topic_set, frames = [], set(), set()

    def add_path(text):
        topic, _, rest = text.partition('.')
        fields = []
        for part in rest.split('.'):
            m = re.fullmatch(r'([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)', part)
            assert m, f'unsupported message path part {part!r} in {text!r}'
            fields.append(m.group(1))
            fields.extend(int(i) for i in re.findall(r'\[(\d+)\]', m.group(2)))
        paths.append((topic, fields))
        topic_set.add(topic)

    for panel_id, cfg in doc['configById'].items():
        for p in cfg.get('paths', []):
            add_path(p['value'])
        if 'topicToRender' in cfg:
            topic_set.add(cfg['topicToRender'])
        if panel_id.startswith('3D!'):
            topic_set.update(cfg.get('topics', {}))
            frames.add(cfg['followTf'])
            frames.update(k.split(':', 1)[1] for k in cfg.get('transforms', {})
                          if k.startswith('frame:'))
    return paths, topic_set, frames


def resolve_path(msg, fields):
    """Return the value of ``fields`` (names and indices) in a decoded message."""
    value = msg
    for f in fields:
        value = value[f] if isinstance(f, int) else getattr(value, f)
    return value


def offline_bag(folder: Path, scenario: str = 'paper_b', duration: float = 9.0) -> Path:
    """Write ``aftdo sim SCENARIO --duration D --out FOLDER`` (the graph's topics); return it.

    The default flies scenario B across its 8.5 s fault.
    """
    from aftdo_ros.cli import main
    assert main(['sim', scenario, '--duration', str(duration), '--out', str(folder),
                 '--json']) == 0
    return Path(folder)
