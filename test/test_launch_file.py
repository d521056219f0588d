"""launch/aftdo.launch.py without the launch packages (not on PyPI): compile, structure, exits.

The launch file is compiled, then executed against minimal stand-ins of
``launch``, ``launch_ros`` and ``ament_index_python`` that record what it
builds, and its OnProcessExit callbacks are called with fake exit events:
sim_node exiting 0 shuts the launch down, any node exiting non-zero raises
(launch turns an exception in an event handler into exit code 1).
"""
import importlib.util
from pathlib import Path
import py_compile
import sys
import types

import pytest

from aftdo_ros.launch_support import NodeFailed, describe_exit, exit_verdict

ROOT = Path(__file__).resolve().parent.parent
LAUNCH = ROOT / 'launch' / 'aftdo.launch.py'


def test_launch_file_compiles():
    py_compile.compile(str(LAUNCH), doraise=True)


def test_exit_verdicts():
    assert exit_verdict('sim_node', 0, shutting_down=False) == 'shutdown'
    assert exit_verdict('sim_node', 0, shutting_down=True) == 'ignore'
    assert exit_verdict('observer_node', 0, shutting_down=True) == 'ignore'
    with pytest.raises(NodeFailed, match=r'sim_node exited with code 2 \(bad parameter'):
        exit_verdict('sim_node', 2, shutting_down=False)
    with pytest.raises(NodeFailed, match='recorder_node exited with code -9 .killed by SIGKILL'):
        exit_verdict('recorder_node', -9, shutting_down=True)
    with pytest.raises(NodeFailed, match='unknown'):
        exit_verdict('position_node', None, shutting_down=False)
    assert describe_exit(3) == 'the other nodes were not discovered in time'


class _Rec:
    """A stand-in action: keeps its constructor arguments."""

    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


def _fake_modules(share: Path):
    mods = {}

    def mod(name, **attrs):
        m = types.ModuleType(name)
        m.__dict__.update(attrs)
        mods[name] = m
        return m
    kinds = {n: type(n, (_Rec,), {}) for n in (
        'LaunchDescription', 'DeclareLaunchArgument', 'EmitEvent', 'LogInfo',
        'RegisterEventHandler', 'OpaqueFunction', 'IfCondition', 'UnlessCondition',
        'OnProcessExit', 'Shutdown',
        'LaunchConfiguration', 'PathJoinSubstitution', 'PythonExpression', 'Node',
        'ParameterValue')}
    mod('ament_index_python')
    mod('ament_index_python.packages', get_package_share_directory=lambda pkg: str(share))
    mod('launch', LaunchDescription=kinds['LaunchDescription'])
    mod('launch.actions', **{k: kinds[k] for k in ('DeclareLaunchArgument', 'EmitEvent',
                                                   'LogInfo', 'OpaqueFunction',
                                                   'RegisterEventHandler')})
    mod('launch.conditions', IfCondition=kinds['IfCondition'],
        UnlessCondition=kinds['UnlessCondition'])
    mod('launch.event_handlers', OnProcessExit=kinds['OnProcessExit'])
    mod('launch.events', Shutdown=kinds['Shutdown'])
    mod('launch.substitutions', **{k: kinds[k] for k in (
        'LaunchConfiguration', 'PathJoinSubstitution', 'PythonExpression')})
    mod('launch_ros')
    mod('launch_ros.actions', Node=kinds['Node'])
    mod('launch_ros.parameter_descriptions', ParameterValue=kinds['ParameterValue'])
    return mods, kinds


