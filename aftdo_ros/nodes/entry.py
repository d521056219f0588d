"""Console entry points of the node executables (``ros2 run aftdo_ros sim_node`` ...).

A node's module imports rclpy and numpy, which takes seconds on a loaded
machine; a SIGINT or SIGTERM in that time would end the process with the
signal's default action (exit -15, no stats, no bag). The entry points here
import nothing heavy: they catch both signals first, then import the node's
module and run it. A stop requested before the node exists ends the process
with exit code 0 without starting the node; one requested while
:func:`aftdo_ros.nodes.process.run` sets up is seen by its loop
(:func:`stop_requested`). The aftdo launcher starts nodes with both signals
blocked (:func:`aftdo_ros.launcher.spawn`), so even a stop sent while the
interpreter starts is kept until these handlers take it. Once the node's
``main`` returned, both are ignored: the interpreter's exit resets the
signals Python handles to their default action while DDS threads still run,
and a second signal during that teardown would turn a clean exit into -15 (the
launcher still ends a stuck process with SIGKILL).
"""
import importlib
import signal
import sys

from aftdo_ros.core.registry import GRAPH_NODES, RECORDER_NODE

NODES = tuple(GRAPH_NODES) + (RECORDER_NODE,)
#: the composed process of the five graph nodes (:mod:`aftdo_ros.nodes.container`)
CONTAINER = 'graph_container'
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)

_requested = {'stop': False}


def _on_signal(_signum, _frame) -> None:
    _requested['stop'] = True


def stop_requested() -> bool:
    """True once SIGINT or SIGTERM arrived through these handlers."""
    return _requested['stop']


def main(name: str) -> int:
    """Catch SIGINT/SIGTERM, import node module ``name`` and return its ``main()``."""
    if name not in NODES + (CONTAINER,):
        raise ValueError(f'unknown node {name!r} (one of {", ".join(NODES)})')
    signal.signal(signal.SIGINT, _on_signal)
    signal.signal(signal.SIGTERM, _on_signal)
    # the aftdo launcher starts nodes with both blocked: a stop sent before this
    # point is pending and is taken by the handlers now
    signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)
    module = importlib.import_module(
        'aftdo_ros.nodes.' + ('container' if name == CONTAINER else name))
    if stop_requested():
        return 0
    code = int(module.main() or 0)
    # the interpreter's exit resets Python-handled signals to their default
    # action while DDS threads still run, and a second stop would end a clean
    # exit with -15: from here both are ignored (Python leaves SIG_IGN alone;
    # a mask would cover only this thread), SIGKILL still ends the process
    for sig in STOP_SIGNALS:
        signal.signal(sig, signal.SIG_IGN)
    return code


def _entry(name: str):
    def run() -> int:
        sys.exit(main(name))
    run.__name__ = name
    run.__doc__ = f'Console script ``{name}``.'
    return run


sim_node = _entry('sim_node')
fault_injector_node = _entry('fault_injector_node')
estimator_node = _entry('estimator_node')
observer_node = _entry('observer_node')
position_node = _entry('position_node')
attitude_node = _entry('attitude_node')
graph_container = _entry(CONTAINER)
recorder_node = _entry('recorder_node')
