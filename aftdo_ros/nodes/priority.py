"""CPU priority of a node process: every thread's scheduling policy and nice value.

The recorder shares the machine's cores with the graph it records; when
its threads do not preempt the graph's, the control path (the plant's tick,
the controllers, their DDS threads) keeps its core when a message wakes the
recorder, and the recorder's subscription history (keep last
``history_depth``) holds what arrives while it waits. Linux applies a
policy and a nice value per thread, so :func:`lower_priority` sets them on
every thread of the process (``/proc/self/task``: the DDS threads rclpy
started too); threads started later inherit them from the thread that
starts them.

Policies (``sched(7)``): ``normal`` (``SCHED_OTHER``, nothing changed),
``batch`` (``SCHED_BATCH``: a thread that wakes up does not preempt the
thread running on its core, and otherwise has the share of its nice
value), ``idle`` (``SCHED_IDLE``: the smallest share, below nice 19; a busy
machine starves it). A nice value above 0 shrinks the share too: under load
a recorder with less than its fair share falls behind and loses messages
(docs/recording.md#recorder-priority). An unprivileged process may lower
its own priority, never raise it: the settings here only go down.
"""
import os
from typing import Dict, List

#: policy name -> ``os.SCHED_*`` constant (None: leave the policy as it is)
POLICIES = {
    'normal': None,
    'batch': getattr(os, 'SCHED_BATCH', None),
    'idle': getattr(os, 'SCHED_IDLE', None),
}


def thread_ids(pid: int = 0) -> List[int]:
    """Return the thread ids of process ``pid`` (0: this one; ``[]`` without ``/proc``)."""
    folder = f'/proc/{pid or os.getpid()}/task'
    try:
        return sorted(int(t) for t in os.listdir(folder) if t.isdigit())
    except OSError:
        return []


def lower_priority(policy: str = 'batch', nice: int = 0) -> Dict[str, int]:
    """Give every thread of this process scheduling ``policy`` and at least ``nice``.

    Parameters
    ----------
    policy : str
        ``normal``, ``batch`` or ``idle`` (:data:`POLICIES`).
    nice : int
        Nice value, 0..19 (a thread already nicer keeps its own).

    Returns
    -------
    dict
        ``threads`` (threads seen), ``changed`` (threads set), ``failed``
        (threads that refused or ended meanwhile).

    Raises
    ------
    ValueError
        On an unknown policy or a nice value outside 0..19.
    """
    if policy not in POLICIES:
        raise ValueError(f'cpu policy {policy!r} is not one of {", ".join(POLICIES)}')
    nice = int(nice)
    if not 0 <= nice <= 19:
        raise ValueError(f'nice {nice} is not in 0..19')
    const = POLICIES[policy]
    tids = thread_ids()
    changed = failed = 0
    for tid in tids:
        try:
            if const is not None and hasattr(os, 'sched_setscheduler'):
                os.sched_setscheduler(tid, const, os.sched_param(0))
            if nice and os.getpriority(os.PRIO_PROCESS, tid) < nice:
                # PRIO_PROCESS with a thread id sets that thread only (Linux)
                os.setpriority(os.PRIO_PROCESS, tid, nice)
            changed += 1
        except OSError:
            failed += 1
    return {'threads': len(tids), 'changed': changed, 'failed': failed}


def thread_priorities(pid: int) -> List[Dict[str, int]]:
    """Return ``[{'tid', 'policy', 'nice'}, ...]`` of every thread of process ``pid``.

    ``policy`` is the ``os.SCHED_*`` number (``/proc/<pid>/task/<tid>/stat``
    fields 19 and 41); threads that end while read are left out.
    """
    out = []
    for tid in thread_ids(pid):
        try:
            with open(f'/proc/{pid}/task/{tid}/stat') as f:
                text = f.read()
        except OSError:
            continue
        fields = text[text.rindex(')') + 2:].split()
        # fields[0] is field 3 (state): field n is fields[n - 3]
        out.append({'tid': tid, 'nice': int(fields[16]), 'policy': int(fields[38])})
    return out
