"""Setpoints from ROS: checks, schedule, position_node's goal and path handling, aftdo goto.

The pure parts (:mod:`aftdo_ros.setpoints`), then a position_node built in
this process (lockstep: stamps are sim time) fed goals and paths directly,
then a realtime graph run moved by ``aftdo goto --run DIR`` from a second
process.
"""
import json
import math
import subprocess
import sys
import time

import numpy as np
import pytest

from aftdo_ros import setpoints as sp

ARENA = sp.Arena(center=(0.0, 0.0), xy_m=10.0, z_min_m=0.5, z_max_m=20.0)
UNIT = (0.0, 0.0, 0.0, 1.0)


@pytest.mark.parametrize('p, q, frame, why', [
    ((1.0, 0.0, 5.0), UNIT, 'odom', None),
    ((1.0, 0.0, 5.0), (0.0, 0.0, 0.0, 0.0), '', None),          # unset orientation: yaw 0
    ((math.nan, 0.0, 5.0), UNIT, 'odom', 'non-finite'),
    ((1.0, 0.0, 5.0), (0.0, 0.0, math.inf, 1.0), 'odom', 'non-finite'),
    ((1.0, 0.0, 5.0), (0.0, 0.0, 0.0, 3.0), 'odom', 'unit quaternion'),
    ((1.0, 0.0, 5.0), UNIT, 'map', "frame_id 'map'"),
    ((11.0, 0.0, 5.0), UNIT, 'odom', 'outside the arena'),
    ((0.0, 0.0, 0.1), UNIT, 'odom', 'altitude 0.1 m'),
    ((0.0, 0.0, 25.0), UNIT, 'odom', 'altitude 25 m'),
])
def test_check_setpoint(p, q, frame, why):
    reason, _yaw = sp.check_setpoint(p, q, frame, ARENA)
    if why is None:
        assert reason is None
    else:
        assert why in reason


def test_yaw_of_quaternion():
    for yaw in (0.0, 0.5, -2.0, 3.0):
        q = (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))
        assert sp.yaw_of(q) == pytest.approx(yaw)


def test_schedule_in_time_order_nothing_lost_bounded():
    s = sp.Schedule(capacity=3)
    s.add(2.0, (2, 0, 5), 0.0)
    s.add(1.0, (1, 0, 5), 0.0)
    s.add(1.0, (1, 1, 5), 0.5)        # same time, later arrival: wins at t = 1
    with pytest.raises(OverflowError):
        s.add(3.0, (3, 0, 5), 0.0)
    assert s.at(0.5) is None
    p, yaw, since = s.at(1.0)
    assert list(p) == [1, 1, 5] and yaw == 0.5 and since == 1.0 and s.superseded == 1
    assert list(s.at(1.5)[0]) == [1, 1, 5]
    assert list(s.at(2.0)[0]) == [2, 0, 5] and s.superseded == 2 and len(s) == 1


def test_goal_reference_falls_back_to_the_scenario():
    from aftdo_ros.core.scenario import load_scenario
    sc = load_scenario('paper_b')
    s = sp.Schedule()
    ref = sp.GoalReference(sc, s)
    assert ref.duration == sc.duration                 # everything else is the scenario's
    assert list(ref.reference_at(0.0)[0]) == list(sc.reference_at(0.0)[0])
    s.add(1.0, (1.0, 2.0, 3.0), 0.25)
    p, v, a, yaw = ref.reference_at(1.0)
    assert list(p) == [1.0, 2.0, 3.0] and not v.any() and not a.any() and yaw == 0.25


# ---------------------------------------------------------------- position_node


def _goal(x, y, z, yaw=0.0, t_ns=0, frame='odom'):
    from geometry_msgs.msg import PoseStamped
    msg = PoseStamped()
    msg.header.frame_id = frame
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(t_ns), 1_000_000_000)
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = x, y, z
    msg.pose.orientation.z, msg.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    return msg


@pytest.fixture()
def position(ctx):
    from aftdo_ros.nodes.position_node import PositionNode
    from node_util import make_node
    node, sent = make_node(PositionNode, ctx, {'scenario': 'paper_b', 'mode': 'lockstep',
                                               'controller': 'aftdo'})
    yield node, sent
    node.destroy_node()


def _replies(sent):
    return [json.loads(msg.data) for name, msg in sent if name == 'control/goal_status']


