"""Launch the aftdo_ros node graph on a full ROS 2 install (ros2 launch).

Same graph as ``aftdo run`` (aftdo_ros/launcher.py): the five nodes plus
recorder_node, each with its parameter file from ``share/aftdo_ros/config/nodes``
and the run's structural parameters. Arguments::

    scenario:=paper_b controller:=aftdo observer:=default mode:=lockstep
    seed:=-1 duration:=0.0 estimator:='' out:=aftdo_run record:=true namespace:=''
    params_file:=''
    without:='' outside_nodes:=-1 compose:=false

``params_file``: a ROS parameters file (``/**:`` or node-name keys) applied to
every node after its packaged file and before the launch arguments (which win).
At start the launch writes ``OUT/launch.json`` with the calling shell's
``ROS_DOMAIN_ID`` and the namespace, as ``aftdo run`` does, so that a second
shell reaches the graph with ``aftdo fault --run OUT ...``.

``estimator:=shared`` (the default: empty is the scenario's ``estimator:``
key, else shared) makes the observer and the controllers read
``estimator/odom``; ``estimator:=none`` makes them read ``sensors/odom`` (the
ablation). The launch starts ``estimator_node`` in every run, unlike ``aftdo
run``, which starts it only with the shared estimator.

``compose:=true`` starts the five graph nodes in one process on one executor
(``graph_container``, ``aftdo_ros.nodes.container``) instead of five: the
same node classes and names, each node with its own parameter files and
overrides on its own ``--node NAME --ros-args ...`` section of the
container's command line; the recorder stays a process of its own.

The run ends when sim_node exits 0 (sim time reached the duration): its
``OnProcessExit`` handler then shuts the launch down, which sends SIGINT to
the other nodes (the recorder closes its bag). When any node exits non-zero
(a bad argument, a crash), its handler raises
(``aftdo_ros.launch_support.exit_verdict``): launch logs the node, code and
reason, stops the graph and ``ros2 launch`` exits 1. ``without:=position_node,
attitude_node`` leaves those nodes out and waits for outside nodes instead
(docs/contract.md; ``aftdo_ros.outside``). Whole numbers work for
``duration`` (``duration:=3``). Set ROS_DOMAIN_ID and
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST in the calling shell.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import (DeclareLaunchArgument, EmitEvent, LogInfo, OpaqueFunction,
                            RegisterEventHandler)
from launch.conditions import IfCondition
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution, PythonExpression
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

from aftdo_ros.launch_support import CONTAINER, exit_verdict, NODE_FLAG, write_run_info

from aftdo_ros.core.registry import (BAG_DIR, CONTROLLERS, DEFAULT_ESTIMATOR, ESTIMATORS,
                                     GRAPH_NODES, MODES, OBSERVERS, STATS_DIR)


def generate_launch_description():
    """Return the launch description of one vehicle's graph."""
    share = get_package_share_directory('aftdo_ros')
    params_dir = os.path.join(share, 'config', 'nodes')
    args = [
        DeclareLaunchArgument('scenario', default_value='paper_b',
                              description='scenario name (config/scenarios) or YAML path'),
        DeclareLaunchArgument('controller', default_value='aftdo',
                              description=', '.join(CONTROLLERS[:-1]) + ' or ' + CONTROLLERS[-1]),
        DeclareLaunchArgument('observer', default_value='default',
                              description=', '.join(OBSERVERS) + ', none or default'),
        DeclareLaunchArgument('mode', default_value='lockstep',
                              description=' or '.join(MODES) + ' (lockstep: sim time)'),
        DeclareLaunchArgument('seed', default_value='-1',
                              description='seed override (-1: the scenario\'s)'),
        DeclareLaunchArgument('duration', default_value='0.0',
                              description='duration override, s (<= 0: the scenario\'s)'),
        DeclareLaunchArgument('estimator', default_value='',
                              description=(' or '.join(ESTIMATORS) + ': the state estimator '
                                           f'(empty: the scenario\'s, else '
                                           f'{DEFAULT_ESTIMATOR})')),
        DeclareLaunchArgument('out', default_value='aftdo_run',
                              description=(f'output folder (bag in OUT/{BAG_DIR}, '
                                           f'stats in OUT/{STATS_DIR})')),
        DeclareLaunchArgument('record', default_value='true',
                              description='start recorder_node'),
        DeclareLaunchArgument('namespace', default_value='',
                              description='vehicle namespace'),
        DeclareLaunchArgument('params_file', default_value='',
                              description='extra ROS parameters file for every node (after '
                                          'the packaged ones; launch arguments win)'),
        DeclareLaunchArgument('without', default_value='',
                              description='comma-separated graph nodes not to start '
                                          '(position_node, attitude_node, observer_node): '
                                          'outside nodes replace them (docs/contract.md)'),
        DeclareLaunchArgument('outside_nodes', default_value='-1',
                              description='outside nodes tick 0 waits for (-1: 1 when '
                                          'without is given, else 0)'),
        DeclareLaunchArgument('compose', default_value='false',
                              description='true: the five graph nodes in one process '
                                          '(graph_container), one executor'),
    ]
    ns = LaunchConfiguration('namespace')
    out = LaunchConfiguration('out')
    lockstep = PythonExpression(["'", LaunchConfiguration('mode'), "' == 'lockstep'"])
    common = {
        'scenario': LaunchConfiguration('scenario'),
        'controller': LaunchConfiguration('controller'),
        'observer': LaunchConfiguration('observer'),
        'mode': LaunchConfiguration('mode'),
        'seed': ParameterValue(LaunchConfiguration('seed'), value_type=int),
        'duration': ParameterValue(LaunchConfiguration('duration'), value_type=float),
        'estimator': ParameterValue(LaunchConfiguration('estimator'), value_type=str),
        'use_sim_time': lockstep,
    }
    # outside nodes (aftdo_ros/outside.py, the same rules as `aftdo run --without`)
    without = LaunchConfiguration('without')
    left_out = ["[n.strip() for n in '", without, "'.split(',') if n.strip()]"]
    n_outside = ["(", LaunchConfiguration('outside_nodes'), " if ",
                 LaunchConfiguration('outside_nodes'), " >= 0 else (1 if "] + left_out + [
                 " else 0))"]
    outside = {
        'absent_nodes': without,
        'ready_markers': ParameterValue(PythonExpression(
            ['4 - len('] + left_out + [') + '] + n_outside), value_type=int),
        'controller_name': PythonExpression(
            ["'external' if {'position_node', 'attitude_node'} <= set("] + left_out
            + [") else ''"]),
    }
    compose = LaunchConfiguration('compose')
    # one process per node unless compose:=true (the container then holds all five)
    separate = ["'", compose, "'.lower() not in ('true', '1')"]
    nodes = {}
    container_args = []
    for name in GRAPH_NODES:
        files = [os.path.join(params_dir, f'{name}.yaml'),
                 _user_params(os.path.join(params_dir, f'{name}.yaml'))]
        params = files + [dict(common),
                          {'stats_file': PathJoinSubstitution([out, STATS_DIR,
                                                               f'{name}.json'])}]
        params.append({'expect_recorder': LaunchConfiguration('record')})
        if name == 'sim_node':
            params.append(outside)
            started = IfCondition(PythonExpression(separate))
        else:
            params.append({'absent_nodes': without})
            started = IfCondition(PythonExpression(["'", name, "' not in "] + left_out
                                                   + [' and '] + separate))
        nodes[name] = Node(package='aftdo_ros', executable=name, name=name, namespace=ns,
                           parameters=params, output='screen', emulate_tty=True,
                           condition=started)
        # on a command line a value is typed as YAML (-p seed:=-1 is an integer)
        raw = dict(common, seed=LaunchConfiguration('seed'),
                   duration=LaunchConfiguration('duration'))
        container_args += _container_section(name, files, [raw] + params[3:], ns)
    nodes[CONTAINER] = Node(package='aftdo_ros', executable=CONTAINER, arguments=container_args,
                            output='screen', emulate_tty=True, condition=IfCondition(compose))
    recorder = Node(package='aftdo_ros', executable='recorder_node', name='recorder_node',
                    namespace=ns, output='screen',
                    parameters=[os.path.join(params_dir, 'recorder_node.yaml'),
                                _user_params(os.path.join(params_dir, 'recorder_node.yaml')),
                                {'output': PathJoinSubstitution([out, BAG_DIR]),
                                 'use_sim_time': lockstep}],
                    condition=IfCondition(LaunchConfiguration('record')))
    handlers = [RegisterEventHandler(OnProcessExit(target_action=action,
                                                   on_exit=_exit_handler(name)))
                for name, action in list(nodes.items()) + [('recorder_node', recorder)]]
    run_info = OpaqueFunction(function=_write_run_info)
    return LaunchDescription(args + [run_info, recorder] + list(nodes.values()) + handlers)


