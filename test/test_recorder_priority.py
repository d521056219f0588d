"""The recorder at a lower CPU priority than the graph, zero loss, the plant's side outputs.

* :func:`aftdo_ros.nodes.priority.lower_priority` sets the policy and nice
  value of every thread of its process (threads started before and after);
* a realtime 500 Hz composed graph with the recorder: every thread of the
  recorder's process runs ``SCHED_BATCH`` (``$AFTDO_RECORDER_POLICY=batch``;
  the default is ``normal``, ``nice`` 0) while it records, the container's threads keep the
  normal policy, and the bag holds every message each node published (zero
  loss at the fastest rate the benchmark runs); sim_node's side outputs
  (``sim/rotor_speed``, ...) are one per tick and reach the recorder after
  the tick's motor command (published once it is in).
"""
import json
import os
import subprocess
import sys
import time

import numpy as np
import pytest

from aftdo_ros import launcher
from aftdo_ros.bench._modes import scenario_at
from aftdo_ros.launch_support import CONTAINER
from aftdo_ros.nodes import priority
from aftdo_ros.nodes.recorder_node import DEFAULT_NICE, DEFAULT_POLICY
import graph_util
from graph_util import bag_metadata, hover_scenario, iter_mcap, published_counts

BATCH = os.SCHED_BATCH
OTHER = os.SCHED_OTHER
#: this process's nice value, which its children start from (lower_priority only lowers)
BASE = os.nice(0)

_CHILD = r'''
import json, os, threading
from aftdo_ros.nodes import priority
go = threading.Event()
before = [threading.Thread(target=go.wait) for _ in range(3)]
for t in before:
    t.start()
got = priority.lower_priority(POLICY, NICE)
after = threading.Thread(target=go.wait)
after.start()
rows = priority.thread_priorities(os.getpid())
go.set()
print(json.dumps({'got': got, 'rows': rows, 'after': after.native_id}))
'''


def _child(policy: str, nice: int) -> dict:
    code = _CHILD.replace('POLICY', repr(policy)).replace('NICE', str(nice))
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=60, check=True)
    return json.loads(out.stdout)


@pytest.mark.parametrize('policy,nice,want', [('batch', 7, BATCH), ('idle', 0, os.SCHED_IDLE),
                                              ('normal', 5, OTHER)])
def test_every_thread_and_a_later_one_get_the_policy_and_nice(policy, nice, want):
    doc = _child(policy, nice)
    rows = doc['rows']
    assert doc['got'] == {'threads': 4, 'changed': 4, 'failed': 0}
    assert len(rows) == 5 and doc['after'] in [r['tid'] for r in rows]
    for r in rows:
        assert r['policy'] == want and r['nice'] == max(nice, BASE), rows


def test_bad_policy_or_nice_is_refused_and_this_process_is_untouched():
    before = priority.thread_priorities(os.getpid())
    for policy, nice in (('fifo', 0), ('batch', -1), ('batch', 20)):
        with pytest.raises(ValueError):
            priority.lower_priority(policy, nice)
    assert priority.thread_priorities(os.getpid()) == before


def test_a_recorder_built_in_another_process_leaves_its_priority_and_refuses_bad_ones(
        ctx, tmp_path):
    from rclpy.parameter import Parameter
    from aftdo_ros.core.errors import ConfigError
    from aftdo_ros.nodes.recorder_node import RecorderNode
    before = priority.thread_priorities(os.getpid())
    node = RecorderNode(context=ctx, parameter_overrides=[
        Parameter('output', value=str(tmp_path / 'bag')),
        Parameter('cpu_policy', value='idle'), Parameter('nice', value=12)])
    try:
        assert (node.cpu_policy, node.nice) == ('idle', 12)
        # only the recorder's own process (run_start) lowers its threads
        now = priority.thread_priorities(os.getpid())
        assert {r['tid']: r for r in now if r['tid'] in {b['tid'] for b in before}} == {
            r['tid']: r for r in before}
    finally:
        node.writer.close()
        node.destroy_node()
    with pytest.raises(ConfigError, match='cpu_policy'):
        RecorderNode(context=ctx, parameter_overrides=[
            Parameter('output', value=str(tmp_path / 'bag2')),
            Parameter('cpu_policy', value='fifo')])


@pytest.mark.slow
@pytest.mark.realtime
@pytest.mark.timeout(180)
def test_recorder_runs_below_the_graph_and_loses_nothing_at_500_hz(tmp_path):
    assert (DEFAULT_POLICY, DEFAULT_NICE) == ('normal', 0)
    sc = scenario_at(str(hover_scenario(tmp_path / 'hover.yaml', 'hover', 5.0, (2.0, 1.0, 0.0))),
                     500.0, tmp_path)
    cfg = launcher.GraphConfig(scenario=sc, controller='aftdo', mode='realtime',
                               out=str(tmp_path / 'rt'), domain_id=graph_util.fresh_domain(),
                               record=True, compose=True,
                               env={'AFTDO_RECORDER_POLICY': 'batch'})
    graph = launcher.Graph(cfg)
    graph.start()
    try:
        deadline = time.monotonic() + 120.0
        while not graph.flying() and time.monotonic() < deadline:
            assert not graph.early_exits()
            time.sleep(0.05)
        assert graph.flying()
        rec = priority.thread_priorities(graph.procs[launcher.RECORDER].pid)
        box = priority.thread_priorities(graph.procs[CONTAINER].pid)
        graph_util.wait_sim_done(graph, timeout=60.0)
    finally:
        codes = graph.stop()
    assert all(c == 0 for c in codes.values()), codes
    # every thread of the recorder (its DDS threads too), none of the container's
    low = [r for r in rec if r['policy'] == BATCH and r['nice'] == BASE]
    assert len(rec) >= 3 and low == rec, rec
    assert len(box) >= 3 and all(r['policy'] == OTHER and r['nice'] == BASE for r in box), box
    stats = graph.stats()
    assert stats['sim_node']['ticks'] == 2500
    meta = bag_metadata(graph.out / 'bag')
    recorded = {t['topic_metadata']['name']: int(t['message_count'])
                for t in meta['topics_with_message_count']}
    received = json.loads(meta['custom_data']['aftdo.received'])
    pub = published_counts(stats)
    streams = ['/sim/odom', '/sensors/odom', '/estimator/odom', '/observer/disturbance',
               '/control/motor_cmd', '/sim/motor_cmd', '/disturbance/wind']
    for name in streams:
        assert pub[name][1] >= 2400, (name, pub[name])
    for name, (_node, n) in pub.items():
        assert recorded.get(name) == n and received.get(name) == n, (name, n, recorded.get(name))
    # sim_node's side outputs: one per tick, published once the tick's motor command is in
    # (SimNode._publish_side), so the recorder takes them after that command
    for name in ('/sim/rotor_speed', '/sim/disturbance_true'):
        assert pub[name][1] == pub['/sim/odom'][1], (name, pub[name], pub['/sim/odom'])
    logs = {}
    wanted = ['/control/motor_cmd', '/sim/rotor_speed']
    for topic, _schema, log_ns, msg in iter_mcap(graph.out / 'bag', wanted):
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        logs.setdefault(topic, {})[stamp] = log_ns
    cmd, side = logs['/control/motor_cmd'], logs['/sim/rotor_speed']
    lag = [side[s] - cmd[s] for s in cmd if s in side]
    assert len(lag) >= 2400 and float(np.median(lag)) > 0, np.percentile(lag, [10, 50, 90])
