"""Whole-graph lockstep tests: real node processes on the private domain of conftest.py.

Scenario B (paper_b) shortened to 9.0 s so it crosses the fault time (8.5 s):
the lockstep graph against the offline simulator of the same scenario and
seed, two lockstep runs against each other, message counts of every topic.
The composed graph (the five nodes in one process, ``compose=True``) against
the separate processes of the same scenario: the same messages bit for bit,
the same nodes seen from outside, the same counts in the bag.
"""
import threading
import time

import numpy as np
import pytest

from aftdo_ros.core import registry
from aftdo_ros import launcher, topics

import graph_util

DURATION = 9.0
N_TICKS = 2250      # 9.0 s * 250 Hz
PROBED = ['sim/odom', 'control/motor_cmd', 'sim/rotor_speed', 'control/thrust_setpoint']

pytestmark = [pytest.mark.slow, pytest.mark.timeout(180)]


def _run(tmp_path_factory, name, record, compose=False):
    out = tmp_path_factory.mktemp(name) / 'run'
    cfg = launcher.GraphConfig(scenario='paper_b', controller='aftdo', mode='lockstep',
                               out=str(out), duration=DURATION,
                               domain_id=graph_util.fresh_domain(), record=record,
                               compose=compose)
    return graph_util.run_probed(cfg, PROBED, timeout=150.0)


def _graph_seen(names: dict, stop: threading.Event) -> None:
    """Fill ``names`` with the nodes and the publishers of sim/odom seen by an outside node."""
    import rclpy
    from rclpy.node import Node
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = Node('aftdo_graph_watch', context=ctx)
    try:
        while not stop.is_set():
            seen = {n for n, _ns in node.get_node_names_and_namespaces()}
            names['nodes'] = names.get('nodes', set()) | seen
            pubs = {i.node_name for i in node.get_publishers_info_by_topic('/sim/odom')}
            names['sim_odom_publishers'] = names.get('sim_odom_publishers', set()) | pubs
            time.sleep(0.2)
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)


@pytest.fixture(scope='module')
def run_a(tmp_path_factory):
    return _run(tmp_path_factory, 'lockstep_a', record=True)


@pytest.fixture(scope='module')
def run_composed(tmp_path_factory):
    names, stop = {}, threading.Event()
    watch = threading.Thread(target=_graph_seen, args=(names, stop), daemon=True)
    dom = graph_util.fresh_domain()
    watch.start()
    try:
        out = tmp_path_factory.mktemp('lockstep_composed') / 'run'
        cfg = launcher.GraphConfig(scenario='paper_b', controller='aftdo', mode='lockstep',
                                   out=str(out), duration=DURATION, domain_id=dom, record=True,
                                   compose=True)
        res, data = graph_util.run_probed(cfg, PROBED, timeout=150.0)
    finally:
        stop.set()
        watch.join(timeout=10.0)
    return res, data, names


@pytest.fixture(scope='module')
def offline():
    from aftdo_ros.core.scenario import load_scenario
    from aftdo_ros.core.simulator import simulate
    return simulate(load_scenario('paper_b', duration=DURATION), 'aftdo')


def test_run_succeeds_every_node_exits_zero(run_a):
    res, _data = run_a
    assert res.ok, (res.codes, res.failed)
    # estimator none (the default): no estimator_node
    assert set(res.codes) == set(registry.graph_nodes('none')) | {launcher.RECORDER}
    assert 'estimator_node' not in res.codes
    assert all(c == 0 for c in res.codes.values())
    sim = res.stats['sim_node']
    assert sim['ticks'] == N_TICKS and sim['events'] == {}


