"""Whole-graph lockstep tests: real node processes on the private domain of conftest.py.

Scenario B (paper_b) shortened to 9.0 s so it crosses the fault time (8.5 s):
the lockstep graph against the offline simulator of the same scenario and
seed, two lockstep runs against each other, message counts of every topic.
The composed graph (the five nodes in one process, ``compose=True``) against
the separate processes of the same scenario: the same messages bit for bit,
the same nodes seen from outside, the same counts in the bag. These runs pass
``--estimator none`` (the raw path, the ablation).

The shared estimator (``--estimator shared``, the default; six nodes): paper_b
to 9.0 s and scenario A with its motor loss moved to 2 s, each in separate
processes and composed, every recorded array (the bag) equal to ``aftdo sim`` bit for bit
(estimate and gyro bias, d_hat, setpoints, commands, state; odometry as its
subscribers decode it, the round trip the offline loops model,
``core.stages.odometry_wire``).
"""
import json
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
                               out=str(out), duration=DURATION, estimator='none',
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
                                   out=str(out), duration=DURATION, estimator='none',
                                   domain_id=dom, record=True, compose=True)
        res, data = graph_util.run_probed(cfg, PROBED, timeout=150.0)
    finally:
        stop.set()
        watch.join(timeout=10.0)
    return res, data, names


@pytest.fixture(scope='module')
def offline():
    from aftdo_ros.core.scenario import load_scenario
    from aftdo_ros.core.simulator import simulate
    return simulate(load_scenario('paper_b', duration=DURATION, estimator='none'), 'aftdo')


def test_run_succeeds_every_node_exits_zero(run_a):
    res, _data = run_a
    assert res.ok, (res.codes, res.failed)
    # estimator none (the ablation): no estimator_node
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


def test_lockstep_none_equals_offline_bit_for_bit(run_a, offline):
    """``--estimator none``: every probed array is the offline run's, bit for bit."""
    _assert_waited_for_every_input(run_a[0])
    _assert_equals_offline(run_a[1], offline, PROBED)


#: the topics of the shared-estimator runs compared with ``aftdo sim`` bit for bit, as
#: recorded in the bag (the recorder is a reliable subscriber the run waits for; a live
#: probe in the test process fell behind the graph on a machine at load 40)
RECORDED_SHARED = ['sim/odom', 'sim/rotor_speed', 'sensors/odom', 'estimator/odom',
                   'estimator/gyro_bias', 'observer/disturbance', 'control/attitude_setpoint',
                   'control/thrust_setpoint', 'control/motor_cmd', 'sim/motor_cmd']


def _bag_arrays(bag, names) -> dict:
    """``{topic: (stamps ns, values)}`` of the bag's messages on ``names`` (relative),
    converted as the probe converts them (``aftdo_ros.messages``), sorted by stamp."""
    from mcap_ros2.reader import read_ros2_messages
    from aftdo_ros import messages as m
    conv = {'nav_msgs/msg/Odometry': m.state_from_odometry,
            'sensor_msgs/msg/JointState': m.speeds_from_joint_state,
            'geometry_msgs/msg/AccelStamped': m.disturbance_from_accel,
            'geometry_msgs/msg/Vector3Stamped': m.vector_from_msg,
            'geometry_msgs/msg/QuaternionStamped': m.quaternion_from_msg}
    want = {'/' + n: conv[topics.get(n).type_name] for n in names}
    got = {t: [] for t in want}
    for f in sorted(bag.glob('*.mcap')):
        for rec in read_ros2_messages(str(f), topics=list(want)):
            t = rec.channel.topic
            got[t].append((m.from_time(rec.ros_msg.header.stamp), want[t](rec.ros_msg)))
    out = {}
    for t, recs in got.items():
        recs.sort(key=lambda r: r[0])
        out[t[1:]] = (np.array([r[0] for r in recs]), np.array([r[1] for r in recs]))
    return out


def _wired(states: np.ndarray) -> np.ndarray:
    """The 13-states of ``states`` as a subscriber decodes them from their odometry."""
    from aftdo_ros import messages as m
    return np.array([m.state_from_odometry(m.odometry(x, 0)) for x in states[:, :13]])