def test_goal_applies_at_its_stamps_tick_in_lockstep(position):
    node, sent = position
    stage = node.stage
    p0, _yaw0 = stage.reference(0.0)
    node.goals._on_goal(_goal(1.0, 0.0, 5.0, yaw=0.3, t_ns=2_000_000_000))
    (reply,) = _replies(sent)
    assert reply['ok'] and reply['apply_at_s'] == [2.0] and reply['source'] == 'goal'
    p, _yaw = stage.reference(1.98)
    assert list(p) == list(p0)                          # before its stamp: the scenario's
    p, yaw = stage.reference(2.0)
    assert list(p) == [1.0, 0.0, 5.0] and yaw == pytest.approx(0.3)
    # a zero stamp: the next tick
    node.goals._on_goal(_goal(0.0, 1.0, 6.0))
    assert _replies(sent)[-1]['apply_at_s'][0] == pytest.approx(2.0, abs=1e-6)
    assert list(stage.reference(2.02)[0]) == [0.0, 1.0, 6.0]


def test_bad_goals_are_refused_with_a_reason_and_change_nothing(position):
    node, sent = position
    before = node.stage.reference(0.0)[0].copy()
    for msg, why in ((_goal(math.nan, 0, 5), 'non-finite'), (_goal(0, 0, 500), 'altitude'),
                     (_goal(0, 0, 5, frame='map'), 'frame_id'),
                     (_goal(0, 0, 5, t_ns=10**12), 'after the end of the run')):
        node.goals._on_goal(msg)
        reply = _replies(sent)[-1]
        assert reply['ok'] is False and why in reply['message'], reply
        assert 'request' in reply
    assert list(node.stage.reference(1.0)[0]) == list(before)
    assert node.rejected['control/goal'] == 4
    json.dumps(_replies(sent))        # a NaN request is still valid JSON in the reply


def test_path_all_or_nothing_and_in_order(position):
    from nav_msgs.msg import Path
    node, sent = position
    path = Path()
    path.header.frame_id = 'odom'
    path.poses = [_goal(1.0, 0.0, 5.0, t_ns=1_000_000_000), _goal(2.0, 0.0, 5.0, t_ns=3 * 10**9),
                  _goal(0.0, 0.0, 0.0, t_ns=4 * 10**9)]           # the last is below the arena
    node.goals._on_path(path)
    reply = _replies(sent)[-1]
    assert not reply['ok'] and 'pose 2' in reply['message']
    assert len(node.goals.schedule) == 0
    path.poses = path.poses[:2]
    path.poses[1].header.frame_id = ''                              # the path's frame
    node.goals._on_path(path)
    reply = _replies(sent)[-1]
    assert reply['ok'] and reply['apply_at_s'] == [1.0, 3.0]
    assert list(node.stage.reference(1.5)[0]) == [1.0, 0.0, 5.0]
    assert list(node.stage.reference(3.0)[0]) == [2.0, 0.0, 5.0]
    empty = Path()
    node.goals._on_path(empty)
    assert 'no poses' in _replies(sent)[-1]['message']


# ---------------------------------------------------------------- graph


