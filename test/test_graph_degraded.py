"""Whole-graph test: the observer process dies mid-flight (SIGKILL).

Policy under test (docs/nodes.md "Stale inputs"): position_node and
attitude_node wait at most ``optional_timeout_s`` (1 s wall) for the
disturbance estimate of the tick, then mark it stale and run without
compensation (``d_hat = None``) without waiting again. The vehicle must stay
within the bound: position error below 0.1 m and tilt below 10 deg for the rest
of the flight (in a 2.2 m/s constant wind; the uncompensated offline flight
settles at 1.2 cm).
"""
import json
import signal

import numpy as np
import pytest

from aftdo_ros.core import registry
from aftdo_ros import launcher
from aftdo_ros.bench.graph import Probe
import graph_util
from graph_util import hover_scenario, wait_sim_done, wait_sim_time

pytestmark = [pytest.mark.slow, pytest.mark.timeout(150)]

WIND = (2.0, 1.0, 0.0)   # m/s, world: constant wind the loop must reject
KILL_AT = 4.0
BOUND_M = 0.1
TILT_DEG = 10.0


def _tilt_deg(q):
    x, y = q[:, 0], q[:, 1]
    cos_tilt = 1.0 - 2.0 * (x * x + y * y)
    return np.degrees(np.arccos(np.clip(cos_tilt, -1.0, 1.0)))


def test_observer_killed_mid_flight_vehicle_stays_within_bound(tmp_path):
    sc = hover_scenario(tmp_path / 'windy_hover.yaml', 'windy_hover', 10.0, WIND)
    cfg = launcher.GraphConfig(scenario=str(sc), controller='aftdo', observer='aftdo',
                               mode='lockstep', out=str(tmp_path / 'run'),
                               domain_id=graph_util.fresh_domain(), record=False)
    probe = Probe(['sim/odom', 'observer/disturbance', 'control/motor_cmd'])
    cfg.extra_subscribers = probe.names
    graph = launcher.Graph(cfg)
    graph.start()
    try:
        wait_sim_time(probe, KILL_AT, 90.0, graph, poll_s=0.02)
        graph.kill('observer_node', signal.SIGKILL)
        t_kill = probe.latest_stamp('sim/odom')
        wait_sim_done(graph)
    finally:
        codes = graph.stop()
        probe.close()
    assert codes['observer_node'] == -signal.SIGKILL
    assert {n: c for n, c in codes.items() if n != 'observer_node'} == {
        n: 0 for n in registry.graph_nodes(registry.DEFAULT_ESTIMATOR) if n != 'observer_node'}
    recs = sorted(probe.snapshot('sim/odom'), key=lambda r: r[1])
    stamps = np.array([r[1] for r in recs])
    x = np.array([r[2] for r in recs])
    assert len(stamps) == 2500 and stamps[-1] == 2499 * 4_000_000
    after = stamps >= t_kill
    err = np.linalg.norm(x[after, :3] - [0.0, 0.0, 5.0], axis=1)
    print(f'after the observer died at {t_kill * 1e-9:.2f} s: max position error '
          f'{err.max() * 1e3:.1f} mm, final {err[-1] * 1e3:.1f} mm, max tilt '
          f'{_tilt_deg(x[after, 6:10]).max():.2f} deg')
    assert err.max() < BOUND_M
    assert _tilt_deg(x[after, 6:10]).max() < TILT_DEG
    # the estimate stopped, the controllers noticed and ran uncompensated
    assert probe.latest_stamp('observer/disturbance') <= t_kill + 4_000_000
    stats = graph.stats()
    for node in ('position_node', 'attitude_node'):
        assert stats[node]['events'].get('dhat_stale', 0) >= 1, stats[node]['events']
    # every control tick still produced a motor command
    assert stats['attitude_node']['published']['control/motor_cmd'] == 2500


