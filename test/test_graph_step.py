"""Lockstep graph on the shaped step: the reference shaper runs in position_node as offline.

The ``step`` scenario shortened to 6.2 s (the 3.6 m step at 5 s, 1.2 s of the
shaped move): the published ``control/reference`` is the shaped reference of
``aftdo sim`` bit for bit, and the rotor commands and state equal it to the
odometry round trip (as test_graph_lockstep.py). The graph is the composed one
(``compose=True``, the same messages bit for bit as separate processes,
test_graph_lockstep.py).
"""
import numpy as np
import pytest

from aftdo_ros import launcher

import graph_util

DURATION = 6.2
N_TICKS = 1550
PROBED = ['sim/odom', 'control/motor_cmd', 'control/reference']

pytestmark = pytest.mark.timeout(240)


@pytest.fixture(scope='module')
def graph(tmp_path_factory):
    out = tmp_path_factory.mktemp('step') / 'run'
    cfg = launcher.GraphConfig(scenario='step', controller='pid', mode='lockstep',
                               out=str(out), duration=DURATION,
                               domain_id=graph_util.fresh_domain(), record=False,
                               compose=True)
    return graph_util.run_probed(cfg, PROBED, timeout=200.0)


@pytest.fixture(scope='module')
def offline():
    from aftdo_ros.core.scenario import load_scenario
    from aftdo_ros.core.simulator import simulate
    return simulate(load_scenario('step', duration=DURATION), 'pid')


def test_graph_shapes_the_step_as_offline(graph, offline):
    res, data = graph
    assert res.ok, (res.codes, res.failed)
    stamps, refs = data['control/reference']
    k = stamps // 4_000_000
    assert len(k) == N_TICKS // 5
    p = np.array([[r.pose.position.x, r.pose.position.y, r.pose.position.z] for r in refs])
    np.testing.assert_array_equal(p, offline.pos_ref[k])
    # the shaped move has started and is under way at the end of the run
    assert 0.3 < np.linalg.norm(p[-1, 0:2]) < 3.0
    assert np.array_equal(p[k < 1250], np.tile([0.0, 0.0, 5.0], (int((k < 1250).sum()), 1)))
    cmd_stamps, cmd = data['control/motor_cmd']
    assert len(cmd_stamps) == N_TICKS
    np.testing.assert_allclose(cmd, offline.motor_cmd, rtol=0, atol=1e-6)
    _s, odom = data['sim/odom']
    np.testing.assert_allclose(odom[:, 0:3], offline.pos_true, rtol=0, atol=1e-9)
