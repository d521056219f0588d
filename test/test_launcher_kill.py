"""A SIGKILLed ``aftdo run`` leaves nothing behind.

Every node arms ``prctl(PR_SET_PDEATHSIG, SIGTERM)`` against the launcher
(``nodes.process.die_with_parent``), so when ``aftdo run`` is killed with
SIGKILL mid-flight (it cannot clean up itself) every node gets SIGTERM from
the kernel: the graph nodes exit, and the recorder closes its bag (MCAP
summary, ``metadata.yaml``). Measured: all six processes gone within 2 s.
"""
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import pytest

from aftdo_ros.core import registry

import graph_util
from graph_util import bag_metadata

pytestmark = [pytest.mark.ros, pytest.mark.graph, pytest.mark.timeout(180)]


def _children(pid: int) -> list:
    with open(f'/proc/{pid}/task/{pid}/children') as fh:
        return [int(x) for x in fh.read().split()]


def _alive(pid: int) -> bool:
    """True while ``pid`` runs (a zombie waiting for its new parent counts as exited)."""
    try:
        with open(f'/proc/{pid}/stat') as fh:
            state = fh.read().rsplit(')', 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state not in ('Z', 'X')


def _name(pid: int) -> str:
    try:
        with open(f'/proc/{pid}/cmdline', 'rb') as fh:
            argv = fh.read().split(b'\0')
    except OSError:
        return str(pid)
    return next((Path(a.decode()).name for a in argv if a.endswith(b'_node')), str(pid))


def _sim_time(log: Path) -> float:
    try:
        text = log.read_text(errors='replace')
    except OSError:
        return 0.0
    i = text.rfind('sim time ')
    try:
        return float(text[i + 9:].split()[0]) if i >= 0 else 0.0
    except (ValueError, IndexError):
        return 0.0


@pytest.mark.slow
def test_sigkilled_launcher_leaves_no_process_and_a_closed_bag(tmp_path):
    exe = Path(sys.executable).parent / 'aftdo'
    out = tmp_path / 'run'
    proc = subprocess.Popen([str(exe), 'run', 'paper_b', '--controller', 'aftdo',
                             '--duration', '60', '--out', str(out),
                             '--domain-id', str(graph_util.fresh_domain())],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    nodes = []
    try:
        deadline = time.monotonic() + 120.0
        while _sim_time(out / 'logs' / 'sim_node.log') < 1.0:
            assert proc.poll() is None, 'aftdo run ended early'
            assert time.monotonic() < deadline, 'the graph did not reach 1 s of sim time'
            time.sleep(0.1)
        nodes = _children(proc.pid)
        # the graph nodes of the default estimator (shared: estimator_node too) + recorder
        assert len(nodes) == len(registry.graph_nodes(registry.DEFAULT_ESTIMATOR)) + 1, nodes
        names = {p: _name(p) for p in nodes}
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
        t_kill = time.monotonic()
        exit_s = {}
        while len(exit_s) < len(nodes) and time.monotonic() - t_kill < 10.0:
            for p in nodes:
                if p not in exit_s and not _alive(p):
                    exit_s[p] = time.monotonic() - t_kill
            time.sleep(0.02)
        gone_s = time.monotonic() - t_kill
        print('exit after the kill, s:', ', '.join(f'{names[p]} {t:.2f}'
                                                   for p, t in sorted(exit_s.items())))
        left = [p for p in nodes if _alive(p)]
        print(f'launcher SIGKILLed: all {len(nodes)} nodes exited {gone_s:.2f} s later')
        assert not left, f'still running {gone_s:.1f} s after the launcher died: {left}'
        assert gone_s <= 2.0
    finally:
        for p in nodes:
            if _alive(p):
                os.kill(p, signal.SIGKILL)
    # the recorder closed its bag on the way out
    meta = bag_metadata(out / 'bag')
    from mcap.reader import make_reader
    total = 0
    for rel in meta['relative_file_paths']:
        with open(out / 'bag' / rel, 'rb') as fh:
            summary = make_reader(fh).get_summary()
        assert summary is not None and summary.statistics is not None, rel
        total += summary.statistics.message_count
    assert total == meta['message_count'] > 0
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in meta['topics_with_message_count']}
    assert counts['/sim/odom'] >= 250          # at least the first second of sim time


def test_teardown_after_the_launcher_died_is_bounded_by_the_kernel():
    """``bound_teardown``: once the launcher is gone, a teardown stuck in a blocking call
    (here ``time.sleep``, as a DDS participant deletion waiting on dead peers) ends
    ``TEARDOWN_GRACE_S`` later by SIGALRM; with the launcher alive nothing is armed."""
    from aftdo_ros.nodes import process
    code = ('import sys, time\n'
            'from aftdo_ros.nodes.process import bound_teardown\n'
            'armed = bound_teardown(0.3)\n'
            'print(armed, time.monotonic(), flush=True)\n'
            'time.sleep(5.0 if armed else 0.0)\n')
    # the "launcher" pid is not our parent: the launcher died
    env = dict(os.environ, **{process.PARENT_PID_ENV: '1'})
    res = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True, text=True,
                         timeout=60)
    t_end = time.monotonic()     # CLOCK_MONOTONIC: the same clock in both processes
    armed, t_armed = res.stdout.split()
    assert armed == 'True', res.stderr
    # ended by the alarm (a finished sleep would exit 0), before the 5 s sleep was over
    assert res.returncode == -signal.SIGALRM
    assert t_end - float(t_armed) < 5.0
    # our own process as the launcher: alive, nothing armed, the normal exit
    env[process.PARENT_PID_ENV] = str(os.getpid())
    res = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True, text=True,
                         timeout=60)
    assert (res.stdout.split()[0], res.returncode) == ('False', 0), res.stderr