def test_attitude_killed_plant_holds_then_cuts_motors(tmp_path):
    """No motor commands: the plant holds the last one for hold_s (0.5 s), then cuts."""
    sc = hover_scenario(tmp_path / 'hover.yaml', 'windy_hover', 4.0, WIND)
    cfg = launcher.GraphConfig(scenario=str(sc), controller='aftdo', mode='lockstep',
                               out=str(tmp_path / 'run'), record=False,
                               domain_id=graph_util.fresh_domain(),
                               params={'sim_node': {'input_timeout_s': 1.0,
                                                    'stop_on_loss': False}})
    probe = Probe(['sim/odom', 'sim/rotor_speed', 'control/motor_cmd'])
    cfg.extra_subscribers = probe.names
    graph = launcher.Graph(cfg)
    graph.start()
    try:
        wait_sim_time(probe, 2.0, 90.0, poll_s=0.02)
        graph.kill('attitude_node', signal.SIGKILL)
        wait_sim_done(graph)
    finally:
        codes = graph.stop()
        probe.close()
    assert codes['sim_node'] == 0 and codes['attitude_node'] == -signal.SIGKILL
    last_cmd = max(s for _r, s, _v in probe.snapshot('control/motor_cmd'))
    speeds = {s: v for _r, s, v in probe.snapshot('sim/rotor_speed')}
    assert len(speeds) == 1000
    held = [speeds[s] for s in speeds if last_cmd < s <= last_cmd + 400_000_000]
    cut = [speeds[s] for s in speeds if s >= last_cmd + 1_000_000_000]
    # held: the rotors keep spinning near hover speed; cut: they spin down (motor lag)
    assert min(np.min(v) for v in held) > 500.0
    assert max(np.max(v) for v in cut) < 0.05 * 640.0
    stats = graph.stats()['sim_node']
    assert stats['events']['input_timeout'] == 1 and stats['events']['motor_cut'] >= 1
    assert stats['ticks'] == 1000


@pytest.fixture(scope='module')
def lost_flight(tmp_path_factory):
    """``aftdo run paper_a --controller smc`` (lockstep, recorded): the flight that loses
    control, run once for the two tests below; returns (the process result, its folder)."""
    import subprocess
    import sys
    from pathlib import Path
    exe = Path(sys.executable).parent / 'aftdo'
    out = tmp_path_factory.mktemp('lost') / 'run'
    res = subprocess.run([str(exe), 'run', 'paper_a', '--controller', 'smc', '--duration',
                          '9.0', '--out', str(out), '--domain-id', str(graph_util.fresh_domain()),
                          '--json', '--timeout', '120'],
                         capture_output=True, text=True, timeout=150)
    return res, out


def test_loss_of_control_ends_the_run_like_the_offline_simulator(lost_flight):
    """Scenario A with SMC loses control offline; the lockstep graph stops at the same tick,
    every node exits 0, and the flight up to there is the offline one (the recorded
    sim/odom, every tick of it)."""
    import json
    from aftdo_ros.core.scenario import load_scenario
    from aftdo_ros.core.simulator import simulate
    sc = load_scenario('paper_a', duration=9.0)       # the default estimator, as the run
    off = simulate(sc, 'smc')
    assert off.loss_of_control['lost'] and off.stopped_early
    res, out = lost_flight
    summary = json.loads(res.stdout)
    assert summary['failed'] == [] and summary['node_errors'] == {}, res.stderr
    assert set(summary['exit_codes']) == (set(registry.graph_nodes(sc.estimator))
                                          | {launcher.RECORDER})
    assert set(summary['exit_codes'].values()) == {0}
    stats = json.loads((out / 'stats' / 'sim_node.json').read_text())
    loc = stats['loss_of_control']
    assert loc['reason'] == off.loss_of_control['reason']
    assert loc['time_s'] == pytest.approx(off.loss_of_control['time_s'], abs=1e-9)
    odom = sorted((m.header.stamp.sec * 10**9 + m.header.stamp.nanosec, m.pose.pose.position.z)
                  for topic, _s, _t, m in graph_util.iter_mcap(out / 'bag', ['/sim/odom'])
                  if topic == '/sim/odom')
    np.testing.assert_array_equal([t for t, _z in odom], np.arange(len(odom)) * 4_000_000)
    z = np.array([z for _t, z in odom])
    assert z.shape == off.t.shape
    assert float(np.sqrt(np.mean((z - off.state[:, 2]) ** 2))) < 1e-3


