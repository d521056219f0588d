"""Small helpers shared by the CLI (:mod:`aftdo_ros.commands`) and the layers below it.

* JSON output (:func:`clean`, :func:`print_json`): one JSON document on one
  line of stdout, NaN/inf as ``null``, numpy values as numbers.
* Progress (:func:`progress_bar`): a tqdm bar on stderr, shown only when
  stderr is a terminal, so logs and CI output get no bar lines.
* ROS domain ids (:data:`DOMAIN_ID_MAX`, :func:`check_domain_id`,
  :func:`env_domain_id`, :func:`fresh_domain_id`), checked before rclpy
  starts: an out-of-range id aborts the DDS layer inside C++ instead of raising.
* Numeric environment settings (:func:`env_number`), among them the
  stall-trace threshold (:func:`stall_trace_s`, ``$AFTDO_STALL_TRACE_S``).
* The graph query :func:`injector_matched` (is a fault injector matched both
  ways with a node?).

Nothing here imports rclpy, numpy or the pipeline.
"""
import json
import math
import os
import random
import sys
from typing import Optional

from aftdo_ros import topics


class CommandError(Exception):
    """A user-facing error of a subcommand: printed as one line, exit code 2."""


class SettingError(CommandError, ValueError):
    """A malformed environment setting (:func:`env_number`): a command's error for the CLI
    and the launcher, a ``ValueError`` for a node process (exit code 2, one line)."""


# ---------------------------------------------------------------- JSON output

def clean(v):
    """Return a JSON-safe copy: NaN/inf -> None, numpy values -> Python, tuples -> lists."""
    if isinstance(v, dict):
        return {str(k): clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [clean(x) for x in v]
    if hasattr(v, 'tolist') and not isinstance(v, (str, bytes)):
        v = v.tolist()
        if isinstance(v, list):
            return clean(v)
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if hasattr(v, '__fspath__'):
        return str(v)
    return v


def print_json(obj, file=None) -> None:
    """Print ``obj`` as one line of JSON (NaN/inf as null, see :func:`clean`)."""
    print(json.dumps(clean(obj), allow_nan=False, separators=(',', ':')),
          file=file or sys.stdout, flush=True)


# ------------------------------------------------------------------- progress

def progress_bar(total, desc: str, unit: str = 'it', enabled: bool = True):
    """Return a tqdm bar on stderr, disabled unless stderr is a terminal (and ``enabled``)."""
    from tqdm import tqdm   # tqdm costs an import only where a bar is made
    return tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, leave=False,
                mininterval=0.5, disable=not (enabled and sys.stderr.isatty()))


# ---------------------------------------------------------------- stall trace

#: wall s above which a publish, a callback or a gap between two polls is logged with its
#: wall time (``$AFTDO_STALL_TRACE_S``, e.g. 0.05; unset or 0: nothing is timed)
STALL_TRACE_ENV = 'AFTDO_STALL_TRACE_S'


def env_number(name: str, default: float, lo: float, hi: float = math.inf,
               integer: bool = False, environ=None, example: str = '') -> float:
    """Return the number in environment variable ``name`` (``default`` when unset or blank).

    Parameters
    ----------
    name : str
        The variable.
    default : float
        Its value when unset or blank.
    lo, hi : float
        The accepted closed range.
    integer : bool
        Only whole numbers are accepted (the value is returned as ``int``).
    environ : mapping, optional
        The environment to read (default ``os.environ``).
    example : str
        Text of the refusal after the range (what a good value looks like).

    Raises
    ------
    SettingError
        The value is not a finite number in ``[lo, hi]`` (a mistyped setting
        would otherwise be replaced by the default, or crash a node, silently).
    """
    text = str((os.environ if environ is None else environ).get(name, '')).strip()
    if not text:
        return default
    try:
        value = int(text) if integer else float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value) or not lo <= value <= hi:
        kind = 'a whole number' if integer else 'a finite number'
        bound = f'from {lo:g} to {hi:g}' if math.isfinite(hi) else f'>= {lo:g}'
        raise SettingError(f'${name}={text[:40]!r}: expected {kind} {bound}'
                           + (f' ({example})' if example else ''))
    return value


def stall_trace_s(environ=None) -> float:
    """Return the stall-trace threshold of ``$AFTDO_STALL_TRACE_S`` (s; 0: off).

    Parameters
    ----------
    environ : mapping, optional
        The environment to read (default ``os.environ``).

    Raises
    ------
    CommandError
        The variable is set to something that is not a finite number >= 0 (a
        mistyped threshold would otherwise switch the trace off silently).
    """
    return env_number(STALL_TRACE_ENV, 0.0, 0.0, environ=environ,
                      example='a threshold in seconds, e.g. 0.05; 0 or unset: no trace')


