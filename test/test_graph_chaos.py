"""Chaos: every node except the plant SIGKILLed once mid-flight in realtime, with --respawn.

Kill order (s of sim time): observer 3, position 6, recorder 9, estimator 12,
injector 15, attitude 18, in a 23 s calm hover at 5 m. The launcher must report every
death and go on (respawning the graph nodes; the recorder is not respawned).
The vehicle must stay within 0.2 m of the hover point, or the run must
report why not: the plant's motor cut after the death of attitude_node, the
one node the command path cannot do without (the plant holds its last
command for hold_s, then cuts the motors until the respawned node commands
again; the vehicle falls, and crashes unless the respawn comes in time).
The estimator's death must be flown through: the controllers run on sim/odom
until the respawned estimator publishes again (MeasurementInput). The fault
injector's death too, once the respawned estimator is back (the injector is
killed only then): the estimator runs on sim/odom, so the controllers and the
observer keep their estimate, and the plant applies the nominal commands
until the respawned injector is back (MeasurementInput in estimator_node,
sim_node's bypass), and the run says so.

The graph's processes carry their topics over UDP loopback, not shared memory
(:func:`aftdo_ros.topics.fastdds_profile_file`): a SIGKILLed node's shared-memory
port blocked the live writers matched to it in publish() for about 1 s, once or
twice, which cut the motors (test_node_processes_carry_topics_over_udp_not_shared_memory).
"""
import json
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from aftdo_ros import launcher, topics
from aftdo_ros.bench.graph import Probe
import graph_util
from graph_util import hover_scenario

pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.realtime, pytest.mark.timeout(900)]

KILLS = [(3.0, 'observer_node'), (6.0, 'position_node'), (9.0, launcher.RECORDER),
         (12.0, 'estimator_node'), (15.0, 'fault_injector_node'), (18.0, 'attitude_node')]
DURATION_S = 23.0
COMMAND_PATH = ('attitude_node',)


def _reached(probe, t_s: float, waiter: threading.Thread, timeout: float,
             topic: str = 'sim/odom') -> bool:
    """Wait until ``probe`` saw sim time ``t_s`` on ``topic``; False once the run ended
    (``waiter`` returned: the graph's wait loop, e.g. after a loss of control) or after
    ``timeout``."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        s = probe.latest_stamp(topic)
        if s is not None and s >= t_s * 1e9:
            return True
        if not waiter.is_alive():
            return False
        time.sleep(0.02)
    return False


def _why(graph, t, err) -> dict:
    """What a failed hover bound needs to be explained: when the error peaked, the
    plant's events (motor cuts, late inputs, slowed sim time) and its first log lines
    of a motor cut or late inputs, and the launcher's deaths (sim time)."""
    lines = []
    try:
        text = (graph.out / 'logs' / 'sim_node.log').read_text(errors='replace')
        for key in ('motors cut', 'holding the last'):
            lines += [ln[:160] for ln in text.splitlines() if key in ln][:3]
    except OSError:
        pass
    i = int(np.argmax(err)) if len(err) else None
    return {'peak_t_s': None if i is None else float(t[i]),
            'sim_events': graph.stats().get('sim_node', {}).get('events'),
            'sim_log': lines, 'deaths': [(d['node'], d['sim_time_s']) for d in graph.deaths]}


