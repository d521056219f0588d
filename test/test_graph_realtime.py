"""Whole-graph tests: runtime faults, bad inputs, NaN rejection, SIGTERM; realtime rates.

A lockstep run of the five node processes (no recorder) on a calm hover
scenario; a probe node in this process watches the topics and publishes
commands; ``aftdo fault`` runs as a subprocess against the live graph. Lockstep
makes the closed loop immune to the load of the shared 2-core machine (in
realtime the control quality depends on it). Then a short realtime run for
the achieved rates, with separate processes and composed (the five nodes in
one process, their timers on one executor).
"""
import json
import math
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from aftdo_ros.core import registry
from aftdo_ros import diagnostics, launcher
from aftdo_ros import messages as m
from aftdo_ros.bench.graph import Probe
import graph_util
from graph_util import hover_scenario, wait_sim_time

pytestmark = [pytest.mark.slow, pytest.mark.timeout(150)]

BAD_COMMANDS = [
    'this is not json',
    '[1, 2, 3]',
    '{"op": "add", "fault": {"kind": "warp_drive", "motor": 1, "efficiency": 0.5}}',
    '{"op": "add", "fault": {"kind": "loe", "motor": 5, "efficiency": 0.5}}',
    '{"op": "add", "fault": {"kind": "loe", "motor": 0, "efficiency": 0.5}}',
    '{"op": "add", "fault": {"kind": "loe", "motor": 1, "efficiency": 1.5}}',
    '{"op": "add", "fault": {"kind": "loe", "motor": 1, "efficiency": -0.1}}',
    '{"op": "add", "fault": {"kind": "loe", "motor": 1, "efficiency": NaN}}',
    '{"op": "add", "fault": {"kind": "loe", "motor": 1, "efficiency": Infinity}}',
    '{"op": "add", "fault": {"kind": "sensor_bias", "channel": "z", "value": NaN}}',
    '{"op": "add", "fault": {"kind": "loe", "motor": 1, "efficiency": 0.5}, "at": -Infinity}',
    '{"op": "explode"}',
    '{"op": "clear", "id": "no_such_fault"}',
]


def _aftdo(*argv, timeout=30):
    exe = Path(sys.executable).parent / 'aftdo'
    return subprocess.run([str(exe), *argv], capture_output=True, text=True, timeout=timeout,
                          env=dict(os.environ))


def _ratio(probe, motor, since_ns, until_ns=None):
    """Mean actual/nominal rotor speed of ``motor`` (0-based) over ticks stamped in
    [since_ns, until_ns) (no upper bound when ``until_ns`` is None)."""
    end = math.inf if until_ns is None else until_ns
    cmd = {s: v for _r, s, v in probe.snapshot('control/motor_cmd') if since_ns <= s < end}
    act = [(v[motor], cmd[s][motor]) for _r, s, v in probe.snapshot('sim/rotor_speed')
           if s in cmd]
    assert len(act) > 50
    a = np.array(act)
    return float(np.mean(a[:, 0] / a[:, 1]))


def _status_for(probe, text, timeout=10.0):
    rec = probe.wait_for('fault/status', lambda v: isinstance(v, dict)
                         and v.get('request') == text, timeout)
    assert rec is not None, f'no fault/status reply to {text!r}'
    return rec[2]