def test_lockstep_altitude_matches_offline(run_a, offline):
    _res, data = run_a
    stamps, odom = data['sim/odom']
    assert len(stamps) == N_TICKS
    np.testing.assert_array_equal(stamps, np.arange(N_TICKS) * 4_000_000)
    z_graph = odom[:, 2]
    z_off = offline.state[:, 2]
    assert z_off.shape == (N_TICKS,)
    rms = float(np.sqrt(np.mean((z_graph - z_off) ** 2)))
    err = np.abs(z_graph - z_off).max()
    print(f'lockstep vs offline altitude: RMS {rms:.3e} m, max {err:.3e} m')
    assert rms < 1e-3
    # the trace is not trivially flat: the fault at 8.5 s moves the vehicle
    assert np.ptp(z_off[2125:]) > 1e-4
    cmd_stamps, cmd = data['control/motor_cmd']
    assert len(cmd_stamps) == N_TICKS
    np.testing.assert_allclose(cmd, offline.motor_cmd, rtol=0, atol=1e-3)


def test_two_lockstep_runs_identical_controller_outputs(run_a, run_composed):
    """Two lockstep runs (run_a and the composed run, two graphs one after the other)
    give the same controller outputs bit for bit."""
    da, (rb, db) = run_a[1], run_composed[:2]
    assert rb.ok, (rb.codes, rb.failed)
    for topic in ('control/motor_cmd', 'control/thrust_setpoint'):
        np.testing.assert_array_equal(da[topic][0], db[topic][0])
        np.testing.assert_array_equal(da[topic][1], db[topic][1])


def test_publish_counts_match_nominal_rates_and_recorder(run_a):
    _check_counts(run_a[0])


def _check_counts(res):
    pub = {}
    for st in res.stats.values():
        for name, n in st.get('published', {}).items():
            pub[name] = pub.get(name, 0) + n
    for t in topics.TOPICS:
        # a topic with several publishers (/tf: sim_node and fault_injector_node) gets
        # one message per tick from each
        n_pub = len(t.source.split(','))
        if t.source == 'estimator_node':
            assert t.name not in pub, t.name     # estimator none: not in the graph
        elif t.rate == topics.RATE_CONTROL:
            assert pub[t.name] == N_TICKS * n_pub, t.name
        elif t.rate == topics.RATE_POSITION:
            assert pub[t.name] == N_TICKS // 5 * n_pub, t.name
    assert pub['run/info'] == 1
    # stamp-based rate of each stream = nominal (lockstep: exact)
    rates = res.stats['sim_node']['stamp_rates_hz']
    assert rates['sim/odom'] == pytest.approx(250.0, rel=1e-9)
    assert res.stats['position_node']['stamp_rates_hz']['control/reference'] == pytest.approx(
        50.0, rel=1e-9)
    # the recorder got every message the nodes published
    from mcap.reader import make_reader
    counts = {}
    for f in sorted(res.bag.glob('*.mcap')):
        with open(f, 'rb') as fh:
            summary = make_reader(fh).get_summary()
        chans = {cid: ch.topic for cid, ch in summary.channels.items()}
        for cid, n in summary.statistics.channel_message_counts.items():
            counts[chans[cid]] = counts.get(chans[cid], 0) + n
    for t in topics.TOPICS:
        if (t.rate in (topics.RATE_CONTROL, topics.RATE_POSITION) and t.name != '/clock'
                and t.source != 'estimator_node'):
            bag_name = t.name if t.name.startswith('/') else '/' + t.name
            assert counts.get(bag_name, 0) == pub[t.name], t.name
    assert counts['/run/info'] == 1
    assert counts['/fault/active'] == pub['fault/active']


@pytest.fixture(scope='module')
def run_shared(tmp_path_factory):
    out = tmp_path_factory.mktemp('lockstep_shared') / 'run'
    cfg = launcher.GraphConfig(scenario='paper_b', controller='aftdo', mode='lockstep',
                               out=str(out), duration=DURATION, estimator='shared',
                               domain_id=graph_util.fresh_domain(), record=True)
    return graph_util.run_probed(cfg, PROBED + ['estimator/odom', 'estimator/gyro_bias'],
                                 timeout=150.0)