def _check_compose_without(context):
    """Refuse ``compose:=true`` with ``without:=`` (the container holds all five nodes)."""
    composed = context.launch_configurations.get('compose', 'false').lower() in ('true', '1')
    if composed and context.launch_configurations.get('without', '').strip():
        raise RuntimeError('compose:=true holds all five graph nodes: it cannot be combined '
                           'with without:= (use `aftdo run --compose --without ...`)')
    return []


def _container_section(name, files, overrides, ns):
    """Return node ``name``'s section of the container's command line (module docstring).

    ``files``: its parameter files in order; ``overrides``: dicts of
    parameters (values may be substitutions); the namespace is given as
    ``__ns:=/<ns>`` ('' is the root).
    """
    args = [NODE_FLAG, name, '--ros-args']
    for f in files:
        args += ['--params-file', f]
    for group in overrides:
        for key, value in group.items():
            args += ['-p', [f'{key}:=', value]]
    return args + ['-r', ['__ns:=/', ns]]


def _user_params(packaged):
    """The ``params_file`` argument as a parameters-file entry (``packaged`` when empty).

    An empty argument falls back to the node's packaged file, which is already
    applied, so it changes nothing.
    """
    return PythonExpression(["r'", LaunchConfiguration('params_file'), "' or r'",
                             packaged, "'"])


def _write_run_info(context):
    """Check the arguments, then write OUT/launch.json (domain id, namespace) before any node."""
    _check_compose_without(context)
    write_run_info(context.launch_configurations.get('out', 'aftdo_run'),
                   dict(context.launch_configurations))
    return None


def _exit_handler(name):
    """Return the OnProcessExit callback of node ``name`` (see aftdo_ros.launch_support)."""
    def on_exit(event, context):
        verdict = exit_verdict(name, event.returncode, context.is_shutdown)  # raises: exit 1
        if verdict == 'shutdown':
            return [LogInfo(msg=f'{name} finished the scenario: stopping the graph'),
                    EmitEvent(event=Shutdown(reason=f'{name} finished the scenario'))]
        return None
    return on_exit