def test_faults_bad_inputs_and_sigterm(tmp_path):
    sc = hover_scenario(tmp_path / 'calm_hover.yaml', 'calm_hover', 60.0)
    # estimator none: the controllers and the observer read sensors/odom, so the bad
    # measurement below reaches each of them (the raw path)
    cfg = launcher.GraphConfig(scenario=str(sc), controller='aftdo', mode='lockstep',
                               out=str(tmp_path / 'run'), estimator='none',
                               domain_id=graph_util.fresh_domain(), record=False)
    probe = Probe(['sim/odom', 'sim/rotor_speed', 'control/motor_cmd', 'fault/status',
                   'fault/active'])
    cfg.extra_subscribers = probe.names
    graph = launcher.Graph(cfg)
    graph.start()
    try:
        probe.publish_prepare('fault/command')
        probe.publish_prepare('control/motor_cmd')
        probe.publish_prepare('sensors/odom')
        wait_sim_time(probe, 3.0)
        assert not graph.early_exits()
        assert probe.wait_subscribers('fault/command', 1)
        active0 = probe.wait_for('fault/active', lambda v: True, 5.0)
        assert active0 is not None and active0[2]['faults'] == []
        n_active = probe.count('fault/active')
        t_ns = probe.latest_stamp('sim/odom')
        assert abs(_ratio(probe, 0, t_ns - 500_000_000) - 1.0) < 0.02

        # --- every bad command is refused, the state is kept
        from std_msgs.msg import String
        for text in BAD_COMMANDS:
            probe.publish('fault/command', String(data=text))
            status = _status_for(probe, text)
            assert status['ok'] is False, (text, status)
            assert status['message']
        time.sleep(0.3)
        assert probe.count('fault/active') == n_active
        # --- NaN / inf in control messages: rejected by every consumer
        bad_cmd = m.joint_state([400.0, float('nan'), 400.0, 400.0], t_ns)
        inf_odom = m.odometry(np.r_[np.zeros(6), 0, 0, 0, 1, math.inf, 0, 0], t_ns)
        for _ in range(3):
            probe.publish('control/motor_cmd', bad_cmd)
            probe.publish('sensors/odom', inf_odom)
        t_ns = wait_sim_time(probe, t_ns * 1e-9 + 1.0)
        z = [v[2] for _r, s, v in probe.snapshot('sim/odom') if s > t_ns - 500_000_000]
        assert abs(np.mean(z) - 5.0) < 0.05
        assert abs(_ratio(probe, 1, t_ns - 500_000_000) - 1.0) < 0.02

        # --- a motor fault through the CLI changes the plant's rotor speed
        # (0.8 speed = 64 % thrust on motor 1: the controller holds the hover, offline
        # max position error 0.3 mm; 0.5 would flip the vehicle)
        res = _aftdo('fault', 'motor', '--index', '1', '--efficiency', '0.8', '--id', 't1')
        assert res.returncode == 0, res.stderr
        reply = json.loads(res.stdout)
        assert reply['ok'] is True and reply['id'] == 't1'
        rec = probe.wait_for('fault/active', lambda v: len(v['faults']) == 1, 5.0, n_active)
        assert rec is not None
        t_ns = wait_sim_time(probe, rec[2]['t'] + 1.5)
        assert abs(_ratio(probe, 0, t_ns - 500_000_000) - 0.8) < 0.02
        assert abs(_ratio(probe, 1, t_ns - 500_000_000) - 1.0) < 0.02

        # --- clear removes it
        res = _aftdo('fault', 'clear', '--id', 't1')
        assert res.returncode == 0, res.stderr
        n_active = probe.count('fault/active')
        t_ns = wait_sim_time(probe, json.loads(res.stdout)['t'] + 1.5)
        assert abs(_ratio(probe, 0, t_ns - 500_000_000) - 1.0) < 0.02

        # --- a command the CLI refuses before sending it (motor 7): exit 2, named problem
        res = _aftdo('fault', 'motor', '--index', '7', '--efficiency', '0.5')
        assert res.returncode == 2 and 'motor' in res.stderr and not res.stdout
        # --- a command the injector refuses (unknown id): exit 1, nothing changes
        t_sent = probe.latest_stamp('sim/odom') * 1e-9
        res = _aftdo('fault', 'clear', '--id', 'nope')
        assert res.returncode == 1 and json.loads(res.stdout)['ok'] is False
        # --- a fault effective at a given time: due well after a CLI call lands (the
        # lockstep graph runs faster than real time: a CLI call took 6.5 s of sim time on
        # a loaded CI machine, and 5.6 s on an idle one where the previous call took less
        # than 1.7 s), so lead = 4 x the last call's sim-time latency, at least 15 s
        t_reply = json.loads(res.stdout)['t']
        lead = max(15.0, 4.0 * (t_reply - t_sent) + 2.0)
        t_at = round(t_reply + lead, 3)
        assert t_at + 2.0 < 60.0, f'CLI latency {t_reply - t_sent:.1f} s of sim time'
        res = _aftdo('fault', 'motor', '--index', '2', '--efficiency', '0.9', '--at', str(t_at))
        assert res.returncode == 0, res.stderr
        assert json.loads(res.stdout)['t'] < t_at - 0.6   # accepted before it is due
        wait_sim_time(probe, t_at - 0.1)
        # the window ends at t_at: the lockstep graph may already have flown past it
        # by the time the snapshot is taken, and the fault is due from t_at on
        assert abs(_ratio(probe, 1, int((t_at - 0.6) * 1e9), int(t_at * 1e9)) - 1.0) < 0.02
        t_ns = wait_sim_time(probe, t_at + 1.5)
        assert abs(_ratio(probe, 1, t_ns - 500_000_000) - 0.9) < 0.02
        rec = probe.wait_for('fault/active', lambda v: len(v['faults']) == 1, 1.0, n_active)
        assert rec is not None and t_at <= rec[2]['t'] < t_at + 0.01
        assert not graph.early_exits()
    finally:
        # --- SIGTERM stops every node with exit code 0
        for p in graph.procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        codes = {n: p.wait(timeout=20) for n, p in graph.procs.items()}
        probe.close()
        for log in graph._logs.values():
            log.close()
    assert codes == {n: 0 for n in registry.graph_nodes('none')}
    stats = graph.stats()
    assert set(stats) == set(registry.graph_nodes('none'))
    for node in ('sim_node', 'fault_injector_node', 'observer_node'):
        assert stats[node]['rejected'].get('control/motor_cmd', 0) >= 1, node
    for node in ('observer_node', 'position_node', 'attitude_node'):
        assert stats[node]['rejected'].get('sensors/odom', 0) >= 1, node
    assert stats['fault_injector_node']['rejected']['fault/command'] == len(BAD_COMMANDS) + 1
    for node in registry.graph_nodes('none'):
        log = (tmp_path / 'run' / 'logs' / f'{node}.log').read_text()
        assert 'Traceback' not in log, log