def test_lockstep_shared_estimator_matches_offline(run_shared):
    """``--estimator shared``: the graph's estimate and commands are the offline run's.

    The odometry message carries the body-frame velocity, so the estimate reaches the
    consumers through the few-ulp round trip ``R (R^T v)`` (messages.py), as the
    measurement does with ``none``: equal to the offline run to a tolerance, not bits.
    """
    from aftdo_ros.core.estimation import StateEstimator
    from aftdo_ros.core.scenario import load_scenario
    from aftdo_ros.core.simulator import simulate
    res, data = run_shared
    assert res.ok, (res.codes, res.failed)
    assert set(res.codes) == set(registry.graph_nodes('shared')) | {launcher.RECORDER}
    assert all(c == 0 for c in res.codes.values())
    sc = load_scenario('paper_b', duration=DURATION, estimator='shared')
    off = simulate(sc, 'aftdo')
    assert off.info['estimator'] == 'shared'
    cmd_stamps, cmd = data['control/motor_cmd']
    assert len(cmd_stamps) == N_TICKS
    np.testing.assert_allclose(cmd, off.motor_cmd, rtol=0, atol=1e-3)
    _s, odom = data['sim/odom']
    np.testing.assert_allclose(odom[:, 2], off.state[:, 2], rtol=0, atol=1e-5)
    # the published estimate is the filter of the offline run's measurements
    est = StateEstimator(sc.nominal_params, sc.control_dt, noise=sc.noise)
    prev = np.full(4, float(sc.params.hover_speed))
    ref = []
    for k in range(off.n):
        est.step(off.y[k], prev, float(off.t[k]))
        ref.append(est.measurement())
        prev = off.motor_cmd[k]
    e_stamps, e = data['estimator/odom']
    assert len(e_stamps) == N_TICKS
    np.testing.assert_allclose(e, np.array(ref), rtol=0, atol=1e-6)
    _b, bias = data['estimator/gyro_bias']
    assert len(bias) == N_TICKS and np.all(np.isfinite(bias))
    # the run names its estimator (run/info in the bag)
    infos = [msg for topic, _schema, _t, msg in graph_util.iter_mcap(res.bag)
             if topic == '/run/info']
    import json
    assert json.loads(infos[0].data)['estimator'] == 'shared'


def test_composed_run_one_process_same_nodes_every_node_exits_zero(run_composed):
    res, _data, seen = run_composed
    assert res.ok, (res.codes, res.failed)
    assert res.codes == {launcher.CONTAINER: 0, launcher.RECORDER: 0}
    running = registry.graph_nodes('none')      # estimator none: no estimator_node
    assert 'estimator_node' not in running and len(running) == 5
    for name in running:
        st = res.stats[name]
        assert st['node'] == name and st['exit_code'] == 0 and st['closed'], name
    sim = res.stats['sim_node']
    assert sim['ticks'] == N_TICKS and sim['events'] == {}
    # an outside node sees the five nodes under their names, sim/odom from sim_node
    assert set(running) <= seen['nodes'], seen
    assert 'sim_node' in seen['sim_odom_publishers'], seen


def test_composed_equals_separate_bit_for_bit(run_a, run_composed):
    da, dc = run_a[1], run_composed[1]
    for topic in PROBED:
        assert len(dc[topic][0]) == (N_TICKS if topic != 'control/thrust_setpoint'
                                     else N_TICKS // 5), topic
        np.testing.assert_array_equal(da[topic][0], dc[topic][0], err_msg=topic)
        np.testing.assert_array_equal(da[topic][1], dc[topic][1], err_msg=topic)


def test_composed_lockstep_matches_offline(run_composed, offline):
    _res, data, _seen = run_composed
    stamps, odom = data['sim/odom']
    np.testing.assert_array_equal(stamps, np.arange(N_TICKS) * 4_000_000)
    rms = float(np.sqrt(np.mean((odom[:, 2] - offline.state[:, 2]) ** 2)))
    print(f'composed lockstep vs offline altitude: RMS {rms:.3e} m')
    assert rms < 1e-3
    np.testing.assert_allclose(data['control/motor_cmd'][1], offline.motor_cmd, rtol=0,
                               atol=1e-3)


def test_composed_publish_counts_match_nominal_rates_and_recorder(run_composed):
    _check_counts(run_composed[0])
