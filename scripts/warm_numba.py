"""Fill the numba disk cache before the test suite starts (scripts/test.sh).

Every compiled kernel (``cache=True``) is compiled on its first call in a
clone, and each process that calls it before a cache file exists compiles it
again. The suite's processes (pytest, its xdist workers, the node processes of
every graph it starts) would otherwise all compile at once on a cold clone.
This flies 0.1 s of scenario B (motor fault at 8.5 s, so the flight is
fault-free; wind and noise on) for every controller x observer x estimator
pair, in the compiled loop and in the stage loop (the kernels the nodes call
one tick at a time), and 0.1 s of the step and the gusty circle (their
reference shaper and Dryden wind) and 0.3 s of scenarios A and B with their
faults moved to 0.1 s with each controller, so every later process loads these
kernels from the cache (kernels only a motor loss reaches still compile on
first use).

``--jobs N`` (default: the CPU count, at most 2) splits the flights by
controller over N processes, one per core. Their cache writes are serialized
by a lock file (:func:`lock_cache_saves`): numba writes a kernel's index (the
file that maps each compiled signature to its data file) by read, add, write,
so two processes saving signatures of one kernel at the same moment could
each write an index without the other's entry, or both name the same data
file. Kernels the shards share (the plant, the estimator) may be compiled by
both; the first save wins, the second rewrites the same entry.

Prints the seconds it took (the compile time of a cold clone, or the load
time of a warm one).
"""
import argparse
import contextlib
import fcntl
import itertools
import os
from pathlib import Path
import subprocess
import sys
import tempfile
import time

import yaml

from aftdo_ros.core import paths

from aftdo_ros.core import registry
from aftdo_ros.core.scenario import load_scenario
from aftdo_ros.core.simulator import simulate


def lock_cache_saves(lock_path: str) -> None:
    """Make this process's numba cache saves exclusive under ``flock(lock_path)``."""
    from numba.core import caching
    save = caching.IndexDataCacheFile.save

    def locked_save(self, key, data):
        with open(lock_path, 'a') as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)   # released when the file is closed
            save(self, key, data)

    caching.IndexDataCacheFile.save = locked_save


def warm(controllers=registry.CONTROLLERS) -> float:
    """Fly every configuration of ``controllers`` for 0.1 s; return the wall seconds."""
    t0 = time.perf_counter()
    for estimator in registry.ESTIMATORS:
        sc = load_scenario('paper_b', duration=0.1, estimator=estimator)
        pairs = itertools.product(controllers, registry.OBSERVER_CHOICES)
        for controller, observer in pairs:
            for compiled in (None, False):
                simulate(sc, controller, observer=observer, compiled=compiled)
    scenarios = [load_scenario(name, duration=0.1) for name in ('step', 'circle_gusts')]
    with tempfile.TemporaryDirectory() as tmp:
        for name in ('paper_a', 'paper_b'):
            data = yaml.safe_load(paths.resolve('scenarios', name).read_text())
            for fault in data['faults']:
                fault['start'] = 0.1
            path = Path(tmp) / f'{name}.yaml'
            path.write_text(yaml.safe_dump(data))
            scenarios.append(load_scenario(str(path), duration=0.3))
        for sc in scenarios:
            for controller in controllers:
                for compiled in (None, False):
                    simulate(sc, controller, compiled=compiled)
    return time.perf_counter() - t0


def shard(index: int, jobs: int) -> tuple:
    """The controllers of shard ``index`` of ``jobs`` (every ``jobs``-th, from ``index``)."""
    return registry.CONTROLLERS[index::jobs]


def warm_in_parallel(jobs: int) -> float:
    """Run ``jobs`` processes of this script, one shard each, saves locked; return seconds."""
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix='aftdo-warm-') as tmp:
        lock = os.path.join(tmp, 'numba-cache.lock')
        with contextlib.ExitStack() as stack:
            procs = [stack.enter_context(subprocess.Popen(
                [sys.executable, __file__, '--shard', f'{i}/{jobs}', '--lock', lock]))
                for i in range(jobs)]
            codes = [p.wait() for p in procs]
    if any(codes):
        raise SystemExit(f'warm_numba: a shard failed (exit codes {codes})')
    return time.perf_counter() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n', 1)[0])
    ap.add_argument('--jobs', type=int, default=min(2, os.cpu_count() or 1),
                    help='processes to split the flights over (default: CPUs, at most 2)')
    ap.add_argument('--shard', help=argparse.SUPPRESS)   # I/N: one worker process
    ap.add_argument('--lock', help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.shard:
        index, jobs = (int(v) for v in args.shard.split('/'))
        lock_cache_saves(args.lock)
        warm(shard(index, jobs))
        return 0
    jobs = max(1, min(args.jobs, len(registry.CONTROLLERS)))
    seconds = warm() if jobs == 1 else warm_in_parallel(jobs)
    print(f'warm_numba: kernels compiled or loaded in {seconds:.1f} s ({jobs} process'
          f'{"es" if jobs > 1 else ""})', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
