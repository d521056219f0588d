"""CPU placement of the graph's processes: the composed graph on one core, the recorder apart.

A composed graph with the recorder is two busy processes: the container (the
five nodes on one executor, one thread doing nearly all the work) and the
recorder (Fast DDS' UDP receive thread, woken by every message, about fifteen
per lockstep tick, and its main thread, once per drain). Left to the scheduler on a
2-core machine, the recorder's threads wake up on the container's core as
often as on the other one, and each such wake-up preempts the container's
thread while the other core may idle (docs/nodes.md, the graph speed
section: the container's main thread almost never sleeps in lockstep; what
it loses is time runnable on a run queue). Pinned, the container keeps its core and
the recorder's wake-ups land on the other one.

Policy (:func:`placement`), ``$AFTDO_CPU_PIN`` or ``GraphConfig.cpu_pin``:

``auto`` (default)
    With the composed graph, the recorder and at least two usable CPUs: the
    container on the first usable CPU, the recorder on all the others. With
    separate processes (six processes on two cores) nothing is pinned.
``off``
    Nothing is pinned (the scheduler places every process).

The affinity is set on a process right after it started (:func:`pin`), when
its interpreter is starting and has no other thread yet: every thread it
creates later (the DDS threads) inherits it. The aftdo launcher
(``aftdo run``, ``aftdo compare``, ``aftdo bench graph``) pins; ``ros2
launch`` (``launch/aftdo.launch.py``) leaves the placement to the scheduler.
"""
import os
from typing import Dict, Iterable, Optional, Set

#: environment variable of the default policy (``auto`` or ``off``)
PIN_ENV = 'AFTDO_CPU_PIN'
POLICIES = ('auto', 'off')
DEFAULT_POLICY = 'auto'


def policy(value: Optional[str] = None) -> str:
    """Return the pinning policy: ``value``, else ``$AFTDO_CPU_PIN``, else ``auto``.

    Raises
    ------
    ValueError
        When the policy is not one of :data:`POLICIES`.
    """
    p = (value or os.environ.get(PIN_ENV, '') or DEFAULT_POLICY).strip().lower()
    if p not in POLICIES:
        raise ValueError(f'cpu_pin: {p!r} is not one of {", ".join(POLICIES)}')
    return p


def usable_cpus() -> Set[int]:
    """Return the CPUs this process may run on (empty where affinity is not supported)."""
    try:
        return set(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return set()


def placement(processes: Iterable[str], container: str, recorder: str,
              pin: Optional[str] = None, cpus: Optional[Set[int]] = None
              ) -> Dict[str, Set[int]]:
    """Return process name -> CPUs for the processes to pin (empty: pin nothing).

    Parameters
    ----------
    processes : iterable of str
        The run's process names.
    container, recorder : str
        The names of the composed graph's process and of the recorder's.
    pin : str, optional
        The policy (:func:`policy`).
    cpus : set of int, optional
        The usable CPUs (default :func:`usable_cpus`).
    """
    names = set(processes)
    if policy(pin) == 'off' or container not in names or recorder not in names:
        return {}
    cpus = sorted(usable_cpus() if cpus is None else cpus)
    if len(cpus) < 2:
        return {}
    return {container: {cpus[0]}, recorder: set(cpus[1:])}


def pin(pid: int, cpus: Optional[Set[int]]) -> bool:
    """Set the CPU affinity of process ``pid`` (its main thread) to ``cpus``; True if set."""
    if not cpus:
        return False
    try:
        os.sched_setaffinity(pid, cpus)
    except (AttributeError, OSError):
        return False    # not Linux, or the process is already gone
    return True