def test_aftdo_run_reports_the_loss_of_control_and_the_bag_carries_it(lost_flight):
    """`aftdo run` of a flight that loses control: exit 3, the reason in summary and JSON,
    the bag's sim/loss_of_control event, and the analysis of the bag agrees."""
    from aftdo_ros.analysis.rundata import load_run
    from aftdo_ros.commands.status import EXIT_LOST_CONTROL
    from aftdo_ros.core.metrics import compute_metrics
    res, out = lost_flight
    assert res.returncode == EXIT_LOST_CONTROL, res.stderr
    summary = json.loads(res.stdout)
    assert summary['outcome'] == 'lost control' and summary['ok'] is False
    assert summary['lost_control'].startswith('lost control at t = ')
    loss = summary['loss_of_control']
    assert loss['reason'] in summary['lost_control']
    run = load_run(out / 'bag')
    assert run.info['_loss_of_control_event'] == loss
    m = compute_metrics(run)
    assert m['loss_of_control'] and m['loss_of_control_reason'] == loss['reason']
    assert m['loss_of_control_time_s'] == pytest.approx(loss['time_s'], abs=1e-9)


@pytest.mark.parametrize('respawn', [False, True], ids=['no_respawn', 'respawn'])
def test_dead_position_node_does_not_end_the_lockstep_flight(tmp_path, respawn):
    """position_node SIGKILLed at 3 s: the launcher keeps the graph going and reports the
    death (respawns it when asked); attitude_node times out on the setpoints once, not on
    every position tick, and holds the last ones; the hover stays within 0.2 m."""
    # with respawn the flight is longer: the new process needs seconds (start, JIT) to
    # join, while the lockstep flight goes on at full speed without waiting for it
    duration = 16.0 if respawn else 8.0
    n_ticks = int(duration * 250)
    sc = hover_scenario(tmp_path / 'hover.yaml', 'calm_hover', duration)
    cfg = launcher.GraphConfig(scenario=str(sc), controller='aftdo', mode='lockstep',
                               out=str(tmp_path / 'run'), record=False, respawn=respawn,
                               domain_id=graph_util.fresh_domain(),
                               params={'attitude_node': {'input_timeout_s': 1.0}})
    probe = Probe(['sim/odom'])
    cfg.extra_subscribers = probe.names
    graph = launcher.Graph(cfg)
    graph.start()
    try:
        wait_sim_time(probe, 3.0, 90.0, graph, poll_s=0.02)
        graph.kill('position_node', signal.SIGKILL)
        assert graph.wait(timeout=120.0)       # not ended by the death
    finally:
        graph.stop()
        probe.close()
    assert [d['node'] for d in graph.deaths] == ['position_node']
    assert graph.deaths[0]['exit_code'] == -signal.SIGKILL
    assert 'position_node' in graph.failed
    stats = graph.stats()
    assert stats['sim_node']['ticks'] == n_ticks
    ev = stats['attitude_node']['events']
    print(f'respawn={respawn}: attitude_node events {ev}, respawns {graph.respawns}')
    assert ev.get('stale_control_attitude_setpoint') == 1, ev
    assert ev.get('stale_control_thrust_setpoint') == 1, ev
    # one timeout on the setpoints in all, also when the kill fell between the two
    # setpoint publishes of a tick (then only the thrust setpoint timed out)
    timeouts = {k: n for k, n in ev.items() if k.startswith('timeout_') and 'setpoint' in k}
    assert sum(timeouts.values()) == 1, ev
    if respawn:
        assert graph.respawns == {'position_node': 1}
        again = json.loads((tmp_path / 'run' / 'stats' / 'position_node.respawn1.json')
                           .read_text())
        print(f'  respawned position_node published {again["published"]}')
        assert again['published']['control/attitude_setpoint'] > 0
        log = (tmp_path / 'run' / 'logs' / 'attitude_node.log').read_text()
        assert 'back: waiting for it again' in log
    recs = sorted(probe.snapshot('sim/odom'), key=lambda r: r[1])
    x = np.array([r[2] for r in recs])
    err = np.linalg.norm(x[:, :3] - [0.0, 0.0, 5.0], axis=1)
    print(f'  max position error {err.max() * 1e3:.1f} mm over {len(x)} ticks')
    assert len(x) == n_ticks
    assert err.max() < 0.2
