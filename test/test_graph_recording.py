"""Whole-graph recording: every topic in the bag, zero loss, read by two independent readers.

The real graph (``aftdo_ros.launcher.run_graph``: five nodes + recorder_node)
on the private domain of conftest.py:

* lockstep, scenario B shortened to 4 s (1000 control ticks);
* realtime, 60 s of a hover in a 2.2 m/s constant wind at the nominal rates.

Each bag folder is read back by (a) ``rosbags.highlevel.AnyReader`` with an
EMPTY typestore (types only from the bag's schemas) and (b) ``mcap`` +
``mcap_ros2``, both deserializing every message. Per topic, the count each
publishing node reports (``DIR/stats/<node>.json``) must equal the recorder's
own received count (``metadata.yaml`` custom_data ``aftdo.received``), the
metadata count and what each reader decodes: zero loss.
"""
import json
import time

import numpy as np

import pytest

from aftdo_ros import launcher, topics
from aftdo_ros.core import registry
from aftdo_ros.bench.graph import publisher_rates
import graph_util
from graph_util import (bag_metadata, bag_schemas, diagnostics_counts, hover_scenario,
                        iter_mcap, iter_rosbags, plain, published_counts, stamps_ns,
                        tf_counts)

pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.timeout(240)]

LOCK_DURATION = 4.0
LOCK_TICKS = 1000           # 4.0 s * 250 Hz
TC_NS = 4_000_000           # control period, ns
TP_NS = 20_000_000          # position period, ns
RT_DURATION = 60.0


def fq(name: str) -> str:
    """Fully qualified topic name (root namespace)."""
    return name if name.startswith('/') else '/' + name


def graph_topics(mode: str, estimator: str = registry.DEFAULT_ESTIMATOR):
    """Topics of aftdo_ros.topics.TOPICS the graph publishes in ``mode``.

    ``fault/command`` comes from the user (nobody in these runs); ``/clock``
    only exists in lockstep; ``run/ready`` is a marker nobody publishes. Not
    here: ``/tf`` (two publishers, sim_node and fault_injector_node:
    :func:`check_tf`) and ``/diagnostics`` (every node publishes it:
    :func:`check_diagnostics`). The ``estimator/*`` topics are here when the run
    has the shared estimator (the default; estimator_node runs only then,
    ``registry.graph_nodes``).
    """
    skip = ('user',) if registry.ESTIMATOR_NODE in registry.graph_nodes(estimator) else (
        'user', registry.ESTIMATOR_NODE)
    return [t for t in topics.live()
            if t.source not in skip and t.rate != topics.RATE_NEVER
            and not (t.name == '/clock' and mode != 'lockstep')
            and t.name not in (topics.DIAGNOSTICS.name, topics.TF.name)]


def check_tf(res, readers, ticks=None) -> int:
    """Assert the live /tf is recorded whole: one message per odometry message, none lost.

    sim_node publishes one per ``sim/odom``, fault_injector_node one per
    ``sensors/odom``; the recorder records them (it derives none). Returns
    the number of /tf messages.
    """
    meta = bag_metadata(res.bag)
    counts = {t['topic_metadata']['name']: int(t['message_count'])
              for t in meta['topics_with_message_count']}
    n_tf = counts['/tf']
    pub = tf_counts(res.stats)
    assert set(pub) == {'sim_node', 'fault_injector_node'}, pub
    assert n_tf == sum(pub.values())
    assert pub['sim_node'] == counts['/sim/odom'] and \
        pub['fault_injector_node'] == counts['/sensors/odom']
    assert 'aftdo.tf_written' not in meta['custom_data']
    if ticks is not None:
        assert n_tf == 2 * ticks
    for reader, (types, got, _msgs) in readers.items():
        assert types['/tf'] == 'tf2_msgs/msg/TFMessage', reader
        assert got['/tf'] == n_tf, reader
    return n_tf


