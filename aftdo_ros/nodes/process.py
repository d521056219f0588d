"""Process lifetime of a node executable: signals, executor, the spin loop, the exit.

Nothing here is part of a node: a node class assumes nothing about the
process it lives in (several nodes may share one process and one executor,
ROS 2 composition). What a console script's process does around its node:

* :func:`run`: the Jazzy shutdown pattern with an ``EventsExecutor``
  ``spin_once`` loop (``SingleThreadedExecutor`` when the node's
  ``executor`` parameter or ``AFTDO_EXECUTOR`` says ``single``,
  :func:`make_executor`), SIGINT and SIGTERM both ending the loop so the
  process exits 0 without a traceback; what it asks of the node around each
  spin is :class:`RunHooks`.
* Under the aftdo launcher (``$AFTDO_PARENT_PID``): die with it
  (:func:`die_with_parent`, ``prctl``), bound the DDS teardown once it died
  (:func:`bound_teardown`, ``setitimer``), dump the stacks of a teardown that
  hangs (``faulthandler``) and leave at once (:func:`end_process`).
"""
import ctypes
import faulthandler
import os
import signal
import sys
from typing import Callable

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.signals import SignalHandlerOptions

from aftdo_ros import udp_buffers
from aftdo_ros.nodes import entry


class RunHooks:
    """What :func:`run` asks of a node (defaults: a graph node, :mod:`aftdo_ros.nodes.graph_node`).

    Class attributes ``run_errors`` (exceptions that end the run with exit code 2
    and a one-line message instead of a traceback) and ``run_error_prefix`` (the
    message's prefix), and the methods below.
    """

    run_errors = (ValueError, ParameterException)   # ConfigError, bad parameters
    run_error_prefix = ''
    run_spin_s = 0.02

    def run_start(self) -> None:
        """Called once the node is in its executor, before the first spin."""

    def run_step(self) -> None:
        """Called after every ``spin_once``."""
        self.check_ready()
        self.check_epoch()
        self.poll()

    def run_drain(self, executor) -> None:
        """Called after the loop ended (a stop signal or ``done``)."""

    def run_close(self) -> None:
        """Called last, before ``destroy_node`` (even after an error)."""
        # the last messages (a finished run's final tick, a stopped node's last
        # /diagnostics) wait up to 1 s to be acked: the launcher stops the recorder
        # after the graph nodes, and 0.2 s lost a stopped node's last two reports
        # on a loaded machine; nobody is waited for when the launcher died (flush)
        self.flush(1.0)
        self._closed = True     # the final stats: what the node did is all written
        self.write_stats()


PARENT_PID_ENV = 'AFTDO_PARENT_PID'
PR_SET_PDEATHSIG = 1   # linux/prctl.h


def die_with_parent(sig: int = signal.SIGTERM) -> bool:
    """Have the kernel send ``sig`` to this process when its launcher dies.

    Linux ``prctl(PR_SET_PDEATHSIG)`` through ctypes, armed only when the
    launcher said who it is (``$AFTDO_PARENT_PID``, set by
    :mod:`aftdo_ros.launcher`). A launcher that died before this call (the
    process already re-parented) is caught by comparing ``getppid()`` with it:
    the signal is then sent at once. Call after the signal handlers are
    installed, so ``sig`` ends the node the clean way (stats written, bag
    closed). Returns True when armed.
    """
    want = os.environ.get(PARENT_PID_ENV, '')
    if not want.isdigit():
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, int(sig), 0, 0, 0)
    except (OSError, AttributeError):
        return False   # not Linux: the launcher's own stop is the only way out
    if os.getppid() != int(want):
        os.kill(os.getpid(), sig)
    return True


def launcher_died() -> bool:
    """True when this node was started by the aftdo launcher and that launcher is gone."""
    want = os.environ.get(PARENT_PID_ENV, '')
    return want.isdigit() and os.getppid() != int(want)


def end_process(code: int) -> int:
    """When the launcher died, end the process now with ``code``; else return it.

    Called after the node's own cleanup (stats written, bag closed, node
    destroyed, rclpy shut down). The interpreter's teardown after that (module
    and DDS finalizers) took seconds on a loaded machine, which a node whose
    launcher died (``die_with_parent``) should not spend, so such a node
    flushes stdout/stderr and leaves with ``os._exit``. With the launcher
    alive the normal exit runs: it deletes the DDS participant, so the node's
    endpoints leave the graph at once instead of lingering as matched ghosts
    until their lease expires (which let a next run's readiness handshake
    count them).
    """
    if not launcher_died():
        # the launcher is alive: the normal exit, whose teardown deletes the DDS
        # participant (its endpoints leave the graph at once, no ghost until lease expiry)
        return code
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(int(code))


