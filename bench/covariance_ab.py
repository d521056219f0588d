"""The estimate's Odometry covariances: numpy block arithmetic against the compiled call.

    python bench/covariance_ab.py [--rounds 7] [--calls 2000]

estimator_node publishes ``estimator/odom`` every tick with the filter's pose
and twist covariances (``StateEstimator.odometry_covariance``). Side by side
in one process, alternating per round: the numpy formula (the 18 x 18
``covariance()`` and its rotated blocks ``R C_a R'``, ``R' C_v R``) and the
compiled ``odometry_covariance_into``. Prints the median microseconds per call
of each and their ratio.
"""
import argparse
import statistics
import time

import numpy as np

from aftdo_ros.core.estimation.estimator import COV_INDEX, StateEstimator
from aftdo_ros.core.plant.params import load_preset
from aftdo_ros.core.rotation import quat_to_rot


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--rounds', type=int, default=7)
    ap.add_argument('--calls', type=int, default=2000)
    args = ap.parse_args()
    est = StateEstimator(load_preset('realistic'), 0.004)
    p, v = COV_INDEX['position'], COV_INDEX['velocity']
    a, w = COV_INDEX['attitude'], COV_INDEX['body_rate']

    def numpy_blocks():
        C, R = est.covariance(), quat_to_rot(est.state.q)
        pose, twist = np.zeros((6, 6)), np.zeros((6, 6))
        pose[:3, :3], pose[3:, 3:] = C[p, p], R @ C[a, a] @ R.T
        twist[:3, :3], twist[3:, 3:] = R.T @ C[v, v] @ R, C[w, w]
        return pose, twist

    variants = {'numpy': numpy_blocks, 'compiled': est.odometry_covariance}
    for f in variants.values():
        f()                                   # compile, warm
    times = {k: [] for k in variants}
    for _ in range(args.rounds):
        for name, f in variants.items():
            t0 = time.perf_counter()
            for _ in range(args.calls):
                f()
            times[name].append((time.perf_counter() - t0) / args.calls * 1e6)
    med = {k: statistics.median(t) for k, t in times.items()}
    print(f'odometry covariances, us per call (median of {args.rounds} rounds of '
          f'{args.calls}): numpy {med["numpy"]:.1f}, compiled {med["compiled"]:.1f}, '
          f'ratio {med["numpy"] / med["compiled"]:.1f}')


if __name__ == '__main__':
    main()