def check_diagnostics(res, readers) -> dict:
    """Assert every node's /diagnostics reached the bag (about 1 Hz); return counts per node."""
    from aftdo_ros import diagnostics
    pub = diagnostics_counts(res.stats)
    assert set(pub) >= {'sim_node', 'fault_injector_node', 'observer_node', 'position_node',
                        'attitude_node'}
    arrays = [(0, m) for m in iter_decoded(res.bag, '/diagnostics')]
    summary = diagnostics.summarise(arrays)
    for node, n in pub.items():
        assert n >= 1, node
        assert summary['/' + node]['reports'] >= n - 1, (node, summary['/' + node], n)
    assert summary['/recorder_node']['reports'] >= 1
    wall = max(st['wall_s'] for st in res.stats.values())
    for node, n in pub.items():   # 1 Hz of wall time while the node ran
        assert n <= wall + 2, (node, n, wall)
    return summary


def odom_stamps_and_log_times(bag):
    """Yield ``(header stamp ns, log time ns)`` of every recorded ``/sim/odom``."""
    for _name, _schema, log, msg in iter_mcap(bag, ['/sim/odom']):
        yield msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec, log


def iter_decoded(bag, topic):
    """Yield the decoded messages of ``topic`` (mcap + mcap_ros2; only ``topic`` is read)."""
    for _name, _schema, _log, msg in iter_mcap(bag, [topic]):
        yield msg


def read_both(bag, keep: bool):
    """Read a bag with both readers; return per reader ``(types, counts, messages)``.

    ``messages`` ({topic: [plain message, ...]}) only for the graph's topics and
    only when ``keep`` (the realtime bag is too big to hold twice).
    """
    wanted = {fq(t.name) for t in topics.TOPICS}
    out = {}
    for name, it in (('rosbags', iter_rosbags), ('mcap', iter_mcap)):
        types, counts, msgs = {}, {}, {}
        gen = it(bag, types) if name == 'rosbags' else it(bag)
        for topic, type_name, _log, msg in gen:
            counts[topic] = counts.get(topic, 0) + 1
            if name == 'mcap':
                types.setdefault(topic, type_name)
            if keep and topic in wanted:
                msgs.setdefault(topic, []).append(msg)
        if name == 'mcap':
            types.update(bag_schemas(bag))     # channels without messages too
        out[name] = (types, counts, msgs)
    return out


def check_zero_loss(res, mode: str, readers) -> dict:
    """Assert every graph topic is in the bag with its type and no message lost.

    Returns ``{topic: published count}``.
    """
    pub = published_counts(res.stats)
    meta = bag_metadata(res.bag)
    meta_counts = {t['topic_metadata']['name']: int(t['message_count'])
                   for t in meta['topics_with_message_count']}
    meta_types = {t['topic_metadata']['name']: t['topic_metadata']['type']
                  for t in meta['topics_with_message_count']}
    received = json.loads(meta['custom_data']['aftdo.received'])
    assert '/fault/command' not in pub     # nobody publishes it in these runs
    counts = {}
    for t in graph_topics(mode):
        name = fq(t.name)
        assert name in pub, f'{name}: no node reports publishing it'
        node, n_pub = pub[name]
        assert node == t.source, (name, node)
        assert meta_types.get(name) == t.type_name, (name, meta_types.get(name))
        for reader, (types, got, _msgs) in readers.items():
            assert types.get(name) == t.type_name, (reader, name, types.get(name))
            assert got.get(name, 0) == n_pub, (reader, name, got.get(name, 0), n_pub)
        assert meta_counts[name] == n_pub, (name, meta_counts[name], n_pub)
        assert received[name] == n_pub, (name, received[name], n_pub)
        counts[name] = n_pub
    if mode == 'realtime':
        assert '/clock' not in pub and '/clock' not in meta_counts
    return counts


def assert_closed(bag) -> None:
    """Assert the bag was closed: every MCAP file has its summary, counts match metadata."""
    from mcap.reader import make_reader
    meta = bag_metadata(bag)
    total = 0
    for rel in meta['relative_file_paths']:
        with open(bag / rel, 'rb') as fh:
            summary = make_reader(fh).get_summary()
        assert summary is not None and summary.statistics is not None, rel
        total += summary.statistics.message_count
    assert total == meta['message_count'] > 0


# ---------------------------------------------------------------- lockstep


