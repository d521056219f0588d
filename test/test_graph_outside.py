"""Your own controller in the loop: examples/pd_controller_node.py flies paper_b.

``--without position_node,attitude_node`` (``GraphConfig.without``): the rest
of the graph starts and tick 0 waits for the outside node's ``run/ready``
marker (docs/contract.md); the example node, a separate process importing
nothing from aftdo_ros, then flies the whole of paper_b in lockstep (faults at
8.5 s included) without a loss of control, and a shorter realtime run. Its
bag goes through the analysis and the comparison report like any family,
labelled ``external``.
"""
import json
import os
from pathlib import Path
import signal
import subprocess
import sys

import pytest

from aftdo_ros import launcher, outside
from aftdo_ros.core.errors import ConfigError
import graph_util
from graph_util import iter_mcap

pytestmark = [pytest.mark.ros]

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = ROOT / 'examples' / 'pd_controller_node.py'
WITHOUT = ['position_node', 'attitude_node']


def test_outside_rules():
    assert outside.parse_without('position_node, attitude_node,') == tuple(WITHOUT)
    with pytest.raises(ConfigError, match='sim_node'):
        outside.parse_without('sim_node')
    assert outside.ready_markers(()) == 4
    assert outside.ready_markers(tuple(WITHOUT)) == 3            # injector, observer, 1 outside
    assert outside.ready_markers(tuple(WITHOUT), outside_nodes=2) == 4
    assert outside.controller_name(tuple(WITHOUT), 'aftdo') == 'external'
    assert outside.controller_name(('attitude_node',), 'aftdo') == 'aftdo'
    assert outside.controller_name((), 'pid', 'mine') == 'mine'


def test_launcher_leaves_the_nodes_out_and_tells_sim_node(tmp_path):
    cfg = launcher.GraphConfig(scenario='paper_b', out=str(tmp_path / 'r'), without=WITHOUT,
                               domain_id=7)
    graph = launcher.Graph(cfg)
    # the default shared estimator runs its node; with estimator none it is left out
    assert graph.names == ['sim_node', 'fault_injector_node', 'estimator_node',
                           'observer_node', 'recorder_node']
    assert launcher.Graph(launcher.GraphConfig(
        scenario='paper_b', out=str(tmp_path / 'n'), without=WITHOUT, domain_id=7,
        estimator='none')).names == ['sim_node', 'fault_injector_node', 'observer_node',
                                     'recorder_node']
    sim = ' '.join(graph.node_argv('sim_node'))
    assert 'ready_markers:=3' in sim and 'controller_name:=external' in sim
    assert 'absent_nodes:=position_node,attitude_node' in ' '.join(
        graph.node_argv('observer_node'))
    with pytest.raises(ConfigError, match='without'):
        launcher.Graph(launcher.GraphConfig(scenario='paper_b', without=['recorder_node']))


def test_launch_file_expressions_follow_the_same_rules():
    """The launch file's PythonExpressions, evaluated as launch would, for two values."""
    text = (ROOT / 'launch' / 'aftdo.launch.py').read_text()
    assert "DeclareLaunchArgument('without'" in text
    for value, started, markers, name in (('', True, 4, ''),
                                          ('position_node,attitude_node', False, 3,
                                           'external')):
        left_out = f"[n.strip() for n in '{value}'.split(',') if n.strip()]"
        n_outside = f'(-1 if -1 >= 0 else (1 if {left_out} else 0))'
        assert eval(f'4 - len({left_out}) + {n_outside}') == markers
        assert eval(f"'position_node' not in {left_out}") is started
        assert eval(f"'external' if {{'position_node', 'attitude_node'}} <= set({left_out}) "
                    "else ''") == name


def _fly(tmp_path, mode: str, duration: float, timeout: float, compose: bool = False):
    """Run paper_b without the controller nodes, the example node in their place
    (``compose``: the graph's other nodes in one process)."""
    dom = graph_util.fresh_domain()
    cfg = launcher.GraphConfig(scenario='paper_b', mode=mode, out=str(tmp_path / mode),
                               duration=duration, domain_id=dom, without=WITHOUT,
                               compose=compose)
    graph = launcher.Graph(cfg)
    env = dict(os.environ, ROS_DOMAIN_ID=str(dom), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               FASTDDS_BUILTIN_TRANSPORTS='UDPv4', PYTHONUNBUFFERED='1')
    log = open(tmp_path / f'pd_{mode}.log', 'wb')
    ext = None
    try:
        graph.start()
        ext = subprocess.Popen([sys.executable, str(EXAMPLE)], env=env, stdout=log,
                               stderr=subprocess.STDOUT)
        ok = graph.wait(timeout=timeout)
    finally:
        graph.stop()
        if ext is not None:
            ext.send_signal(signal.SIGINT)
            try:
                ext.wait(10)
            except subprocess.TimeoutExpired:
                ext.kill()
                ext.wait()
        log.close()
    assert ok, (graph.failed, (tmp_path / f'pd_{mode}.log').read_text()[-2000:])
    assert b'run/ready marker created' in (tmp_path / f'pd_{mode}.log').read_bytes()
    return graph


def _check_flight(graph, duration: float):
    from aftdo_ros.analysis.rundata import load_run
    from aftdo_ros.core.metrics import compute_metrics
    sim = graph.stats()['sim_node']
    assert sim['loss_of_control'] is None
    assert sim['ticks'] == int(round(duration * 250))
    # the left-out nodes did not run (no process, no node in the container, no stats)
    assert 'position_node' not in graph.procs and 'attitude_node' not in graph.procs
    if launcher.CONTAINER in graph.procs:
        argv = graph.node_argv(launcher.CONTAINER)
        assert 'position_node' not in argv and 'attitude_node' not in argv
        assert 'sim_node' in argv
    assert 'position_node' not in graph.stats() and 'attitude_node' not in graph.stats()
    bag = graph.out / 'bag'
    info = json.loads(next(m.data for n, _s, _l, m in iter_mcap(bag, ['/run/info'])
                           if n == '/run/info'))
    assert info['controller'] == 'external'
    run = load_run(bag)
    m = compute_metrics(run)
    assert m['controller'] == 'external' and not m['loss_of_control']
    return run, m


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_example_controller_flies_paper_b_lockstep_and_is_reported(tmp_path):
    graph = _fly(tmp_path, 'lockstep', 20.0, timeout=800.0, compose=True)
    run, m = _check_flight(graph, 20.0)
    # it holds the hover point through the 8.5 s faults: within 0.5 m over the last 5 s
    import numpy as np
    late = run.t >= 15.0
    err = np.abs(run.pos_true[late] - run.pos_ref[late]).max()
    assert err < 0.5, err
    # the comparison report takes it like any family: a row of its own
    from aftdo_ros.analysis.report import write_report
    text = write_report([run], tmp_path / 'report').read_text()
    rows = [line for line in text.splitlines() if line.startswith('| ')
            and '| external |' in line]
    assert rows, text[:3000]


@pytest.mark.slow
@pytest.mark.timeout(600)
@pytest.mark.realtime
def test_example_controller_flies_paper_b_realtime(tmp_path):
    graph = _fly(tmp_path, 'realtime', 6.0, timeout=400.0)
    _check_flight(graph, 6.0)
    # realtime: the plant's clock ran on the wall clock (a factor, however loaded the machine)
    assert graph.stats()['sim_node'].get('real_time_factor') is not None
