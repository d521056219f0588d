"""The composed graph's process (aftdo_ros/nodes/container.py): command line, launcher, nodes.

The whole-graph checks of the composed mode (the same messages bit for bit
as separate processes, the same nodes seen from outside) are in
test_graph_lockstep.py; here: the container's command line and how the
launcher builds it, and the five nodes built in one rclpy context from
their own parameter files and overrides.
"""
import pytest

from aftdo_ros import launcher
from aftdo_ros.launch_support import exit_verdict

CONTAINER = launcher.CONTAINER


def test_parse_argv_sections_and_errors():
    from aftdo_ros.nodes.container import parse_argv
    specs = parse_argv(['--node', 'sim_node', '--ros-args', '-p', 'a:=1',
                        '--node', 'observer_node'])
    assert specs == [('sim_node', ['--ros-args', '-p', 'a:=1']), ('observer_node', [])]
    for bad, why in ((['sim_node'], 'expected --node'), (['--node'], 'needs a node name'),
                     (['--node', 'lqr_node'], 'unknown node'),
                     (['--node', 'sim_node', '--node', 'sim_node'], 'twice'),
                     (['--node', 'observer_node'], 'sim_node is required')):
        with pytest.raises(ValueError, match=why):
            parse_argv(bad)


def test_launcher_builds_one_container_with_each_nodes_command_line(tmp_path):
    sep = launcher.Graph(launcher.GraphConfig(scenario='paper_b', out=str(tmp_path / 'a'),
                                              domain_id=60, params={'sim_node': {'hold_s': 1.0}}))
    comp = launcher.Graph(launcher.GraphConfig(scenario='paper_b', out=str(tmp_path / 'a'),
                                               domain_id=60, compose=True,
                                               params={'sim_node': {'hold_s': 1.0}}))
    # the default estimator is shared: estimator_node runs (registry.graph_nodes)
    running = list(launcher.GRAPH_NODES)
    assert 'estimator_node' in running
    assert sep.processes == ['recorder_node'] + running
    assert comp.processes == ['recorder_node', CONTAINER]
    raw = launcher.Graph(launcher.GraphConfig(scenario='paper_b', out=str(tmp_path / 'b'),
                                              domain_id=60, estimator='none'))
    assert raw.processes == ['recorder_node'] + [n for n in launcher.GRAPH_NODES
                                                 if n != 'estimator_node']
    assert comp.lead == CONTAINER and sep.lead == 'sim_node'
    from aftdo_ros.nodes.container import parse_argv
    argv = comp.node_argv(CONTAINER)
    start = argv.index('--node')
    assert argv[start - 1].endswith(CONTAINER) or 'graph_container' in argv[start - 1]
    specs = parse_argv(argv[start:])
    assert [n for n, _a in specs] == running
    for name, args in specs:
        # exactly the arguments the node gets as a process of its own
        assert args == sep.node_argv(name)[-len(args):], name
    assert 'hold_s:=1.0' in dict(specs)['sim_node']
    assert comp.node_argv('recorder_node') == sep.node_argv('recorder_node')
    assert exit_verdict(CONTAINER, 0, shutting_down=False) == 'shutdown'


@pytest.mark.ros
def test_nodes_in_one_context_take_their_own_parameters(tmp_path):
    """Each node of the container reads only its own file and overrides (cli_args)."""
    import rclpy
    from aftdo_ros.core import paths
    from aftdo_ros.nodes.container import node_class
    ctx = rclpy.Context()
    rclpy.init(args=['x', '--ros-args', '-p', 'hold_s:=9.0'], context=ctx)
    made = []
    try:
        cfg = paths.config_dir() / 'nodes'
        sim = node_class('sim_node')(context=ctx, use_global_arguments=False, cli_args=[
            '--ros-args', '--params-file', str(cfg / 'sim_node.yaml'), '-p', 'hold_s:=1.5',
            '-p', 'stats_file:=' + str(tmp_path / 'sim.json'), '-r', '__ns:=/uav1'])
        made.append(sim)
        obs = node_class('observer_node')(context=ctx, use_global_arguments=False, cli_args=[
            '--ros-args', '--params-file', str(cfg / 'observer_node.yaml'),
            '-p', 'input_timeout_s:=3.5', '-r', '__ns:=/uav1'])
        made.append(obs)
        assert sim.get_fully_qualified_name() == '/uav1/sim_node'
        assert obs.get_fully_qualified_name() == '/uav1/observer_node'
        assert sim.get_parameter('hold_s').value == 1.5     # its override, not the global
        assert not obs.has_parameter('hold_s')
        assert obs.input_timeout_s == 3.5
        assert sim.input_timeout_s == 2.0                    # from sim_node.yaml
        assert str(sim.get_parameter('stats_file').value).endswith('sim.json')
        assert obs.get_parameter('stats_file').value == ''
    finally:
        for n in made:
            n.destroy_node()
        rclpy.shutdown(context=ctx)


def test_launcher_leaves_the_without_nodes_out_of_the_container(tmp_path):
    """``aftdo run --compose --without position_node,attitude_node``: one container
    process holding only the nodes that run, each with the outside-node parameters."""
    from aftdo_ros.nodes.container import parse_argv
    cfg = launcher.GraphConfig(scenario='paper_b', controller='aftdo', mode='lockstep',
                               out=str(tmp_path / 'o'), domain_id=42, compose=True,
                               without=['position_node', 'attitude_node'])
    g = launcher.Graph(cfg)
    assert g.processes == ['recorder_node', CONTAINER]
    # the default estimator (shared): estimator_node runs with the nodes that stay
    assert g.names == ['sim_node', 'fault_injector_node', 'estimator_node', 'observer_node',
                       'recorder_node']
    specs = dict(parse_argv(g.node_argv(CONTAINER)[len(launcher.node_command(CONTAINER)):]))
    assert list(specs) == ['sim_node', 'fault_injector_node', 'estimator_node', 'observer_node']
    sim_args = ' '.join(specs['sim_node'])
    assert 'absent_nodes:=' in sim_args and 'position_node' in sim_args
    separate = launcher.Graph(launcher.GraphConfig(
        scenario='paper_b', controller='aftdo', mode='lockstep', out=str(tmp_path / 'p'),
        domain_id=42, without=['position_node', 'attitude_node']))
    assert separate.processes == ['recorder_node', 'sim_node', 'fault_injector_node',
                                  'estimator_node', 'observer_node']