#: environment variables giving the defaults of the recorder's drain_period (s) and nice
DRAIN_ENV = 'AFTDO_RECORDER_DRAIN'
NICE_ENV = 'AFTDO_RECORDER_NICE'
DEFAULT_DRAIN_S = 0.01
DEFAULT_NICE = 0


def drain_default(environ=None) -> float:
    """Return the default of ``drain_period``: ``$AFTDO_RECORDER_DRAIN`` (s, 0 to 1) or 0.01."""
    return env_number(DRAIN_ENV, DEFAULT_DRAIN_S, 0.0, 1.0, environ=environ,
                      example='seconds between two drains; 0: a callback per message')


def nice_default(environ=None) -> int:
    """Return the default of ``nice``: ``$AFTDO_RECORDER_NICE`` (0 to 19) or 0."""
    return int(env_number(NICE_ENV, DEFAULT_NICE, 0, 19, integer=True, environ=environ))


#: environment variable of the requested UDP receive buffer, bytes (0 = leave the default)
RCVBUF_ENV = 'AFTDO_UDP_RCVBUF'
#: requested receive buffer, bytes: about 1 800 small datagrams, 0.15 s of a lockstep
#: graph's messages at 800 ticks/s (:mod:`aftdo_ros.udp_buffers`)
DEFAULT_RCVBUF = 4 * 1024 * 1024


def udp_rcvbuf(environ=None) -> int:
    """Return ``$AFTDO_UDP_RCVBUF`` (bytes >= 0), or :data:`DEFAULT_RCVBUF` when unset."""
    return int(env_number(RCVBUF_ENV, DEFAULT_RCVBUF, 0, integer=True, environ=environ,
                          example='bytes, e.g. 4194304; 0: the system default'))


def check_settings(environ=None) -> None:
    """Refuse a malformed numeric ``$AFTDO_*`` setting of a run (before any node starts).

    The settings: :data:`STALL_TRACE_ENV`, :data:`DRAIN_ENV`, :data:`NICE_ENV` and
    :data:`RCVBUF_ENV`.

    Raises
    ------
    SettingError
        The first malformed one, named.
    """
    stall_trace_s(environ)
    drain_default(environ)
    nice_default(environ)
    udp_rcvbuf(environ)


# ----------------------------------------------------------------- domain ids

#: ROS_DOMAIN_ID values accepted (the range ROS 2 documents as safe on every OS).
DOMAIN_ID_MAX = 101


def check_domain_id(value, what: str = 'ROS_DOMAIN_ID') -> int:
    """Return ``value`` as a domain id, or raise :class:`CommandError` naming it.

    Checked before rclpy starts: an out-of-range id aborts the DDS layer
    inside C++ (``terminate called ...``) instead of raising.
    """
    try:
        n = int(str(value).strip())
    except ValueError:
        raise CommandError(f'{what}: {str(value)[:40]!r} is not an integer') from None
    if not 0 <= n <= DOMAIN_ID_MAX:
        raise CommandError(f'{what}: {n} is not in 0..{DOMAIN_ID_MAX}')
    return n


def env_domain_id() -> Optional[int]:
    """Return ``$ROS_DOMAIN_ID`` checked (None when unset or empty)."""
    value = os.environ.get('ROS_DOMAIN_ID', '')
    return check_domain_id(value) if value.strip() else None


def fresh_domain_id() -> int:
    """Return a random ROS domain id in 5..95 (private to one run)."""
    return random.SystemRandom().randint(5, 95)


# ---------------------------------------------------------------- graph query

def injector_matched(node, pub, sub) -> bool:
    """True when a fault_injector_node is matched both ways with ``node``.

    ``pub`` is ``node``'s ``fault/command`` publisher, ``sub`` its
    ``fault/status`` subscription. A matched count of 1 is not enough: the
    recorder (or any other reader) also subscribes ``fault/command``, and a
    command published when only it is matched never reaches the injector
    (volatile: a reader matched later does not get it). So: the graph holds a
    node that both publishes ``fault/status`` (only the injector does) and
    subscribes ``fault/command``, ``pub`` is matched by every
    ``fault/command`` subscription of the graph, and ``sub`` by every
    ``fault/status`` publisher.
    """
    readers = node.get_subscriptions_info_by_topic(topics.FAULT_COMMAND.name)
    writers = node.get_publishers_info_by_topic(topics.FAULT_STATUS.name)
    injectors = {(i.node_namespace, i.node_name) for i in writers}
    return (any((i.node_namespace, i.node_name) in injectors for i in readers)
            and pub.get_subscription_count() >= len(readers)
            and sub.get_publisher_count() >= len(writers))
