"""Persistence counts of the loss isolator (diagnosis.isolation.count_step)."""
import numpy as np

from aftdo_ros.core.diagnosis.isolation import count_step

FREE = np.ones(6, dtype=np.int64)


def run(seq, n_single=2, n_pair=5, thr=0.5):
    """Feed the fit rows ``seq`` (ticks x 6); return the first (tick, hypothesis)."""
    count = np.zeros(6, dtype=np.int64)
    for k, fits in enumerate(seq):
        j = count_step(np.asarray(fits, dtype=float), FREE, count, n_single, n_pair, thr)
        if j >= 0:
            return k, j
    return None


def test_noisy_pair_fit_does_not_restart_a_single_rotor():
    """Motor 4 lost: its fit stays below 0.5 while the (2, 4) pair's noisy fit dips
    below it on one tick (paper_a motor 4 seed 8: 0.31 vs 0.23 at t_f + 20 ms)."""
    seq = [[1.0, 1.5, 1.0, 0.42, 1.2, 0.68],
           [1.0, 1.7, 1.0, 0.31, 1.8, 0.23],
           [1.0, 1.8, 1.0, 0.23, 1.2, 0.81]]
    assert run(seq) == (1, 3)


def test_single_rotor_must_be_the_lowest_single_and_persist():
    seq = [[0.45, 1.0, 1.0, 0.40, 1.0, 1.0],     # motor 4 lowest
           [0.35, 1.0, 1.0, 0.40, 1.0, 1.0],     # motor 1 lowest: motor 4 restarts
           [0.45, 1.0, 1.0, 0.40, 1.0, 1.0],
           [0.45, 1.0, 1.0, 0.60, 1.0, 1.0]]     # above the threshold
    assert run(seq) is None
    assert run(seq[:1] + seq[2:3]) == (1, 3)


def test_pair_must_be_the_lowest_of_all():
    """Two opposing rotors: the pair counts only while it is below every single fit,
    for its longer persistence."""
    both = [0.9, 1.0, 0.9, 1.0, 0.3, 1.0]
    assert run([both] * 5) == (4, 4)
    assert run([both] * 4) is None
    dip = [0.9, 1.0, 0.2, 1.0, 0.3, 1.0]         # motor 3 lower on one tick: restart
    assert run([both] * 3 + [dip] + [both] * 4) is None
