"""Launch the aftdo_ros node graph on a full ROS 2 install (ros2 launch).

Same graph as ``aftdo run`` (aftdo_ros/launcher.py): the five nodes plus
recorder_node, each with its parameter file from ``share/aftdo_ros/config/nodes``
and the run's structural parameters. Arguments::

    scenario:=paper_b controller:=aftdo observer:=default mode:=lockstep
    seed:=-1 duration:=0.0 estimator:='' out:=aftdo_run record:=true namespace:='' params_file:=''

``params_file``: a ROS parameters file (``/**:`` or node-name keys) applied to
every node after its packaged file and before the launch arguments (which win).
At start the launch writes ``OUT/launch.json`` with the calling shell's
``ROS_DOMAIN_ID`` and the namespace, as ``aftdo run`` does, so that a second
shell reaches the graph with ``aftdo fault --run OUT ...``.

``estimator:=shared`` starts ``estimator_node`` and the controllers and the
observer read its ``estimator/odom``; empty (the default) takes the scenario's
``estimator:`` key for the nodes, but the launch starts ``estimator_node`` only
for ``estimator:=shared``: a scenario with ``estimator: shared`` needs the
argument too (else sim_node reports the graph not ready and exits).

The run ends when sim_node exits 0 (sim time reached the duration): its
``OnProcessExit`` handler then shuts the launch down, which sends SIGINT to
the other nodes (the recorder closes its bag). When any node exits non-zero
(a bad argument, a crash), its handler raises
(``aftdo_ros.launch_support.exit_verdict``): launch logs the node, code and
reason, stops the graph and ``ros2 launch`` exits 1. Whole numbers work for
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

from aftdo_ros.launch_support import exit_verdict, write_run_info

from aftdo_ros.core.registry import (BAG_DIR, CONTROLLERS, ESTIMATOR_NODE, ESTIMATORS,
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
                                           '(empty: the scenario\'s); estimator_node is '
                                           'started for shared')),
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
    shared = PythonExpression(["'", LaunchConfiguration('estimator'), "' == 'shared'"])
    nodes = {}
    for name in GRAPH_NODES:
        params = [os.path.join(params_dir, f'{name}.yaml'),
                  _user_params(os.path.join(params_dir, f'{name}.yaml')), dict(common),
                  {'stats_file': PathJoinSubstitution([out, STATS_DIR, f'{name}.json'])}]
        params.append({'expect_recorder': LaunchConfiguration('record')})
        nodes[name] = Node(package='aftdo_ros', executable=name, name=name, namespace=ns,
                           parameters=params, output='screen', emulate_tty=True,
                           condition=(IfCondition(shared) if name == ESTIMATOR_NODE
                                      else None))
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


def _user_params(packaged):
    """The ``params_file`` argument as a parameters-file entry (``packaged`` when empty).

    An empty argument falls back to the node's packaged file, which is already
    applied, so it changes nothing.
    """
    return PythonExpression(["r'", LaunchConfiguration('params_file'), "' or r'",
                             packaged, "'"])


def _write_run_info(context):
    """Write OUT/launch.json (domain id, namespace) before any node starts."""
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