@pytest.fixture(scope='module')
def lockstep(tmp_path_factory):
    out = tmp_path_factory.mktemp('rec_lockstep') / 'run'
    # composed: the same bytes as separate processes (test_graph_lockstep.py), the
    # recorder a process of its own as always
    cfg = launcher.GraphConfig(scenario='paper_b', controller='aftdo', mode='lockstep',
                               out=str(out), duration=LOCK_DURATION,
                               domain_id=graph_util.fresh_domain(), record=True,
                               compose=True)
    res = launcher.run_graph(cfg, timeout=150.0)
    assert res.ok, (res.codes, res.failed)
    return res, read_both(res.bag, keep=True)


def test_lockstep_every_topic_recorded_with_zero_loss(lockstep):
    res, readers = lockstep
    assert res.stats['sim_node']['ticks'] == LOCK_TICKS
    assert_closed(res.bag)
    counts = check_zero_loss(res, 'lockstep', readers)
    # lockstep: every tick's message exists, so the counts are the tick counts
    for t in graph_topics('lockstep'):
        n = counts[fq(t.name)]
        if t.rate == topics.RATE_CONTROL:
            assert n == LOCK_TICKS, t.name
        elif t.rate == topics.RATE_POSITION:
            assert n == LOCK_TICKS // 5, t.name
    assert counts['/run/info'] == 1
    assert counts['/fault/status'] == 0
    assert counts['/fault/active'] >= 1      # the initial (empty or wind) state
    # the default estimator (shared): its estimate is recorded and run/info names it
    assert registry.DEFAULT_ESTIMATOR == 'shared' and counts['/estimator/odom'] == LOCK_TICKS
    info = json.loads(next(iter_decoded(res.bag, '/run/info')).data)
    assert info['estimator'] == 'shared'
    n_tf = check_tf(res, readers, ticks=LOCK_TICKS)
    diag = check_diagnostics(res, readers)
    print(f'  /tf {n_tf} (2 per tick), /diagnostics per node: '
          + ', '.join(f'{k} {v["reports"]}' for k, v in sorted(diag.items())))
    print('lockstep recording, 4 s of paper_b: messages per topic (published = recorded = '
          'decoded by rosbags and mcap):')
    for name, n in counts.items():
        print(f'  {name:28s} {n:6d}')


