"""Conventional discrete nonlinear disturbance observer (fixed gain).

The discrete form of the paper's Eqs. (13)-(18) (docs/observers.md#conventional-ndo)::

    d_hat(k) = d_hat(k-1) + l [ (x2(k) - x2(k-1)) / dt - a_nom(k-1) - d_hat(k-1) ]

i.e. ``d_hat(k) = d_hat(k-1) + l [x(k) - F(x(k-1), u(k-1)) - d_hat(k-1)]`` with the
one-step model ``F = x2 + dt a_nom`` and the residual expressed as an
acceleration. The error obeys ``e(k) = (1 - l) e(k-1)`` for a constant
disturbance: stable for ``0 < l < 2``, dead-beat at ``l = 1``, and the
measurement noise is amplified by ``l / dt``: the fixed gain trades speed
against noise (the Fig. 5 baseline).
"""
from typing import NamedTuple

from numba import njit
import numpy as np

from aftdo_ros.core.errors import ConfigError

from .base import Observer, as6

#: Default gain of a run that does not match the NDO to the AFTDO's bandwidth
#: (``observers: {ndo: {equal_bandwidth: false}}``; a benchmark run takes
#: ``bandwidth.matched_to_aftdo`` instead, ``pipeline.observer_params``).
DEFAULTS = {'l': 0.1}


@njit(cache=True)
def ndo_step(dt, x2, a_nom, l, d_hat, x2_prev):  # noqa: E741 - the paper's symbol
    """One NDO step on all channels, in place on ``d_hat`` and ``x2_prev``."""
    for i in range(d_hat.shape[0]):
        resid = (x2[i] - x2_prev[i]) / dt - a_nom[i]
        d_hat[i] += l[i] * (resid - d_hat[i])
        x2_prev[i] = x2[i]


class NdoState(NamedTuple):
    """The NDO's numeric state: ``init`` (1,) int (1 once ``x2_prev`` holds a sample),
    the gain ``l``, ``d_hat`` (m/s^2, rad/s^2) and ``x2_prev`` (m/s, rad/s), (6,) each."""

    init: np.ndarray
    l: np.ndarray  # noqa: E741 - the paper's symbol
    d_hat: np.ndarray
    x2_prev: np.ndarray


@njit(cache=True, inline='always')
def ndo_update(s, dt, x2, a_nom, d):
    """The NDO's step of one tick on its record ``s``; ``d`` (6,) <- ``d_hat``.
    The first call after a reset only stores ``x2``."""
    x2_prev, d_hat = s.x2_prev, s.d_hat
    if s.init[0] == 0:
        for i in range(6):
            x2_prev[i] = x2[i]
        s.init[0] = 1
    else:
        ndo_step(dt, x2, a_nom, s.l, d_hat, x2_prev)
    for i in range(6):
        d[i] = d_hat[i]


class NDO(Observer):
    """Fixed-gain discrete disturbance observer (6 channels).

    Parameters
    ----------
    l : float or (6,), optional
        Gain per channel, ``0 < l < 2`` (dimensionless); default :data:`DEFAULTS`.
    """

    name = 'ndo'

    DEFAULTS = DEFAULTS

    def __init__(self, l=None) -> None:  # noqa: E741 - the paper's symbol
        super().__init__()
        l = self.DEFAULTS['l'] if l is None else l  # noqa: E741
        self.l = as6(l, 'l')  # noqa: E741
        if np.any(self.l <= 0) or np.any(self.l >= 2):
            raise ConfigError(f'observer parameter l must be in (0, 2), got {l!r}')
        self.d_hat = np.zeros(6)
        self.x2_prev = np.zeros(6)
        self.record = NdoState(self.init, self.l, self.d_hat, self.x2_prev)

    @property
    def params(self) -> dict:
        """The parameters in use, defaults applied (constructor keywords)."""
        return {'l': self.l.copy()}

    def reset(self, x1=None, x2=None, d0=None) -> None:
        """Reset; with ``x2`` given, start from it."""
        self.d_hat[:] = 0.0 if d0 is None else np.asarray(d0, float)
        if x2 is not None:
            self.x2_prev[:] = np.asarray(x2, float)
        self.init[0] = 0 if x2 is None else 1

    def update(self, dt, x1, x2, a_nom) -> np.ndarray:
        """Advance one step; return ``d_hat`` (6,)."""
        d = np.empty(6)
        ndo_update(self.record, float(dt), np.asarray(x2, float), np.asarray(a_nom, float), d)
        return d