def _estimates(off, sc) -> tuple:
    """The shared estimator replayed on the offline run's wired measurements and commands:
    the estimates (N, 13) and gyro biases (N, 3) estimator_node must have published."""
    from aftdo_ros.core.estimation import StateEstimator
    est = StateEstimator(sc.nominal_params, sc.control_dt, noise=sc.noise)
    prev = np.full(4, float(sc.params.hover_speed))
    y = _wired(off.y)
    out, bias = [], []
    for k in range(off.n):
        est.step(y[k], prev, float(off.t[k]))
        out.append(est.measurement())
        bias.append(est.gyro_bias)
        prev = off.motor_cmd[k]
    return np.array(out), np.array(bias)


def _assert_waited_for_every_input(res) -> None:
    """No node of the run went on after a wall-clock wait ran out (a starved node: the
    failure then names it, not the first array that differs from ``aftdo sim``)."""
    late = graph_util.lockstep_fallbacks(res.stats)
    assert not late, f'lockstep wall-clock fallbacks (a node starved of CPU): {late}'


def _assert_equals_offline(data: dict, off, probed, sc=None) -> None:
    """Every given topic's stamps and values equal the offline run's, bit for bit
    (odometry as its subscribers decode it; position-rate topics on the position ticks)."""
    n = off.n
    pt = np.flatnonzero(off.position_tick)
    tick_ns = np.arange(n) * 4_000_000
    expect = {'sim/odom': _wired(off.state), 'sim/rotor_speed': off.state[:, 13:17],
              'sensors/odom': _wired(off.y), 'observer/disturbance': off.d_hat,
              'control/attitude_setpoint': off.q_d[pt], 'control/thrust_setpoint': (
                  off.thrust_sp[pt][:, None] * np.array([0.0, 0.0, 1.0])),
              'control/motor_cmd': off.motor_cmd, 'sim/motor_cmd': off.motor_applied}
    if sc is not None:
        est, bias = _estimates(off, sc)
        expect['estimator/odom'] = _wired(est)
        expect['estimator/gyro_bias'] = bias
    for topic in probed:
        stamps, values = data[topic]
        rate_ticks = pt if topic in ('control/attitude_setpoint',
                                     'control/thrust_setpoint') else np.arange(n)
        np.testing.assert_array_equal(stamps, tick_ns[rate_ticks], err_msg=topic)
        np.testing.assert_array_equal(values, expect[topic], err_msg=topic)


def _shared_run(tmp_path_factory, name, scenario, duration, compose):
    out = tmp_path_factory.mktemp(name) / 'run'
    cfg = launcher.GraphConfig(scenario=str(scenario), controller='aftdo', mode='lockstep',
                               out=str(out), duration=duration, estimator='shared',
                               domain_id=graph_util.fresh_domain(), record=True,
                               compose=compose)
    res = launcher.run_graph(cfg, timeout=300.0)
    return res, _bag_arrays(res.bag, RECORDED_SHARED) if res.bag else {}


@pytest.fixture(scope='module')
def run_shared(tmp_path_factory):
    return _shared_run(tmp_path_factory, 'lockstep_shared', 'paper_b', DURATION, False)


@pytest.fixture(scope='module')
def run_shared_composed(tmp_path_factory):
    return _shared_run(tmp_path_factory, 'lockstep_shared_composed', 'paper_b', DURATION,
                       True)


@pytest.fixture(scope='module')
def offline_shared():
    from aftdo_ros.core.scenario import load_scenario
    from aftdo_ros.core.simulator import simulate
    sc = load_scenario('paper_b', duration=DURATION, estimator='shared')
    return simulate(sc, 'aftdo'), sc


#: Scenario A with its faults (motor 1 lost, roll-gyro bias) at 2 s instead of 8.5 s,
#: flown to 3 s: isolation, switch and about 1 s in the reduced-attitude mode
LOSS_T, LOSS_DURATION = 2.0, 3.0


@pytest.fixture(scope='module')
def loss_scenario(tmp_path_factory):
    import yaml
    from aftdo_ros.core import paths
    data, _path = paths.load_yaml('scenarios', 'paper_a')
    data['name'], data['duration'] = 'paper_a_early', LOSS_DURATION
    for f in data['faults']:
        f['start'] = LOSS_T
    path = tmp_path_factory.mktemp('loss_scenario') / 'paper_a_early.yaml'
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.fixture(scope='module')
def offline_loss(loss_scenario):
    from aftdo_ros.core.scenario import load_scenario
    from aftdo_ros.core.simulator import simulate
    sc = load_scenario(str(loss_scenario), estimator='shared')
    return simulate(sc, 'aftdo'), sc