@pytest.fixture()
def description(monkeypatch, tmp_path):
    mods, kinds = _fake_modules(tmp_path)
    for name, m in mods.items():
        monkeypatch.setitem(sys.modules, name, m)
    spec = importlib.util.spec_from_file_location('aftdo_launch_under_test', LAUNCH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.generate_launch_description(), kinds


def test_nodes_named_after_their_executables_and_typed_arguments(description):
    ld, kinds = description
    entities = ld.args[0]
    nodes = [e for e in entities if isinstance(e, kinds['Node'])
             and e.kwargs['executable'] != 'graph_container']
    names = {n.kwargs['executable']: n.kwargs['name'] for n in nodes}
    assert names == {k: k for k in ('sim_node', 'fault_injector_node', 'estimator_node',
                                    'observer_node', 'position_node', 'attitude_node',
                                    'recorder_node')}
    sim = [n for n in nodes if n.kwargs['executable'] == 'sim_node'][0]
    common = next(p for p in sim.kwargs['parameters'] if isinstance(p, dict)
                  and 'scenario' in p)
    assert isinstance(common['duration'], kinds['ParameterValue'])
    assert common['duration'].kwargs['value_type'] is float
    assert common['seed'].kwargs['value_type'] is int
    defaults = {e.args[0]: e.kwargs['default_value'] for e in entities
                if isinstance(e, kinds['DeclareLaunchArgument'])}
    assert defaults['scenario'] == 'paper_b' and defaults['duration'] == '0.0'


def test_params_file_argument_reaches_every_node(description):
    """``params_file:=F`` is a parameters file of every node, after its packaged file and
    before the launch arguments; empty (the default) it falls back to the packaged file."""
    ld, kinds = description
    entities = ld.args[0]
    defaults = {e.args[0]: e.kwargs['default_value'] for e in entities
                if isinstance(e, kinds['DeclareLaunchArgument'])}
    assert defaults['params_file'] == ''
    nodes = [e for e in entities if isinstance(e, kinds['Node'])
             and e.kwargs['executable'] != 'graph_container']   # its own: compose test
    assert len(nodes) == 7
    for node in nodes:
        params = node.kwargs['parameters']
        packaged = params[0]
        assert packaged.endswith(f"{node.kwargs['executable']}.yaml")
        user = params[1]
        assert isinstance(user, kinds['PythonExpression'])
        parts = user.args[0]
        config = [x for x in parts if isinstance(x, kinds['LaunchConfiguration'])]
        assert [c.args[0] for c in config] == ['params_file']

        # the expression launch evaluates: the user's file, else the packaged one
        def evaluate(value):
            return eval(''.join(value if isinstance(x, kinds['LaunchConfiguration']) else x
                                for x in parts))
        assert evaluate('/tmp/mine.yaml') == '/tmp/mine.yaml'
        assert evaluate('') == packaged
        assert all(isinstance(q, dict) for q in params[2:])   # launch arguments win


def test_launch_writes_the_run_info_for_aftdo_fault(description, tmp_path, monkeypatch):
    """Before the nodes start, the launch writes OUT/launch.json with the shell's domain and
    the namespace, which ``aftdo fault --run OUT`` reads."""
    ld, kinds = description
    entities = ld.args[0]
    opaque = [e for e in entities if isinstance(e, kinds['OpaqueFunction'])]
    assert len(opaque) == 1
    first_node = min(i for i, e in enumerate(entities) if isinstance(e, kinds['Node']))
    assert entities.index(opaque[0]) < first_node

    class Context:
        launch_configurations = {'out': str(tmp_path / 'run1'), 'namespace': 'uav2',
                                 'mode': 'realtime', 'scenario': 'paper_b'}
    monkeypatch.setenv('ROS_DOMAIN_ID', '37')
    opaque[0].kwargs['function'](Context())
    from aftdo_ros.commands.target import read_run_info, resolve_target
    info = read_run_info(tmp_path / 'run1')
    assert info['domain_id'] == 37 and info['namespace'] == '/uav2'
    import argparse
    args = argparse.Namespace(run=str(tmp_path / 'run1'), domain_id=None, namespace=None)
    assert resolve_target(args) == (37, '/uav2')


def test_exit_handlers_shut_down_on_success_and_fail_loudly(description):
    ld, kinds = description
    handlers = {}
    for e in ld.args[0]:
        if isinstance(e, kinds['RegisterEventHandler']):
            h = e.args[0]
            handlers[h.kwargs['target_action'].kwargs['executable']] = h.kwargs['on_exit']
    assert len(handlers) == 8

    class Event:
        def __init__(self, code):
            self.returncode = code

    class Context:
        def __init__(self, down):
            self.is_shutdown = down
    for lead in ('sim_node', 'graph_container'):
        out = handlers[lead](Event(0), Context(False))
        emits = [a for a in out if isinstance(a, kinds['EmitEvent'])]
        assert len(emits) == 1 and isinstance(emits[0].kwargs['event'], kinds['Shutdown'])
    assert handlers['observer_node'](Event(0), Context(True)) is None
    for name, fn in handlers.items():
        with pytest.raises(NodeFailed, match=name):
            fn(Event(2), Context(False))


def test_aftdo_run_names_each_failed_node_and_its_error(tmp_path):
    from aftdo_ros.launcher import failure_reasons
    logs = tmp_path / 'logs'
    logs.mkdir()
    (logs / 'sim_node.log').write_text('[INFO] x\nerror: parameter executor: \'bogus\' is '
                                       'not one of events, single\n')
    (logs / 'observer_node.log').write_text('[INFO] started\n[INFO] still going\n')
    (logs / 'position_node.log').write_text('fine\n')
    got = failure_reasons(tmp_path, {'sim_node': 2, 'observer_node': -9, 'position_node': 0,
                                     'attitude_node': None})
    assert got == {
        'sim_node': "exit 2 (bad parameter or scenario): error: parameter executor: 'bogus' "
                    'is not one of events, single',
        'observer_node': 'exit -9 (killed by SIGKILL): [INFO] still going',
        'attitude_node': 'did not exit'}


def _text(arg, kinds):
    """A command-line argument of the stand-in launch: str, or a list of parts."""
    if isinstance(arg, list):
        return ''.join(_text(a, kinds) for a in arg)
    if isinstance(arg, kinds['LaunchConfiguration']):
        return '$' + arg.args[0]
    if isinstance(arg, kinds['PathJoinSubstitution']):
        return '/'.join(_text(a, kinds) for a in arg.args[0])
    if isinstance(arg, kinds['PythonExpression']):
        return '$expr'
    return str(arg)


def test_compose_argument_one_container_or_five_processes(description):
    ld, kinds = description
    entities = ld.args[0]
    defaults = {e.args[0]: e.kwargs['default_value'] for e in entities
                if isinstance(e, kinds['DeclareLaunchArgument'])}
    assert defaults['compose'] == 'false'
    nodes = {e.kwargs['executable']: e for e in entities if isinstance(e, kinds['Node'])}
    container = nodes['graph_container']
    assert isinstance(container.kwargs['condition'], kinds['IfCondition'])
    assert container.kwargs['condition'].args[0].args[0] == 'compose'

    def started(name, **config):
        # evaluate the node's condition as launch would: IfCondition(PythonExpression)
        cond = nodes[name].kwargs['condition']
        assert isinstance(cond, kinds['IfCondition']), name
        parts = cond.args[0].args[0]
        assert isinstance(cond.args[0], kinds['PythonExpression']), name
        text = ''.join(config[x.args[0]] if isinstance(x, kinds['LaunchConfiguration'])
                       else x for x in parts)
        return eval(text)

    for name in ('sim_node', 'fault_injector_node', 'estimator_node', 'observer_node',
                 'position_node', 'attitude_node'):
        # one process per node unless composed (then the container holds it)
        assert started(name, compose='false', without='')
        assert not started(name, compose='true', without='')
        assert not started(name, compose='True', without='')
    # a node left out (without:=) is not started; the others are
    assert not started('position_node', compose='false', without='position_node')
    assert started('attitude_node', compose='false', without='position_node')
    assert started('sim_node', compose='false', without='position_node,attitude_node')
    assert 'condition' not in nodes['recorder_node'].kwargs or isinstance(
        nodes['recorder_node'].kwargs['condition'], kinds['IfCondition'])
    # the container's command line: one section per node, each with the node's own
    # parameter file and overrides (parsed by the container itself)
    from aftdo_ros.nodes.container import parse_argv
    argv = [_text(a, kinds) for a in container.kwargs['arguments']]
    specs = dict(parse_argv(argv))
    assert list(specs) == ['sim_node', 'fault_injector_node', 'estimator_node',
                           'observer_node', 'position_node', 'attitude_node']
    for name, args in specs.items():
        assert args[:3] == ['--ros-args', '--params-file', str(Path(args[2]))]
        assert args[2].endswith(f'config/nodes/{name}.yaml')
        # then the params_file argument's file (or the packaged one again), as a process
        assert args[3:5] == ['--params-file', '$expr']
        assert f'stats_file:=$out/stats/{name}.json' in args
        assert 'scenario:=$scenario' in args and 'seed:=$seed' in args
        assert 'use_sim_time:=$expr' in args and 'expect_recorder:=$record' in args
        assert args[-2:] == ['-r', '__ns:=/$namespace']


def test_launch_refuses_compose_with_nodes_left_out(description, tmp_path):
    """compose:=true starts all five nodes in the container, so without:= is refused
    before anything is written or started."""
    ld, kinds = description
    opaque = [e for e in ld.args[0] if isinstance(e, kinds['OpaqueFunction'])][0]

    class Context:
        launch_configurations = {'out': str(tmp_path / 'run2'), 'compose': 'true',
                                 'without': 'position_node'}
    with pytest.raises(RuntimeError, match='without'):
        opaque.kwargs['function'](Context())
    assert not (tmp_path / 'run2').exists()
