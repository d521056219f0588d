"""Offline compiled-loop speed of this tree against another checkout, side by side.

    python bench/sim_speed_ab.py OTHER_TREE [--rounds 6] [--repeats 7] [--cpu]

OTHER_TREE is a checkout of an older commit (``git worktree add --detach /tmp/old
COMMIT``). Each round runs one subprocess per tree, alternating, with that tree
first on ``PYTHONPATH``: paper_b, 20 s, aftdo, the raw measurement (``estimator:
none`` where the tree has an estimator) and the built-in gains, one compile run,
then ``--repeats`` timed runs. Prints each round's median plant steps/s per tree,
the median over rounds and the ratio this / other. ``--cpu`` times the runs by the
process's CPU time instead of the wall clock: on a loaded machine the wall clock also
counts the time the process waits for a core.
"""
import argparse
import json
import os
import pathlib
import statistics
import subprocess
import sys

HERE = pathlib.Path(__file__).resolve().parents[1]

CHILD = r'''
import inspect, json, statistics, sys, time
from aftdo_ros.core.scenario import load_scenario
from aftdo_ros.core.simulator import simulate
kw = {}
if 'estimator' in inspect.signature(load_scenario).parameters:
    kw = {'estimator': 'none', 'shipped_gains': False}
sc = load_scenario('paper_b', **kw)
simulate(sc.with_overrides(duration=0.2), 'aftdo')
clock = time.process_time if sys.argv[2] == 'cpu' else time.perf_counter
rates = []
for _ in range(int(sys.argv[1])):
    t0 = clock()
    simulate(sc, 'aftdo')
    rates.append(sc.duration / sc.plant_dt / (clock() - t0))
print(json.dumps(statistics.median(rates)))
'''


def one(tree: pathlib.Path, repeats: int, cpu: bool = False) -> float:
    """Median plant steps/s of ``repeats`` paper_b runs of the tree at ``tree`` (per CPU
    second with ``cpu``, else per wall-clock second)."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    out = subprocess.run([sys.executable, '-c', CHILD, str(repeats), 'cpu' if cpu else 'wall'],
                         env=env, check=True, capture_output=True, text=True).stdout
    return float(json.loads(out.strip().splitlines()[-1]))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('other', type=pathlib.Path, help='checkout of the commit to compare with')
    ap.add_argument('--rounds', type=int, default=6, help='alternating rounds (default 6)')
    ap.add_argument('--repeats', type=int, default=7, help='timed runs per round (default 7)')
    ap.add_argument('--cpu', action='store_true', help='time by process CPU time')
    args = ap.parse_args(argv)
    if not (args.other / 'aftdo_ros' / 'core' / 'simulator.py').is_file():
        ap.error(f'{args.other}: not a checkout of aftdo_ros')
    if args.rounds < 1 or args.repeats < 1:
        ap.error('--rounds and --repeats must be >= 1')
    rows = []
    for r in range(args.rounds):
        other, this = (one(args.other, args.repeats, args.cpu),
                       one(HERE, args.repeats, args.cpu))
        rows.append((other, this))
        print(f'round {r + 1}: other {other:,.0f}  this {this:,.0f} plant steps/s', flush=True)
    mo = statistics.median(o for o, _ in rows)
    mt = statistics.median(t for _, t in rows)
    print(f'median over rounds: other {mo:,.0f}  this {mt:,.0f}  ratio this/other {mt / mo:.3f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
