"""Lockstep graph with a complete motor loss: the reduced-attitude mode switches on the
isolation message at the same tick as offline.

Scenario A shortened to 9.5 s (motor 1 fails at 8.5 s, isolated and switched about
20 ms later, then ~1 s in the mode): the graph's rotor commands and state equal
``aftdo sim`` to rounding (the odometry round trip, as test_graph_lockstep.py), the
isolation and the switch are in the bag with the same times. The graph is the composed
one (the five nodes in one process: the same bytes as separate processes,
test_graph_lockstep.py; a start-up of one process instead of five).
"""
import json

import numpy as np
import pytest

from aftdo_ros import launcher

import graph_util

DURATION = 9.5
N_TICKS = 2375
PROBED = ['sim/odom', 'control/motor_cmd']

pytestmark = [pytest.mark.slow, pytest.mark.timeout(240)]


@pytest.fixture(scope='module')
def graph(tmp_path_factory):
    out = tmp_path_factory.mktemp('motor_loss') / 'run'
    cfg = launcher.GraphConfig(scenario='paper_a', controller='aftdo', mode='lockstep',
                               out=str(out), duration=DURATION,
                               domain_id=graph_util.fresh_domain(), record=True,
                               compose=True)
    return graph_util.run_probed(cfg, PROBED, timeout=200.0)


@pytest.fixture(scope='module')
def offline():
    from aftdo_ros.core.scenario import load_scenario
    from aftdo_ros.core.simulator import simulate
    return simulate(load_scenario('paper_a', duration=DURATION), 'aftdo')


def test_graph_equals_offline_through_the_switch(graph, offline):
    res, data = graph
    assert res.ok, (res.codes, res.failed)
    assert offline.mode_events and offline.mode_events[0]['t'] < DURATION - 0.5
    stamps, cmd = data['control/motor_cmd']
    assert len(stamps) == N_TICKS
    np.testing.assert_array_equal(stamps, np.arange(N_TICKS) * 4_000_000)
    np.testing.assert_allclose(cmd, offline.motor_cmd, rtol=0, atol=1e-6)
    _s, odom = data['sim/odom']
    np.testing.assert_allclose(odom[:, 0:3], offline.pos_true, rtol=0, atol=1e-9)
    k = int(round(offline.mode_events[0]['t'] / 0.004))
    assert cmd[k + 1:, 0].max() == 0.0 and cmd[k - 5, 0] > 0.0   # motor 1 off from the switch


def test_isolation_and_switch_are_in_the_bag(graph, offline):
    res, _data = graph
    from mcap_ros2.reader import read_ros2_messages
    got = {'/fault/isolation': [], '/control/mode': []}
    for f in sorted(res.bag.glob('*.mcap')):
        for msg in read_ros2_messages(str(f), topics=list(got)):
            got[msg.channel.topic].append(json.loads(msg.ros_msg.data))
    assert got['/control/mode'] == offline.mode_events
    assert len(got['/fault/isolation']) == len(offline.isolation_events) == 1
    a, b = got['/fault/isolation'][0], offline.isolation_events[0]
    assert a['motors'] == b['motors'] == [1] and a['t_detect'] == b['t_detect']
    assert a['fit'] == pytest.approx(b['fit'], abs=1e-9)
    assert a['effectiveness'] == pytest.approx(b['effectiveness'], abs=1e-9)
