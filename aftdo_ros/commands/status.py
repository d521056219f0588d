"""Exit codes and error handling of every ``aftdo`` subcommand, in one place.

Exit codes (README "Exit codes"):

=====  ==============================  =============================================
code   name                            meaning
=====  ==============================  =============================================
0      :data:`EXIT_OK`                 done; every flight kept control
1      :data:`EXIT_FAILED`             the run itself failed: a node exited early or
                                       non-zero, a timeout (also ``fault`` with no
                                       injector answering), a refused fault command
2      :data:`EXIT_ERROR`              bad input or I/O error (a one-line message
                                       naming it; for ``run`` before any process
                                       starts): scenario, argument, file, disk
3      :data:`EXIT_LOST_CONTROL`       a flight lost control (the summary says
                                       ``lost control at t = ... s (reason)``)
130    :data:`EXIT_INTERRUPTED`        interrupted (SIGINT / Ctrl-C)
141    :data:`EXIT_BROKEN_PIPE`        stdout closed by the reader (``| head``)
=====  ==============================  =============================================

When several apply, the first of interrupted, error, lost control, failed
wins (:func:`outcome_code`). :func:`guard` turns the exceptions of bad input
(``ValueError`` and its ``ConfigError``, ``OSError``: missing file,
permission, disk full, ``RecursionError`` of a pathological file) into one
line on stderr and :data:`EXIT_ERROR`, never a traceback.
"""
import errno
import os
import sys
from typing import Callable, Optional

from aftdo_ros.utils import CommandError

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_ERROR = 2
EXIT_LOST_CONTROL = 3
EXIT_INTERRUPTED = 130
EXIT_BROKEN_PIPE = 141

CODES = {EXIT_OK: 'ok', EXIT_FAILED: 'failed', EXIT_ERROR: 'error',
         EXIT_LOST_CONTROL: 'lost control', EXIT_INTERRUPTED: 'interrupted',
         EXIT_BROKEN_PIPE: 'broken pipe'}


def lost_control_text(loss: Optional[dict]) -> Optional[str]:
    """Return ``'lost control at t = 4.580 s (tilt > 90 deg)'`` or None.

    Parameters
    ----------
    loss : dict or None
        ``{'time_s': s, 'reason': str}`` (sim_node stats, the bag's
        ``sim/loss_of_control`` event) or the metrics' keys
        ``loss_of_control`` / ``loss_of_control_time_s`` /
        ``loss_of_control_reason``.
    """
    if not loss:
        return None
    if 'loss_of_control' in loss:
        if not loss.get('loss_of_control'):
            return None
        t, why = loss.get('loss_of_control_time_s'), loss.get('loss_of_control_reason')
    else:
        t, why = loss.get('time_s', loss.get('t')), loss.get('reason')
    when = f'{float(t):.3f} s' if isinstance(t, (int, float)) else 'unknown time'
    return f'lost control at t = {when} ({why or "reason unknown"})'


def outcome_code(*, interrupted: bool = False, error: bool = False,
                 lost_control: bool = False, failed: bool = False) -> int:
    """Return the exit code of an outcome (precedence: see the module docstring)."""
    if interrupted:
        return EXIT_INTERRUPTED
    if error:
        return EXIT_ERROR
    if lost_control:
        return EXIT_LOST_CONTROL
    if failed:
        return EXIT_FAILED
    return EXIT_OK


def error_text(exc: BaseException) -> str:
    """Return a one-line description of a bad-input or I/O exception."""
    if isinstance(exc, RecursionError):
        return 'input nested too deeply to read'
    if isinstance(exc, OSError):
        what = exc.strerror or str(exc)
        if exc.errno == errno.ENOSPC:
            what = 'no space left on device'
        where = f': {exc.filename}' if exc.filename else ''
        return f'{what}{where}'
    text = str(exc) or type(exc).__name__
    if isinstance(exc, KeyError) and exc.args:
        text = str(exc.args[0])
    return ' '.join(text.split())


def guard(command: str, func: Callable[[], int]) -> int:
    """Run ``func`` and map its exceptions to exit codes with one line on stderr.

    ``KeyboardInterrupt`` -> 130; ``CommandError``, ``ValueError`` (including
    ``ConfigError``), ``KeyError``, ``OSError`` and ``RecursionError`` -> one
    line ``aftdo COMMAND: error: ...`` and 2; ``BrokenPipeError`` on stdout ->
    141 without a message. Anything else is a bug and keeps its traceback.
    """
    try:
        return int(func() or 0)
    except KeyboardInterrupt:
        print(f'aftdo {command}: interrupted', file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        _silence_stdout()
        return EXIT_BROKEN_PIPE
    except (CommandError, ValueError, KeyError, OSError, RecursionError) as exc:
        print(f'aftdo {command}: error: {error_text(exc)}', file=sys.stderr)
        return EXIT_ERROR


def _silence_stdout() -> None:
    """After EPIPE: point stdout at /dev/null so the interpreter's final flush is quiet."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass
