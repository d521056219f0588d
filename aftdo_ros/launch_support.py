"""What ``launch/aftdo.launch.py`` does when a node process exits (no ``launch`` import here).

``ros2 launch`` exits 0 after a ``Shutdown`` event whatever the nodes did; it
exits non-zero only when an exception escapes an event handler (launch's
``LaunchService.run_async`` catches it, logs "Caught exception in launch",
shuts down and returns 1). So the launch file's ``OnProcessExit`` handler of
every node calls :func:`exit_verdict`:

* ``sim_node`` (or ``graph_container``, which holds it) exits 0: the
  scenario is over: shut the launch down
  (``'shutdown'``, the other nodes get SIGINT, the recorder closes its bag);
* any node exits 0 while the launch is shutting down, or a node other than
  ``sim_node`` exits 0 on its own: nothing to do (``'ignore'``);
* any node exits non-zero (a bad parameter, a missing scenario, a crash, a
  signal): :class:`NodeFailed` is raised with the node, the code and the
  reason, so the launch stops and ``ros2 launch`` exits 1.
"""
import json
import os
from pathlib import Path
import signal
from typing import Dict, Optional

END_NODE = 'sim_node'
#: the process of the composed graph (``aftdo_ros.nodes.container``; launch ``compose:=true``)
CONTAINER = 'graph_container'
#: on the container's command line, starts one node's ``--ros-args``
NODE_FLAG = '--node'
EXIT_REASONS = {2: 'bad parameter or scenario',
                3: 'the other nodes were not discovered in time'}


class NodeFailed(RuntimeError):
    """A node of the graph exited with a non-zero code."""


def describe_exit(returncode: int) -> str:
    """Return a short reason for a process exit code (negative: killed by that signal)."""
    if returncode < 0:
        try:
            return f'killed by {signal.Signals(-returncode).name}'
        except ValueError:
            return f'killed by signal {-returncode}'
    return EXIT_REASONS.get(returncode, 'error')


def exit_verdict(name: str, returncode: Optional[int], shutting_down: bool) -> str:
    """Return ``'shutdown'`` or ``'ignore'`` for a node's exit, or raise :class:`NodeFailed`.

    Parameters
    ----------
    name : str
        The node's executable name (``sim_node`` ...).
    returncode : int or None
        Its exit code (None: unknown, treated as a failure).
    shutting_down : bool
        True once the launch is shutting down (the nodes were told to stop).
    """
    if returncode is None or returncode != 0:
        code = 'unknown' if returncode is None else returncode
        why = 'no exit code' if returncode is None else describe_exit(returncode)
        raise NodeFailed(f'{name} exited with code {code} ({why}): stopping the graph')
    if name in (END_NODE, CONTAINER) and not shutting_down:
        return 'shutdown'
    return 'ignore'


def write_run_info(out: str, configurations: Dict[str, str],
                   environ: Optional[Dict[str, str]] = None) -> Path:
    """Write ``OUT/launch.json`` for ``ros2 launch``: the run's ``domain_id`` and ``namespace``.

    The same keys as ``aftdo run`` writes (:mod:`aftdo_ros.launcher`), so that
    ``aftdo fault --run OUT`` finds a graph started either way. The domain is
    the calling shell's ``ROS_DOMAIN_ID`` (0 when unset), as for every node of
    the launch.

    Parameters
    ----------
    out : str
        The launch's ``out`` argument (created when missing).
    configurations : dict
        The launch configurations (argument name -> value).
    environ : dict, optional
        The environment (default ``os.environ``).
    """
    env = os.environ if environ is None else environ
    domain = (env.get('ROS_DOMAIN_ID') or '0').strip() or '0'
    ns = (configurations.get('namespace') or '').strip().strip('/')
    info = {'domain_id': int(domain) if domain.isdigit() else domain,
            'namespace': f'/{ns}' if ns else '', 'launcher': 'ros2 launch',
            'state': 'running'}
    for key in ('mode', 'scenario', 'controller', 'observer'):
        if key in configurations:
            info[key] = configurations[key]
    path = Path(out)
    path.mkdir(parents=True, exist_ok=True)
    tmp = path / 'launch.json.tmp'
    tmp.write_text(json.dumps(info, indent=1))
    os.replace(tmp, path / 'launch.json')
    return path / 'launch.json'