def test_every_node_killed_once_in_realtime(tmp_path):
    sc = hover_scenario(tmp_path / 'hover.yaml', 'calm_hover', DURATION_S)
    cfg = launcher.GraphConfig(scenario=str(sc), controller='aftdo', mode='realtime',
                               out=str(tmp_path / 'run'), respawn=True,
                               domain_id=graph_util.fresh_domain())
    probe = Probe(['sim/odom', 'estimator/odom'])
    cfg.extra_subscribers = probe.names
    graph = launcher.Graph(cfg)
    graph.start()
    killed_at = {}
    # the launcher's wait loop runs meanwhile, as in `aftdo run --respawn`
    waiter = threading.Thread(target=graph.wait, kwargs={'timeout': 600.0}, daemon=True)
    waiter.start()
    try:
        for t_kill, name in KILLS:
            if not _reached(probe, t_kill, waiter, 300.0):
                break                   # the flight ended (loss of control) before
            if name == 'fault_injector_node' and 'estimator_node' in killed_at:
                # the respawned estimator publishes again before the injector dies
                if not _reached(probe, killed_at['estimator_node'] + 0.1, waiter, 300.0,
                                'estimator/odom'):
                    assert not waiter.is_alive(), 'the respawned estimator_node never published'
                    break               # the flight ended before
            killed_at[name] = probe.latest_stamp('sim/odom') * 1e-9
            graph.kill(name, signal.SIGKILL)
        waiter.join(timeout=600.0)
    finally:
        graph.stop()
        probe.close()
    sim = graph.stats()['sim_node']
    loss = sim.get('loss_of_control')
    recs = sorted(probe.snapshot('sim/odom'), key=lambda r: r[1])
    t = np.array([r[1] for r in recs]) * 1e-9
    x = np.array([r[2] for r in recs])
    err = np.linalg.norm(x[:, :3] - [0.0, 0.0, 5.0], axis=1)
    print(f'deaths {[(d["node"], d["sim_time_s"]) for d in graph.deaths]}, respawns '
          f'{graph.respawns}, real-time factor {sim.get("real_time_factor")}, '
          f'loss of control {loss}')
    for (t_kill, name), nxt in zip(KILLS, KILLS[1:] + [(DURATION_S, None)]):
        if name not in killed_at:
            continue
        seg = (t >= killed_at[name]) & (t < nxt[0])
        if seg.any():
            print(f'  {name} killed at {killed_at[name]:.2f} s: max error until '
                  f'{nxt[0]:.0f} s {err[seg].max() * 1e3:.1f} mm')
    # every kill was seen and reported by the launcher
    assert [d['node'] for d in graph.deaths] == list(killed_at)
    assert all(graph.respawns.get(n) == 1 for n in killed_at if n != launcher.RECORDER)
    stats = graph.stats()
    if 'estimator_node' in killed_at:
        # flown through on sim/odom, and reported (by the position node respawned at 6 s:
        # the attitude node killed later writes no stats of its first instance)
        st = stats['position_node.respawn1']
        assert st['truth_ticks'] > 0, st
        assert st['events'].get('truth_fallback', 0) >= 1, st['events']
    if 'fault_injector_node' in killed_at:
        # flown through on the fallbacks, and reported: the respawned estimator ran on
        # sim/odom while the injector was dead, the plant applied the nominal commands
        est = stats['estimator_node.respawn1']
        assert est['truth_ticks'] > 0, est
        assert est['events'].get('truth_fallback', 0) >= 1, est['events']
        assert sim['events'].get('injector_bypass', 0) >= 1, sim['events']
        assert sim['bypass_s'] > 0.0, sim
    off = err >= 0.2
    if off.any():
        # why not: the vehicle left the bound only after attitude_node died, and the
        # plant reported the motor cut that made it fall (a loss of control or not)
        t_off = float(t[off][0])
        dead_before = [n for n, tk in killed_at.items() if tk <= t_off]
        assert any(n in COMMAND_PATH for n in dead_before), (t_off, killed_at,
                                                             _why(graph, t, err))
        assert sim['events'].get('motor_cut', 0) > 0, _why(graph, t, err)
        before = t < min(killed_at[n] for n in dead_before if n in COMMAND_PATH)
        assert err[before].max() < 0.2, (err[before].max(), _why(graph, t[before], err[before]))
    if loss is not None:
        assert any(n in COMMAND_PATH and tk <= loss['time_s'] for n, tk in killed_at.items()), \
            (loss, killed_at)


# two of these talk on one topic; each prints whom it heard and the shared-memory ports
# (Fast DDS' /dev/shm/fastrtps_port*) mapped in its process
PEER = """
import json, sys, time
import rclpy
from std_msgs.msg import String
me, limit = sys.argv[1], time.monotonic() + float(sys.argv[2])
rclpy.init()
node = rclpy.create_node('transport_peer_' + me)
heard = {}
pub = node.create_publisher(String, 'transport_check', 10)
node.create_subscription(String, 'transport_check',
                         lambda m: heard.setdefault(m.data, time.monotonic()), 10)
while time.monotonic() < limit:
    rclpy.spin_once(node, timeout_sec=0.05)
    pub.publish(String(data=me))
    others = [t for who, t in heard.items() if who != me]
    if others and time.monotonic() - min(others) > 1.0:
        break    # heard the other for 1 s: it heard this one too by now
ports = sorted({ln.split()[-1] for ln in open('/proc/self/maps') if 'fastrtps_port' in ln})
print(json.dumps({'heard': sorted(w for w in heard if w != me), 'shm_ports': ports}))
"""


def _peers(env: dict) -> list:
    """Run two :data:`PEER` processes in ``env``; return their reports."""
    procs = [subprocess.Popen([sys.executable, '-c', PEER, name, '60'], env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for name in ('a', 'b')]
    out = [p.communicate(timeout=120) for p in procs]
    assert all(p.returncode == 0 for p in procs), [e[-2000:] for _o, e in out]
    return [json.loads(o.strip().splitlines()[-1]) for o, _e in out]


@pytest.mark.skipif(not sys.platform.startswith('linux'), reason='reads /proc/self/maps')
def test_node_processes_carry_topics_over_udp_not_shared_memory(tmp_path, monkeypatch):
    """The launcher's environment puts user data on UDP loopback: two processes in it
    hear each other and map no Fast DDS shared-memory port. Without the profile (the
    control) rmw_fastrtps' LOCALHOST transports take shared memory, whose port left by
    a SIGKILLed node blocked the live writers for ~1 s (FASTDDS_BUILTIN_TRANSPORTS=UDPv4
    does not change that)."""
    for var in launcher.FASTDDS_TRANSPORT_VARS:
        monkeypatch.delenv(var, raising=False)
    cfg = launcher.GraphConfig(scenario='paper_b', controller='aftdo', mode='realtime',
                               out=str(tmp_path / 'run'), domain_id=graph_util.fresh_domain())
    env = launcher.Graph(cfg).environment()
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert os.path.isfile(env[topics.FASTDDS_PROFILE_ENV])
    for rep, other in zip(_peers(env), ('b', 'a')):
        assert rep == {'heard': [other], 'shm_ports': []}, rep
    control = {k: v for k, v in env.items() if k != topics.FASTDDS_PROFILE_ENV}
    control['FASTDDS_BUILTIN_TRANSPORTS'] = 'UDPv4'
    control['ROS_DOMAIN_ID'] = str(graph_util.fresh_domain())
    for rep, other in zip(_peers(control), ('b', 'a')):
        assert rep['heard'] == [other] and rep['shm_ports'], rep