@pytest.fixture(scope='module')
def run_loss(tmp_path_factory, loss_scenario):
    return _shared_run(tmp_path_factory, 'lockstep_loss', loss_scenario, LOSS_DURATION, False)


@pytest.fixture(scope='module')
def run_loss_composed(tmp_path_factory, loss_scenario):
    return _shared_run(tmp_path_factory, 'lockstep_loss_composed', loss_scenario,
                       LOSS_DURATION, True)


def _check_shared(run, off, sc, composed: bool) -> None:
    res, data = run
    assert res.ok, (res.codes, res.failed)
    if composed:
        assert res.codes == {launcher.CONTAINER: 0, launcher.RECORDER: 0}
        assert all(res.stats[n]['exit_code'] == 0 for n in registry.graph_nodes('shared'))
    else:
        assert set(res.codes) == set(registry.graph_nodes('shared')) | {launcher.RECORDER}
        # every node exited 0, or wrote all its output (its final stats) and then hung in
        # its DDS teardown (the launcher's verdict, run_graph: ok; seen on a machine
        # loaded by several graph runs, load average 40 on 2 cores)
        hung = {n: c for n, c in res.codes.items() if c != 0}
        if hung:
            print(f'teardown hung (all output written): {hung}')
        assert all(res.stats.get(n, {}).get('closed') for n in hung), hung
    assert off.info['estimator'] == 'shared' and off.n == round(sc.duration / sc.control_dt)
    _assert_waited_for_every_input(res)
    _assert_equals_offline(data, off, RECORDED_SHARED, sc)
    # the run names its estimator (run/info in the bag), the bag holds every estimate
    # and the mode switches of the offline run
    bag = {'/run/info': [], '/estimator/odom': [], '/control/mode': []}
    for topic, _schema, _t, msg in graph_util.iter_mcap(res.bag, list(bag)):
        if topic in bag:
            bag[topic].append(msg)
    assert json.loads(bag['/run/info'][0].data)['estimator'] == 'shared'
    assert len(bag['/estimator/odom']) == off.n
    assert [json.loads(msg.data) for msg in bag['/control/mode']] == off.mode_events


@pytest.mark.timeout(600)      # a graph run, the offline run and the bag read
@pytest.mark.parametrize('composed', [False, True], ids=['separate', 'composed'])
def test_lockstep_shared_estimator_equals_offline_bit_for_bit(request, composed):
    """``--estimator shared``, paper_b across its fault: the graph's every recorded array
    (estimate, gyro bias, d_hat, setpoints, commands, state) is ``aftdo sim``'s, bit for
    bit, in separate processes and composed."""
    run = request.getfixturevalue('run_shared_composed' if composed else 'run_shared')
    off, sc = request.getfixturevalue('offline_shared')
    assert np.ptp(off.state[2125:, 2]) > 1e-4     # the fault at 8.5 s moves the vehicle
    _check_shared(run, off, sc, composed)


@pytest.mark.timeout(600)
@pytest.mark.parametrize('composed', [False, True], ids=['separate', 'composed'])
def test_lockstep_shared_motor_loss_equals_offline_bit_for_bit(request, composed):
    """``--estimator shared`` through a complete motor loss: isolation, the switch to the
    reduced-attitude mode at the same tick and every recorded array bit for bit."""
    run = request.getfixturevalue('run_loss_composed' if composed else 'run_loss')
    off, sc = request.getfixturevalue('offline_loss')
    assert off.mode_events and LOSS_T < off.mode_events[0]['t'] < LOSS_DURATION - 0.5
    _check_shared(run, off, sc, composed)
    _res, data = run
    k = int(round(off.mode_events[0]['t'] / sc.control_dt))
    cmd = data['control/motor_cmd'][1]
    assert cmd[k + 1:, 0].max() == 0.0 and cmd[k - 5, 0] > 0.0   # motor 1 off from the switch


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