def test_lockstep_both_readers_decode_identical_messages(lockstep):
    _res, readers = lockstep
    rb, mc = readers['rosbags'][2], readers['mcap'][2]
    for t in graph_topics('lockstep') + [topics.TF]:
        name = fq(t.name)
        a = [plain(m) for m in rb.get(name, [])]
        b = [plain(m) for m in mc.get(name, [])]
        assert a == b, name
    # DiagnosticStatus.level is a ROS 'byte': rosbags gives an int, mcap_ros2 bytes
    from aftdo_ros.diagnostics import status_dict
    a = [[status_dict(s) for s in m.status] for m in rb['/diagnostics']]
    b = [[status_dict(s) for s in m.status] for m in mc['/diagnostics']]
    assert a == b and len(a) >= 6
    # /tf: odom -> base_link (+ the rotor joints) from sim_node, odom -> base_link_measured
    # from fault_injector_node, each the pose of its odometry message of the tick
    tf = {'base_link': [], 'base_link_measured': []}
    for m in mc['/tf']:
        tr = m.transforms[0]
        assert tr.header.frame_id == 'odom'
        if tr.child_frame_id == 'base_link':   # + the rotor joints on position ticks
            assert len(m.transforms) == (5 if len(tf['base_link']) % 5 == 0 else 1)
        else:
            assert len(m.transforms) == 1
        tf[tr.child_frame_id].append(tr)
    for child, odom in (('base_link', '/sim/odom'), ('base_link_measured', '/sensors/odom')):
        assert len(tf[child]) == len(mc[odom]) == LOCK_TICKS
        for tr, o in zip(tf[child], mc[odom]):
            assert plain(tr.header.stamp) == plain(o.header.stamp)
            p = o.pose.pose.position
            assert (tr.transform.translation.x, tr.transform.translation.y,
                    tr.transform.translation.z) == (p.x, p.y, p.z)
    # content: the stamps of tick k are round(k * Tc) (position topics every 5th tick)
    for t in graph_topics('lockstep'):
        name = fq(t.name)
        if t.rate == topics.RATE_CONTROL and name != '/clock':
            got = stamps_ns([(None, m) for m in mc[name]])
            assert got == [k * TC_NS for k in range(LOCK_TICKS)], name
        elif t.rate == topics.RATE_POSITION:
            got = stamps_ns([(None, m) for m in mc[name]])
            assert got == [k * TP_NS for k in range(LOCK_TICKS // 5)], name
    clock = [m.clock.sec * 1_000_000_000 + m.clock.nanosec for m in rb['/clock']]
    assert clock == [k * TC_NS for k in range(LOCK_TICKS)]
    info = json.loads(rb['/run/info'][0].data)
    assert info['controller'] == 'aftdo' and 'paper_b' in str(info['scenario'])
    for m in rb['/fault/active']:
        assert isinstance(json.loads(m.data)['faults'], list)
    # JointState layout and the odometry frames survive the round trip
    for name in ('/sim/rotor_speed', '/control/motor_cmd', '/sim/motor_cmd'):
        assert all(list(m.name) == list(topics.MOTOR_NAMES) and len(m.velocity) == 4
                   for m in rb[name]), name
    assert all(m.header.frame_id == 'odom' and m.child_frame_id == 'base_link'
               for m in rb['/sim/odom'])


def test_lockstep_bag_zstd_chunks_and_measured_covariance(lockstep):
    """The recorder's default bag has zstd chunks and one rosbag2 metadata record per
    file; sensors/odom carries the run's sensor-noise covariance (the offline bag's too),
    sim/odom (the true state) none."""
    from mcap.reader import make_reader
    from aftdo_ros import messages as m
    res, readers = lockstep
    meta = bag_metadata(res.bag)
    for rel in meta['relative_file_paths']:
        with open(res.bag / rel, 'rb') as fh:
            reader = make_reader(fh)
            assert {c.compression for c in reader.get_summary().chunk_indexes} == {'zstd'}
            assert [r.name for r in reader.iter_metadata()] == ['rosbag2']
    mc = readers['mcap'][2]
    info = json.loads(mc['/run/info'][0].data)
    pose, twist = m.odometry_covariance(info['noise'])
    assert pose[0] > 0 and twist[35] > 0
    assert all(list(o.pose.covariance) == list(pose) and list(o.twist.covariance) == list(twist)
               for o in mc['/sensors/odom'])
    assert not any(any(o.pose.covariance) for o in mc['/sim/odom'])


# ---------------------------------------------------------------- realtime


@pytest.mark.realtime
def test_realtime_60s_zero_loss_rates_and_complete_bag(tmp_path):
    sc = hover_scenario(tmp_path / 'windy_hover.yaml', 'windy_hover', RT_DURATION,
                        wind=[2.0, 1.0, 0.0])
    cfg = launcher.GraphConfig(scenario=str(sc), controller='aftdo', mode='realtime',
                               out=str(tmp_path / 'rt'),
                               domain_id=graph_util.fresh_domain(), record=True)
    t_launch = time.time_ns()
    res = launcher.run_graph(cfg, timeout=180.0)
    assert res.ok, (res.codes, res.failed)
    sim = res.stats['sim_node']
    assert sim['ticks'] == int(RT_DURATION * 250)
    # the bag is complete after the clean stop: both readers decode every message
    readers = read_both(res.bag, keep=False)
    assert_closed(res.bag)
    counts = check_zero_loss(res, 'realtime', readers)
    check_tf(res, readers)
    check_diagnostics(res, readers)
    # stamps on the ROS clock the nodes run on (system time), epoch + t_k: next to the
    # recorder's log times (receive time, same clock), and the analysis still starts at t = 0
    stamps_logs = sorted(odom_stamps_and_log_times(res.bag))
    lag = np.array([log - stamp for stamp, log in stamps_logs])
    info = json.loads(next(iter_decoded(res.bag, '/run/info')).data)
    epoch = info['stamp_epoch_ns']
    assert 0 < epoch - t_launch < 120e9      # tick 0 after the launch: today, not 1970
    print(f'realtime stamps: epoch {epoch} ns; recorder log time - stamp of sim/odom: '
          f'tick 0 {lag[0] / 1e6:.2f} ms, median {np.median(lag) / 1e6:.2f} ms, '
          f'p99 {np.percentile(lag, 99) / 1e6:.2f} ms, min {lag.min() / 1e6:.2f} ms; '
          f'sim time slowed {sim.get("slowed_s", 0.0):.3f} s')
    # same clock: every message is logged after its stamp, and tick 0 (stamped with the
    # epoch, published at once) within 0.5 s. Later ticks are published at epoch + t_k
    # plus the wall time the plant's schedule slipped by until then (the tick-0 hand-shake
    # and every re-basing, sim_node `slowed_s`), so their lag is that slip plus the
    # recorder's delay: it grows with the time sim time slowed (the median of a CI run at
    # a real-time factor of 0.6 was 3.06 s, the 1st percentile 0.61 s once), and the
    # recorder's throughput is judged by the zero-loss counts above
    assert stamps_logs[0][0] == epoch
    assert lag.min() > 0 and lag[0] < 0.5e9
    from aftdo_ros.analysis.rundata import load_run
    run = load_run(res.bag)
    assert run.t[0] == 0.0 and run.t[-1] == pytest.approx(RT_DURATION - 0.004, abs=1e-6)
    streams = [t.name for t in graph_topics('realtime')
               if t.rate in (topics.RATE_CONTROL, topics.RATE_POSITION)]
    # rates are judged against the nominal ones times the real-time factor the run
    # reports (the machine's speed is `aftdo bench graph`'s figure, not this test's)
    rtf = sim['real_time_factor']
    rows = publisher_rates(res.stats, streams, 250.0 * rtf, 50.0 * rtf,
                           {name: counts[name] for name in counts})
    print(f'realtime recording, {RT_DURATION:g} s windy hover: plant '
          f'{sim["wall_tick_rate_hz"]:.2f} Hz, real-time factor {rtf:.3f}; per topic: '
          'nominal Hz x factor, published, achieved Hz '
          '(publisher counter over its wall-clock span), deviation %, recorded')
    for r in rows:
        print(f'  {r["topic"]:28s} {r["nominal_hz"]:6.1f} {r["count"]:6d} '
              f'{r["rate_hz"]:8.2f} {r["deviation_pct"]:+7.2f} {r["recorded"]:6d}')
    print(f'  run/info {counts["/run/info"]}, fault/active {counts["/fault/active"]}, '
          f'fault/status {counts["/fault/status"]}')
    assert sim['wall_tick_rate_hz'] == pytest.approx(250.0 * rtf, rel=0.02)
    for r in rows:
        assert r['recorded'] == r['count'], r
        assert abs(r['deviation_pct']) <= 10.0, r
        assert r['count'] >= 0.9 * RT_DURATION * r['nominal_hz'] / rtf, r
    # the report states the real-time factor the run ran at (from the bag's /diagnostics)
    import re
    from aftdo_ros.analysis.report import write_report
    text = write_report([run], tmp_path / 'rep').read_text()
    found = re.findall(r'real-time factor ([0-9.]+) \(sim time slowed ([0-9.]+) s', text)
    assert len(found) == 1, text
    assert float(found[0][0]) == pytest.approx(sim['real_time_factor'], abs=0.02)


def test_foxglove_layout_names_only_what_the_graph_bag_holds(lockstep):
    from graph_util import layout_references, resolve_path
    res, readers = lockstep
    msgs = readers['mcap'][2]
    types = readers['mcap'][0]
    paths, names, frames = layout_references()
    assert names <= set(types), names - set(types)
    for topic, fields in paths:
        if msgs.get(topic):
            assert all(isinstance(resolve_path(m, fields), (int, float, str))
                       for m in msgs[topic]), (topic, fields)
        else:   # a channel without messages in this run (fault/status): the schema's field
            from aftdo_ros.recording.schemas import msg_text
            assert f' {fields[0]}' in msg_text(types[topic]), (topic, fields)
    seen = {t.child_frame_id for m in msgs['/tf'] for t in m.transforms}
    assert frames <= seen | {'odom'}


def test_report_summarises_the_recorded_diagnostics(lockstep, tmp_path):
    from aftdo_ros.analysis.report import write_report
    from aftdo_ros.analysis.rundata import load_run
    res, _readers = lockstep
    text = write_report([load_run(res.bag)], tmp_path / 'rep').read_text()
    assert '## Graph health (/diagnostics)' in text
    for node in ('sim_node', 'fault_injector_node', 'observer_node', 'position_node',
                 'attitude_node', 'recorder_node'):
        assert f'| `/{node}` |' in text, node
