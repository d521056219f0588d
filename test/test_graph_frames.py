"""Live frames: /tf, /tf_static, robot_description and joint_states of a running graph.

A short lockstep run of paper_b: while it flies, an rclpy node of this test
lists the graph's topics (``ros2 topic list``) and takes the latched URDF;
after it, the bag holds the live /tf (not derived by the recorder), the
static joints and the rotor angles integrated from ``sim/rotor_speed``. The
graph is the composed one (``compose=True``: the same node names, topics and
publishers seen from outside, test_graph_lockstep.py); the recorder is a
process of its own.
"""
import math
import time
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from aftdo_ros import launcher, vehicle_model
import graph_util
from graph_util import bag_metadata, iter_mcap

pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.timeout(300)]

DURATION = 2.0
TICKS = 500
TC = 0.004


def rotor_joints(urdf: str):
    """Return ``{joint name: (type, parent, child, origin xyz)}`` of a URDF text."""
    root = ET.fromstring(urdf)
    out = {}
    for j in root.iter('joint'):
        xyz = [float(v) for v in j.find('origin').get('xyz').split()]
        out[j.get('name')] = (j.get('type'), j.find('parent').get('link'),
                              j.find('child').get('link'), xyz)
    return root, out


def test_urdf_from_the_preset_parses_with_four_rotor_joints():
    from aftdo_ros.core.plant.params import load_preset
    from aftdo_ros.core.plant.rotors import rotor_positions
    params = load_preset('paper')
    urdf = vehicle_model.quadrotor_urdf(rotor_positions(params), params.mass,
                                        params.inertia_array, prefix='uav2/')
    root, joints = rotor_joints(urdf)
    links = {link.get('name') for link in root.iter('link')}
    assert 'uav2/base_link' in links
    cont = {n: j for n, j in joints.items() if j[0] == 'continuous'}
    assert sorted(cont) == list(vehicle_model.ROTOR_JOINTS)
    for i, name in enumerate(vehicle_model.ROTOR_JOINTS):
        _type, parent, child, xyz = cont[name]
        assert (parent, child) == (f'uav2/arm_{i + 1}', f'uav2/rotor_{i + 1}')
        assert xyz[0] == pytest.approx(params.arm_length)    # the hub, at the arm's end
    # every link but the root is the child of exactly one joint: one tree
    children = [j[2] for j in joints.values()]
    assert sorted(children) == sorted(links - {'uav2/base_link'})


def test_rotor_angles_integrate_speed_with_spin_and_wrap():
    th = vehicle_model.advance_rotor_angles(np.zeros(4), np.array([100.0, 100.0, 0.0, 1.0]),
                                            np.array([1, -1, 1, -1]), 0.01)
    assert th == pytest.approx([1.0, -1.0, 0.0, -0.01])
    th = vehicle_model.advance_rotor_angles(np.array([3.0, -3.0, 0.0, 0.0]),
                                            np.array([100.0, 100.0, 0.0, 0.0]),
                                            np.array([1, -1, 1, -1]), 0.01)
    assert th[0] == pytest.approx(4.0 - 2 * math.pi) and th[1] == pytest.approx(2 * math.pi - 4)
    assert np.all(th >= -math.pi) and np.all(th < math.pi)


def _wait_topics_and_urdf(graph, want, timeout=120.0):
    """While the graph flies: its topic list and the latched robot_description."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import String
    from aftdo_ros import topics
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        node = rclpy.create_node('frames_probe', context=ctx)
        got = []
        node.create_subscription(String, '/robot_description', lambda m: got.append(m.data),
                                 topics.qos_profile(topics.ROBOT_DESCRIPTION))
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        deadline = time.monotonic() + timeout
        names, listed_while_flying = set(), False
        while time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.1)
            assert not graph.early_exits(), graph.poll()
            if graph.flying() and not graph.sim_done() and not want <= names:
                names = {n for n, _types in node.get_topic_names_and_types()}
                listed_while_flying = want <= names
            if listed_while_flying and got:
                return names, got[0]
        raise AssertionError(f'not seen while flying: topics {sorted(want - names)}, '
                             f'robot_description {"yes" if got else "no"}')
    finally:
        rclpy.shutdown(context=ctx)


def test_running_graph_publishes_frames_and_the_bag_holds_them(tmp_path):
    cfg = launcher.GraphConfig(scenario='paper_b', controller='aftdo', mode='lockstep',
                               out=str(tmp_path / 'run'), duration=DURATION,
                               domain_id=graph_util.fresh_domain(), record=True,
                               compose=True)
    graph = launcher.Graph(cfg)
    want = {'/tf', '/tf_static', '/robot_description', '/joint_states'}
    try:
        graph.start()
        names, urdf = _wait_topics_and_urdf(graph, want)
        ok = graph.wait(timeout=240.0)
    finally:
        graph.stop()
    assert ok, graph.failed
    assert want <= names
    root, joints = rotor_joints(urdf)
    assert root.tag == 'robot'
    assert sorted(n for n, j in joints.items() if j[0] == 'continuous') == \
        list(vehicle_model.ROTOR_JOINTS)

    bag = tmp_path / 'run' / 'bag'
    meta = bag_metadata(bag)
    counts = {t['topic_metadata']['name']: int(t['message_count'])
              for t in meta['topics_with_message_count']}
    assert counts['/tf'] == 2 * TICKS          # sim_node + fault_injector_node per tick
    assert counts['/tf_static'] == 1 and counts['/robot_description'] == 1
    assert counts['/joint_states'] == TICKS // 5                # on position ticks
    # recorded as published, not derived from the odometry by the recorder
    assert 'aftdo.tf_written' not in meta.get('custom_data', {})
    true_tf, measured, static, joint_states, speeds = [], [], [], [], []
    for name, _schema, _log, msg in iter_mcap(bag, ['/tf', '/tf_static', '/joint_states',
                                                    '/sim/rotor_speed', '/robot_description']):
        if name == '/tf':
            children = [t.child_frame_id for t in msg.transforms]
            if children[0] == 'base_link':
                # the rotor joints ride along on position ticks (every 5th)
                k = len(true_tf)
                assert children[1:] == ([f'rotor_{i}' for i in range(1, 5)] if k % 5 == 0
                                        else []), k
                true_tf.append(msg)
            else:
                assert children == ['base_link_measured']
                measured.append(msg)
        elif name == '/tf_static':
            static.append(msg)
        elif name == '/joint_states':
            joint_states.append(msg)
        elif name == '/sim/rotor_speed':
            speeds.append(list(msg.velocity))
        elif name == '/robot_description':
            assert msg.data == urdf
    assert len(true_tf) == len(measured) == TICKS
    assert {t.child_frame_id for t in static[0].transforms} == \
        {f'arm_{i}' for i in range(1, 5)} | {f'rotor_{i}_blade' for i in range(1, 5)}
    # rotor angles: theta advances by s_i omega_k Tc every tick (wrapped), the speeds of
    # sim/rotor_speed; joint_states samples it on position ticks k = 5 j
    theta = np.array([list(m.position) for m in joint_states])
    omega = np.array(speeds)
    spin = np.array([1, -1, 1, -1])
    step = np.angle(np.exp(1j * (theta[1:] - theta[:-1])))
    per_tick = spin * omega * TC
    sums = np.array([per_tick[5 * j:5 * j + 5].sum(axis=0) for j in range(len(theta) - 1)])
    expect = np.angle(np.exp(1j * sums))
    assert np.allclose(step, expect, atol=1e-9)
    assert np.allclose([list(m.velocity) for m in joint_states], (spin * omega)[::5])
    assert np.all(np.abs(theta[-1]) > 0)
