"""graph_container: the five pipeline nodes in one process on one executor (composition).

``aftdo run --compose`` (and the launch file's ``compose:=true``) starts this
process instead of five node processes. It builds the same node classes
(:class:`~aftdo_ros.nodes.sim_node.SimNode`, ...) under the same names, each
from its own command line (``--ros-args --params-file config/nodes/<node>.yaml
-p key:=value -r __ns:=...``, given to ``rclpy.node.Node`` as ``cli_args``
with ``use_global_arguments=False``), so every node takes only its own
parameter file and overrides and every outside tool (``ros2 node list``,
``ros2 param``, ``ros2 topic``, the recorder) sees the same nodes, parameters
and topics as with separate processes. The five nodes share one rclpy
context (one DDS participant) and one executor: a message between two of
them is still published and taken through DDS (rclpy has no intra-process
path), but stays in the process (no loopback socket, no other interpreter
woken up, no scheduler hop between processes).

Command line::

    graph_container --node sim_node --ros-args ... --node fault_injector_node --ros-args ...

Sim time: one ``/clock`` subscription (``sim_node``'s) sets every node's
clock (:func:`share_sim_clock`).

Loop: ``spin_once`` of the shared executor (at most 20 ms) until
:data:`STEP_S` of wall time went by since the last turn, then every node's
``run_step`` (:class:`~aftdo_ros.nodes.process.RunHooks`: its wall-clock
deadline checks, which a node process makes after each ``spin_once``),
until ``sim_node`` is done or SIGINT/SIGTERM arrives. With
``AFTDO_CONTAINER_LOOP=every`` every ``spin_once`` is followed by every
node's ``run_step``, as in a node process (the baseline of
``aftdo bench graph --profile``). A node other than ``sim_node`` that is
done (an error) is closed and taken out; the others go on. At the end every
node is closed (``sim_node`` first: its final stats and last tick; then the
others, each flushing to the recorder) and destroyed. The exit code is the
first non-zero exit code of a node (in the order given), else 0; each
node's own code is in its stats file. Signals, the launcher's death and the
bounded teardown are handled as in :func:`aftdo_ros.nodes.process.run`.
"""
import faulthandler
import importlib
import os
import signal
import sys
import time
from typing import List, Sequence, Tuple

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.signals import SignalHandlerOptions

from aftdo_ros.launch_support import NODE_FLAG
from aftdo_ros.nodes import entry, process

#: node name -> (module, class) of the composable graph nodes
NODE_CLASSES = {
    'sim_node': ('aftdo_ros.nodes.sim_node', 'SimNode'),
    'fault_injector_node': ('aftdo_ros.nodes.fault_injector_node', 'FaultInjectorNode'),
    'estimator_node': ('aftdo_ros.nodes.estimator_node', 'EstimatorNode'),
    'observer_node': ('aftdo_ros.nodes.observer_node', 'ObserverNode'),
    'position_node': ('aftdo_ros.nodes.position_node', 'PositionNode'),
    'attitude_node': ('aftdo_ros.nodes.attitude_node', 'AttitudeNode'),
}
#: the node whose end ends the container (the plant: sim time reached the duration)
LEAD_NODE = 'sim_node'
#: wall s between two turns of every node's run_step (its deadline checks)
STEP_S = 0.005
#: environment variable choosing the loop: ``every`` (run_step after every spin_once)
LOOP_ENV = 'AFTDO_CONTAINER_LOOP'
#: environment variable: ``own`` keeps one ``/clock`` subscription per node (share_sim_clock)
CLOCK_ENV = 'AFTDO_CONTAINER_CLOCK'


def parse_argv(argv: Sequence[str]) -> List[Tuple[str, List[str]]]:
    """Split the container's arguments into ``[(node name, its cli_args), ...]``.

    Raises
    ------
    ValueError
        On an unknown node, a node given twice, arguments before the first
        ``--node``, or no ``sim_node``.
    """
    specs: List[Tuple[str, List[str]]] = []
    argv = list(argv)
    if argv and argv[0] != NODE_FLAG:
        raise ValueError(f'graph_container: expected {NODE_FLAG} NAME first, got {argv[0]!r}')
    i = 0
    while i < len(argv):
        if argv[i] != NODE_FLAG or i + 1 >= len(argv):
            raise ValueError(f'graph_container: {NODE_FLAG} needs a node name')
        name = argv[i + 1]
        if name not in NODE_CLASSES:
            raise ValueError(f'graph_container: unknown node {name!r} '
                             f'(one of {", ".join(NODE_CLASSES)})')
        if any(n == name for n, _a in specs):
            raise ValueError(f'graph_container: node {name!r} given twice')
        j = i + 2
        while j < len(argv) and argv[j] != NODE_FLAG:
            j += 1
        specs.append((name, argv[i + 2:j]))
        i = j
    if LEAD_NODE not in [n for n, _a in specs]:
        raise ValueError(f'graph_container: {LEAD_NODE} is required')
    return specs


def node_class(name: str):
    """Return the node class of graph node ``name``."""
    module, cls = NODE_CLASSES[name]
    return getattr(importlib.import_module(module), cls)


