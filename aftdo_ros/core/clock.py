"""The tick clock of a stage: the "a stage called twice at the same t does not advance" rule.

Every stage with a per-tick output (observer, position, attitude) keeps a
``clock`` (2,) float array ``[t_last (s), started (0/1)]`` in its record and
calls :func:`fresh_tick` first in its step: a call at ``t <= t_last`` returns
the cached output of the last tick instead of advancing.
"""
import numpy as np
from numba import njit


def new_clock() -> np.ndarray:
    """A clock that has not ticked yet (2,)."""
    return np.zeros(2)


@njit(cache=True, inline='always')
def fresh_tick(clock, t):
    """True (and ``t_last <- t``) when ``t`` (s) is after the last tick; False: the
    caller returns its cached output."""
    if clock[1] != 0.0 and t <= clock[0]:
        return False
    clock[0] = t
    clock[1] = 1.0
    return True