@pytest.mark.graph
@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.timeout(600)
@pytest.mark.realtime
def test_aftdo_goto_moves_the_vehicle_in_a_realtime_run(tmp_path):
    from aftdo_ros import launcher
    from aftdo_ros import messages as m
    import graph_util
    from graph_util import iter_mcap
    duration = 20.0   # room for two goto processes (each a CLI start and DDS discovery)
    # a hover in a 1 m/s wind without faults: the test is about the goal, and a loaded
    # machine's realtime run (real-time factor 0.6, stale estimates) is no place to judge
    # the fault tolerance of paper_b. Composed (the five nodes in one process): the same
    # nodes and topics for the outside `aftdo goto`, a fraction of the CPU of five
    # processes, so the realtime run keeps its pace on a loaded machine
    sc = graph_util.hover_scenario(tmp_path / 'hover.yaml', 'goto_hover', duration,
                                   wind=[1.0, 0.0, 0.0])
    cfg = launcher.GraphConfig(scenario=str(sc), controller='aftdo', mode='realtime',
                               out=str(tmp_path / 'rt'), domain_id=graph_util.fresh_domain(),
                               compose=True)
    graph = launcher.Graph(cfg)
    cli = [sys.executable, '-m', 'aftdo_ros.cli', 'goto', '--run', str(tmp_path / 'rt')]
    try:
        graph.start()
        deadline = time.monotonic() + 300
        while (graph.progress() or 0.0) < 2.0 and time.monotonic() < deadline:
            assert not graph.early_exits() and not graph.sim_done()
            time.sleep(0.2)
        refused = subprocess.run(cli + ['1', '0', '500'], capture_output=True, text=True,
                                 timeout=120)
        moved = subprocess.run(cli + ['1', '0', '5', '--yaw', '20'], capture_output=True,
                               text=True, timeout=120)
        ok = graph.wait(timeout=400)
    finally:
        graph.stop()
    assert refused.returncode == 1, refused.stderr
    assert 'outside the arena' in refused.stderr
    assert moved.returncode == 0, moved.stderr
    reply = json.loads(moved.stdout)
    assert reply['ok'] and reply['positions'] == [[1.0, 0.0, 5.0]]
    t_apply = reply['apply_at_s'][0]
    assert ok, graph.failed
    assert graph.stats()['sim_node']['loss_of_control'] is None
    bag = graph.out / 'bag'
    goals, status, refs, odom = [], [], [], []
    epoch = None
    for name, _s, _log, msg in iter_mcap(bag, ['/run/info', '/control/goal',
                                               '/control/goal_status', '/control/reference',
                                               '/sim/odom']):
        if name == '/run/info':
            epoch = json.loads(msg.data)['stamp_epoch_ns']
        elif name == '/control/goal':
            goals.append(msg)
        elif name == '/control/goal_status':
            status.append(json.loads(msg.data))
        elif name == '/control/reference':
            refs.append(msg)
        elif name == '/sim/odom':
            odom.append(msg)
    # nothing lost: both goals and both replies are in the bag
    assert len(goals) == 2 and [s['ok'] for s in status] == [False, True]

    def t_of(msg):
        return (msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec - epoch) * 1e-9
    after = [r for r in refs if t_of(r) >= t_apply + 1e-6]
    before = [r for r in refs if t_of(r) < t_apply - 1e-6]
    assert after and before
    assert all(r.pose.position.x == 0.0 for r in before)
    # control/reference is the shaped reference the law flew (core/controllers/shaper.py):
    # from the goal's stamp on it goes from 0 to the goal's 1 m east and 20 deg without
    # overshoot (``tol``: m and rad, the discrete profile's last ticks), and it is the goal
    # itself (locked) over the last 2 s
    tol = 1e-5
    x_ref = np.array([r.pose.position.x for r in after])
    yaw_ref = np.array([m.reference_from_pose(r)[1] for r in after])
    t_ref = np.array([t_of(r) for r in after])
    assert np.diff(x_ref).min() >= -tol and 0.0 <= x_ref.min() and x_ref.max() <= 1.0 + tol
    assert np.diff(yaw_ref).min() >= -tol and yaw_ref.max() <= math.radians(20.0) + tol
    assert x_ref[0] < 0.1 and yaw_ref[0] < math.radians(2.0)     # shaped, not the jump
    end = t_ref >= t_ref[-1] - 2.0
    assert np.all(x_ref[end] == 1.0), x_ref[end].min()
    assert np.allclose(yaw_ref[end], math.radians(20.0), rtol=0.0, atol=1e-9), yaw_ref[end]
    # the vehicle went there: before the goal it held the scenario's x = 0 (median), over
    # the last 2 s it hovers about x = 1 m
    x = np.array([o.pose.pose.position.x for o in odom])
    t = np.array([t_of(o) for o in odom])
    assert t[-1] - t_apply > 6.0, (t_apply, t[-1])
    assert abs(np.median(x[t < t_apply])) < 0.3
    late = x[t >= t[-1] - 2.0]
    assert abs(np.mean(late) - 1.0) < 0.3, (t_apply, np.mean(late))


def test_goto_cli_refuses_bad_input_before_publishing(tmp_path, capsys):
    from aftdo_ros.cli import main
    assert main(['goto', 'nan', '0', '5']) == 2
    assert 'not a finite number' in capsys.readouterr().err
    assert main(['goto', '--run', str(tmp_path), '1', '0', '5']) == 2
    assert 'not a run folder' in capsys.readouterr().err
    (tmp_path / 'launch.json').write_text(json.dumps({'domain_id': 7, 'state': 'finished'}))
    assert main(['goto', '--run', str(tmp_path), '1', '0', '5']) == 2
    assert 'has ended' in capsys.readouterr().err
    from aftdo_ros.commands.goto import run_target
    doc = {'state': 'running', 'domain_id': 7, 'namespace': '/uav2'}
    (tmp_path / 'launch.json').write_text(json.dumps(doc))
    assert run_target(tmp_path) == (7, '/uav2')
