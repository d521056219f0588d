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

Prints the seconds it took (the compile time of a cold clone, or the load
time of a warm one).
"""
import itertools
from pathlib import Path
import sys
import tempfile
import time

import yaml

from aftdo_ros.campaign.engine import warm_kernels
from aftdo_ros.core import paths, registry
from aftdo_ros.core.scenario import load_scenario
from aftdo_ros.core.simulator import simulate


def warm() -> float:
    """Fly every configuration for 0.1 s; return the wall seconds it took."""
    t0 = time.perf_counter()
    pairs = list(itertools.product(registry.CONTROLLERS, registry.OBSERVER_CHOICES))
    for estimator in registry.ESTIMATORS:
        for compiled in (None, False):
            warm_kernels(pairs, estimator=estimator, compiled=compiled)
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
            for controller in registry.CONTROLLERS:
                for compiled in (None, False):
                    simulate(sc, controller, compiled=compiled)
    return time.perf_counter() - t0


if __name__ == '__main__':
    seconds = warm()
    print(f'warm_numba: kernels compiled or loaded in {seconds:.1f} s', file=sys.stderr)
