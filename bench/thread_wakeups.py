"""Context switches and run-queue time of every thread of one process over a wall interval.

    python bench/thread_wakeups.py PID [SECONDS]

Reads ``/proc/PID/task/*/status`` (voluntary and involuntary context switches)
and ``/proc/PID/task/*/schedstat`` (ns on the CPU, ns runnable on a run queue)
twice, ``SECONDS`` apart (default 1), and prints per thread (its ``comm``:
``dds.ev.0`` is Fast DDS' event thread, ``dds.udp.PORT`` a receive thread) the
differences of the threads that switched more than 5 times or ran more than 5 ms.
"""
import os
import sys
import time


def snapshot(pid: int) -> dict:
    """Return tid -> (comm, voluntary, involuntary, run ns, run-queue ns) of process ``pid``."""
    out = {}
    for tid in os.listdir(f'/proc/{pid}/task'):
        base = f'/proc/{pid}/task/{tid}'
        try:
            with open(f'{base}/status') as fh:
                st = fh.read()
            with open(f'{base}/schedstat') as fh:
                run, wait, _slices = map(int, fh.read().split())
            with open(f'{base}/comm') as fh:
                comm = fh.read().strip()
        except (OSError, ValueError):
            continue
        vol = int(st.split('\nvoluntary_ctxt_switches:')[1].split()[0])
        inv = int(st.split('nonvoluntary_ctxt_switches:')[1].split()[0])
        out[tid] = (comm, vol, inv, run, wait)
    return out


def main() -> None:
    pid = int(sys.argv[1])
    seconds = float(sys.argv[2]) if len(sys.argv) > 2 else 1.0
    a = snapshot(pid)
    time.sleep(seconds)
    b = snapshot(pid)
    for tid, now in b.items():
        if tid not in a:
            continue
        d = [now[i] - a[tid][i] for i in range(1, 5)]
        if d[0] + d[1] > 5 or d[2] > 5e6:
            print(f'{tid} {now[0]:16s} voluntary {d[0]:6d} involuntary {d[1]:6d} '
                  f'run {d[2] / 1e6:7.1f} ms run queue {d[3] / 1e6:7.1f} ms')


if __name__ == '__main__':
    main()