#: wall s the DDS teardown (destroy_node, rclpy shutdown) may take once the launcher died
TEARDOWN_GRACE_S = 0.5


#: wall s after the node's own cleanup after which a still running teardown dumps
#: the stacks of every thread into the node's log (faulthandler; the process goes on)
TEARDOWN_REPORT_S = 5.0


def bound_teardown(seconds: float = TEARDOWN_GRACE_S) -> bool:
    """When the launcher died, have the kernel end this process ``seconds`` wall s from now.

    Armed by :func:`run` after the node's own cleanup (stats written, bag
    closed), before the DDS teardown: a participant's deletion waits on peers
    (acks, shared-memory ports) that are all dying with the launcher, which a
    loaded machine stretched to seconds. ``setitimer(ITIMER_REAL)`` with
    ``SIGALRM`` at its default action ends the process in the kernel even
    while a C++ call holds the GIL (exit status: killed by SIGALRM; nobody is
    left to read it). With the launcher alive nothing is armed. Returns True
    when armed.
    """
    if not launcher_died():
        return False
    signal.signal(signal.SIGALRM, signal.SIG_DFL)
    signal.setitimer(signal.ITIMER_REAL, max(float(seconds), 1e-3))
    return True


def make_executor(kind: str):
    """Return a fresh executor: ``events`` (rclpy's EventsExecutor, falling back to the
    single-threaded one where the experimental API is missing) or ``single``."""
    if kind == 'events':
        try:
            from rclpy.experimental import EventsExecutor  # experimental: may be missing
            return EventsExecutor()
        except Exception:  # noqa: BLE001 - pragma: no cover - experimental API missing
            pass
    return rclpy.executors.SingleThreadedExecutor()


def log_udp_buffers(node) -> None:
    """Enlarge the receive buffers of the process's UDP sockets (:mod:`aftdo_ros.udp_buffers`,
    once its DDS participant exists) and log what was set."""
    done = udp_buffers.enlarge()
    node.get_logger().info(f'UDP receive buffers: {done["changed"]} of {done["sockets"]} '
                           f'sockets enlarged, {done["bytes"]} bytes (requested '
                           f'{done["request"]})')


def run(node_factory: Callable, args=None) -> int:
    """Run one node (a graph node or the recorder) until done or SIGINT/SIGTERM.

    Jazzy pattern: ``try: spin except (KeyboardInterrupt,
    ExternalShutdownException): pass finally: destroy_node(); try_shutdown()``,
    with our own SIGINT/SIGTERM handlers (rclpy's are disabled) that end the
    ``spin_once`` loop, so both signals give exit code 0 and no traceback. The
    node's :class:`RunHooks` say what happens around each spin; the previous
    signal handlers are put back at the end. Returns the node's ``exit_code``
    (under the aftdo launcher the process ends there: :func:`end_process`).
    When the launcher died, the teardown after the node's own cleanup is
    bounded by :func:`bound_teardown`.
    """
    stop = {'flag': False}

    def request_stop(signum, _frame) -> None:
        stop['flag'] = True

    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    old_int = signal.signal(signal.SIGINT, request_stop)
    old_term = signal.signal(signal.SIGTERM, request_stop)
    # a signal while the node module loaded (entry's handler), or since the line above
    stop['flag'] = stop['flag'] or entry.stop_requested()
    die_with_parent(signal.SIGTERM)
    errors = getattr(node_factory, 'run_errors', RunHooks.run_errors)
    prefix = getattr(node_factory, 'run_error_prefix', '')
    node = None
    code = 0
    try:
        node = node_factory()
        log_udp_buffers(node)
        executor = make_executor(node.executor_kind)
        executor.add_node(node)
        node.run_start()
        while rclpy.ok() and not node.done and not stop['flag']:
            executor.spin_once(timeout_sec=node.run_spin_s)
            node.run_step()
        node.run_drain(executor)
        code = node.exit_code
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except errors as exc:
        print(f'{prefix}error: {exc}', file=sys.stderr, flush=True)
        code = 2
    finally:
        if node is not None:
            try:
                node.run_close()
            finally:
                bound_teardown()    # launcher dead: the DDS teardown gets TEARDOWN_GRACE_S
                # a DDS teardown that hangs (it can take > 15 s on a loaded machine)
                # leaves every thread's stack in the node's log
                faulthandler.dump_traceback_later(TEARDOWN_REPORT_S, exit=False)
                node.destroy_node()
        rclpy.try_shutdown()
        faulthandler.cancel_dump_traceback_later()   # the teardown is over: no report
        # the previous handlers go back after rclpy's shutdown, which resets SIGINT and
        # SIGTERM to the default action (a second SIGTERM during the exit would give -15)
        signal.signal(signal.SIGINT, old_int)
        signal.signal(signal.SIGTERM, old_term)
    return end_process(code)