def container_argv(node_argvs: Sequence[Tuple[str, Sequence[str]]]) -> List[str]:
    """Return the container's arguments from ``[(name, ['--ros-args', ...]), ...]``."""
    out: List[str] = []
    for name, args in node_argvs:
        out += [NODE_FLAG, name] + list(args)
    return out


def share_sim_clock(lead, nodes) -> int:
    """Drive every node's ROS clock from ``lead``'s ``/clock`` subscription; return how many.

    Each rclpy node with ``use_sim_time`` subscribes to ``/clock`` on its own
    (its ``TimeSource``): five nodes in one process took five ``/clock``
    messages per lockstep tick, a third of the executor's callbacks. Here the
    time source of every other node with sim time active is detached from its
    node (its subscription destroyed) and the node's clock is attached to the
    lead's time source, which sets every attached clock from one message. The
    nodes keep their ``use_sim_time`` parameter (true, as outside tools see
    it) and their clocks read the same sim time. Set ``AFTDO_CONTAINER_CLOCK=own``
    to keep one subscription per node (the baseline of ``aftdo bench graph
    --profile --ablate``).
    """
    if os.environ.get(CLOCK_ENV, '') == 'own':
        return 0
    source = getattr(lead, '_time_source', None)
    if source is None or not source.ros_time_is_active:
        return 0
    shared = 0
    for node in nodes:
        own = getattr(node, '_time_source', None)
        if node is lead or own is None or not own.ros_time_is_active:
            continue
        own.detach_node()
        source.attach_clock(node.get_clock())
        shared += 1
    return shared


def _close(node) -> None:
    """The node's own cleanup (:meth:`RunHooks.run_close`), never raising."""
    try:
        node.run_close()
    except Exception as exc:  # noqa: BLE001 - one node's cleanup must not skip the others'
        print(f'[{node.get_name()}] error while closing: {exc!r}', file=sys.stderr, flush=True)


def run_composed(specs: Sequence[Tuple[str, List[str]]]) -> int:
    """Build the nodes of ``specs`` in this process, spin them on one executor, return a code.

    See the module docstring. ``specs`` as returned by :func:`parse_argv`.
    """
    stop = {'flag': False}

    def request_stop(signum, _frame) -> None:
        stop['flag'] = True

    rclpy.init(args=[sys.argv[0]], signal_handler_options=SignalHandlerOptions.NO)
    old_int = signal.signal(signal.SIGINT, request_stop)
    old_term = signal.signal(signal.SIGTERM, request_stop)
    stop['flag'] = stop['flag'] or entry.stop_requested()
    process.die_with_parent(signal.SIGTERM)
    nodes = []
    live = []
    code = 0
    try:
        for name, cli_args in specs:
            cls = node_class(name)
            try:
                nodes.append(cls(cli_args=list(cli_args), use_global_arguments=False))
            except cls.run_errors as exc:
                print(f'[{name}] error: {exc}', file=sys.stderr, flush=True)
                code = 2
                break
        if code == 0:
            lead = next(n for n in nodes if n.get_name() == LEAD_NODE)
            process.log_udp_buffers(lead)
            share_sim_clock(lead, nodes)
            executor = process.make_executor(lead.executor_kind)
            for node in nodes:
                executor.add_node(node)
            for node in nodes:
                node.run_start()
            live = list(nodes)

            def steps() -> bool:
                for node in live:
                    node.run_step()
                for node in [n for n in live if n.done and n is not lead]:
                    # a node that ended itself (its own error): out of the loop, closed
                    live.remove(node)
                    executor.remove_node(node)
                    _close(node)
                return lead.done or stop['flag'] or not rclpy.ok()

            spin_s = min(n.run_spin_s for n in nodes)
            every = 0.0 if os.environ.get(LOOP_ENV, '') == 'every' else STEP_S
            last = time.monotonic()
            while not steps():
                while True:
                    executor.spin_once(timeout_sec=spin_s)
                    now = time.monotonic()
                    if now - last >= every or lead.done or stop['flag']:
                        last = now
                        break
            for node in live:
                node.run_drain(executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        # the plant first (its final stats, its last tick acked), then the consumers
        for node in sorted(live, key=lambda n: n.get_name() != LEAD_NODE):
            _close(node)
        for node in nodes:
            if node.exit_code and not code:
                code = int(node.exit_code)
        process.bound_teardown()
        faulthandler.dump_traceback_later(process.TEARDOWN_REPORT_S, exit=False)
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
        faulthandler.cancel_dump_traceback_later()
        signal.signal(signal.SIGINT, old_int)
        signal.signal(signal.SIGTERM, old_term)
    return process.end_process(code)


def main(args=None) -> int:
    """Console script ``graph_container`` (arguments: see the module docstring)."""
    argv = sys.argv[1:] if args is None else list(args)
    try:
        specs = parse_argv(argv)
    except ValueError as exc:
        print(f'error: {exc}', file=sys.stderr, flush=True)
        return 2
    return run_composed(specs)