@pytest.mark.realtime
@pytest.mark.parametrize('compose', [False, True], ids=['separate', 'composed'])
def test_realtime_rates_and_clean_stop(tmp_path, compose):
    # a 2.2 m/s constant wind, so the closed loop has something to reject
    sc = hover_scenario(tmp_path / 'calm_hover.yaml', 'calm_hover', 6.0, (2.0, 1.0, 0.0))
    cfg = launcher.GraphConfig(scenario=str(sc), controller='aftdo', mode='realtime',
                               out=str(tmp_path / 'rt'),
                               domain_id=graph_util.fresh_domain(), record=False,
                               compose=compose)
    streams = ['sim/odom', 'sensors/odom', 'observer/disturbance', 'control/motor_cmd',
               'sim/motor_cmd', 'disturbance/wind', 'control/attitude_setpoint',
               'control/thrust_setpoint', 'control/reference']
    probe = Probe(streams)
    cfg.extra_subscribers = probe.names
    try:
        res = launcher.run_graph(cfg, timeout=120.0)
    finally:
        probe.close()
    assert res.ok, (res.codes, res.failed)
    sim = res.stats['sim_node']
    assert sim['ticks'] == 1500 and sim['loss_of_control'] is None
    # the loop is closed before the steady clock starts: tick 0's command came
    # back (no start timeout), so the first motor command is stamped t_0 however
    # slowly the machine started the controllers
    assert 'start_timeout' not in sim['events'], sim['events']
    assert min(r[1] for r in probe.snapshot('control/motor_cmd')) == 0
    # closed loop over wall-clock DDS still holds the hover (bound: 0.2 m)
    odom = probe.snapshot('sim/odom')
    err = max(float(np.linalg.norm(v[:3] - [0.0, 0.0, 5.0])) for _r, _s, v in odom)
    print(f'realtime hover: max position error {err * 1e3:.1f} mm')
    assert err < 0.2
    # the plant's tick schedule is the steady clock: 250 Hz times the real-time factor
    # the run reports (1 when the machine keeps up; below 1, sim time slowed and the
    # run says so). Whether a machine keeps up is a speed figure: `aftdo bench graph`
    # prints it (a 2 % bound on 250 Hz failed on a machine that ran the graph at 0.7)
    rtf = sim['real_time_factor']
    print(f'realtime: {sim["wall_tick_rate_hz"]:.1f} Hz, real-time factor {rtf:.3f}')
    assert sim['wall_tick_rate_hz'] == pytest.approx(250.0 * rtf, rel=0.02)
    assert sim['degraded'] == diagnostics.is_degraded(rtf, sim['slowed_s'])
    from aftdo_ros.bench.graph import rate_table
    for row in rate_table(probe, streams, 250.0, 50.0):
        # stamps: every stream covers the whole run (first and last ticks present
        # within two position periods)
        recs = probe.snapshot(row['topic'])
        stamps = sorted(r[1] for r in recs)
        assert stamps[0] <= 40_000_000 and stamps[-1] >= 5_960_000_000 - 40_000_000, row
        # receive side: at least 90 % of the ticks reach the probe (realtime
        # consumers skip to the newest input when the shared machine stalls them)
        assert row['count'] >= 0.9 * 6.0 * row['nominal_hz'], row
