"""AFTDO: adaptive finite-time (super-twisting) disturbance observer.

Per channel, with ``e = x2 - x2_hat`` (docs/observers.md#aftdo)::

    x2_hat' = a_nom + k1 sig(e)^(1/2) + z
    z'      = k2 sign(e),       d_hat = z
    k1 = 1.5 sqrt(L),  k2 = 1.1 L
    L'      = gamma |e| 1(|e| > mu) - kappa (L - L_min),   L in [L_min, L_max]

Discretisation (one call per control period ``dt``), predict-correct Euler:
``pred = x2_hat + dt (a_nom + z)`` with the input applied over the step, the
innovation ``e = x2(k) - pred`` at the new sample, then
``x2_hat = pred + dt k1 sig(e)^0.5`` and ``z += dt k2 sign(e)``.
Sampled, ``sig(e)^0.5`` (infinite slope at 0) and ``sign(e)`` make a
period-2 limit cycle of amplitude ``k2 dt`` in ``z``; so for
``|e| < e_lin = max(e_bl, (dt k1)^2)`` both are replaced by their linear
continuations ``e / sqrt(e_lin)`` and ``e / e_lin`` (continuous at ``e_lin``).
At ``e_lin = (dt k1)^2`` the correction of ``x2_hat`` is dead-beat and the
``z`` loop has the discrete gain ``dt^2 k2 / e_lin = 0.49`` (stable, < 2); far
from the origin the observer is the super-twisting one.
The dead zone ``mu`` (m/s or rad/s) must sit above the velocity measurement
noise, else the gain winds up on noise; the leakage ``kappa`` (1/s) brings
``L`` back to ``L_min`` once the estimate has converged. Units of ``L``:
m/s^3 (translation) or rad/s^3 (rotation): it bounds the disturbance rate.
"""
from typing import NamedTuple

import numpy as np
from numba import njit

from aftdo_ros.core.errors import ConfigError

from .base import Observer, as6

#: Defaults (translation channels x y z, then Euler channels phi theta psi),
#: sized for the benchmark's sensor noise (docs/faults.md#sensor-noise: 10 mm/s
#: velocity, 3 mrad/s body rate). Inside the linear region ``|e| < e_bl`` the
#: observer is linear with natural frequency ``sqrt(1.1 L_min / e_bl)`` (~9.9
#: rad/s translation, ~57 rad/s rotation, damping 0.72); ``e_bl`` sits at ~3
#: sigma of the innovation noise so the super-twisting terms act on faults, not
#: on noise. The dead zone ``mu`` of the gain adaptation is above the noise at
#: noise scale 2; ``gamma`` and ``kappa`` make ``L`` rise within tens of ms of a
#: fault and leak back in ~0.2 s; ``L_max`` bounds the disturbance rate (m/s^3,
#: rad/s^3).
DEFAULTS = {'L0': (2.7, 2.7, 2.7, 30.0, 30.0, 30.0),
            'L_min': (2.7, 2.7, 2.7, 30.0, 30.0, 30.0),
            'L_max': (200.0, 200.0, 200.0, 2000.0, 2000.0, 2000.0),
            'gamma': 3e4,
            'mu': (0.06, 0.06, 0.06, 0.03, 0.03, 0.03),
            'e_bl': (0.03, 0.03, 0.03, 0.01, 0.01, 0.01),
            'kappa': 5.0}


@njit(cache=True, inline='always')
def aftdo_step(dt, x2, a_nom, x2_hat, z, L, gamma, mu, kappa, L_min, L_max, e_bl):
    """One AFTDO step on all channels, in place on ``x2_hat``, ``z``, ``L``."""
    n = x2.shape[0]
    for i in range(n):
        # predict over the step with the applied input and the current estimate
        pred = x2_hat[i] + dt * (a_nom[i] + z[i])
        e = x2[i] - pred
        ae = abs(e)
        # adaptive gain with dead zone, leakage and clamp
        dL = -kappa[i] * (L[i] - L_min[i])
        if ae > mu[i]:
            dL += gamma[i] * ae
        Li = L[i] + dt * dL
        if Li < L_min[i]:
            Li = L_min[i]
        elif Li > L_max[i]:
            Li = L_max[i]
        L[i] = Li
        k1 = 1.5 * np.sqrt(Li)
        k2 = 1.1 * Li
        # linear region |e| < e_lin: below (dt k1)^2 the sampled sqrt correction would
        # overshoot (its slope is infinite at 0), so both terms are linear there
        e_lin = (dt * k1) * (dt * k1)
        if e_bl[i] > e_lin:
            e_lin = e_bl[i]
        if ae >= e_lin:
            sq = np.sqrt(ae)
            sgn = 1.0
            if e < 0.0:
                sq = -sq
                sgn = -1.0
        elif e_lin > 0.0:
            sq = e / np.sqrt(e_lin)
            sgn = e / e_lin
        else:
            sq = 0.0
            sgn = 0.0
        # correct with the innovation at the new sample
        x2_hat[i] = pred + dt * k1 * sq
        z[i] = z[i] + dt * k2 * sgn


class AftdoState(NamedTuple):
    """The AFTDO's numeric state (arrays (6,) per channel unless noted).

    ``init`` (1,) int: 1 once ``x2_hat`` holds a sample; ``x2_hat`` (m/s, rad/s);
    ``z = d_hat`` (m/s^2, rad/s^2); ``L`` the adaptive gain; the rest are the
    parameters of :class:`AFTDO`.
    """

    init: np.ndarray
    x2_hat: np.ndarray
    z: np.ndarray
    L: np.ndarray
    gamma: np.ndarray
    mu: np.ndarray
    kappa: np.ndarray
    L_min: np.ndarray
    L_max: np.ndarray
    e_bl: np.ndarray


@njit(cache=True, inline='always')
def aftdo_update(s, dt, x2, a_nom, d):
    """The AFTDO's step of one tick on its record ``s``; ``d`` (6,) <- ``d_hat``.

    The first call after a reset starts ``x2_hat`` from the measurement ``x2``
    (``d_hat`` stays 0); every later call is one :func:`aftdo_step`.
    """
    x2_hat, z = s.x2_hat, s.z
    if s.init[0] == 0:
        for i in range(6):
            x2_hat[i] = x2[i]
        s.init[0] = 1
    else:
        aftdo_step(dt, x2, a_nom, x2_hat, z, s.L, s.gamma, s.mu, s.kappa, s.L_min, s.L_max,
                   s.e_bl)
    for i in range(6):
        d[i] = z[i]


class AFTDO(Observer):
    """Adaptive super-twisting disturbance observer (6 channels).

    Parameters
    ----------
    L0, L_min, L_max : float or (6,), optional
        Initial gain, and its clamp (m/s^3 or rad/s^3 per channel).
        Every parameter left out takes its value in :data:`DEFAULTS`.
    gamma : float or (6,)
        Adaptation rate of ``L`` per unit of ``|e|`` above the dead zone.
    mu : float or (6,)
        Dead zone on ``|e|`` (m/s, rad/s), above the velocity noise.
    kappa : float or (6,)
        Leakage rate (1/s) pulling ``L`` back to ``L_min``.
    e_bl : float or (6,) or None
        Lower bound of the linear region around ``e = 0`` (same units as ``e``);
        default: :data:`DEFAULTS`' with the default ``mu``, ``mu / 4`` with a
        given ``mu``; the region is never smaller than ``(dt k1)^2``.
    """

    name = 'aftdo'

    DEFAULTS = DEFAULTS

    def __init__(self, L0=None, L_min=None, L_max=None, gamma=None, mu=None,
                 kappa=None, e_bl=None) -> None:
        super().__init__()
        d = self.DEFAULTS
        L0 = d['L0'] if L0 is None else L0
        L_min = d['L_min'] if L_min is None else L_min
        L_max = d['L_max'] if L_max is None else L_max
        gamma = d['gamma'] if gamma is None else gamma
        if e_bl is None and mu is None:
            e_bl = d['e_bl']
        mu = d['mu'] if mu is None else mu
        kappa = d['kappa'] if kappa is None else kappa
        self.L_min = as6(L_min, 'L_min')
        self.L_max = as6(L_max, 'L_max')
        self.L0 = np.clip(as6(L0, 'L0'), self.L_min, self.L_max)
        self.gamma = as6(gamma, 'gamma')
        self.mu = as6(mu, 'mu')
        self.kappa = as6(kappa, 'kappa')
        self.e_bl = self.mu / 4.0 if e_bl is None else as6(e_bl, 'e_bl')
        if np.any(self.L_min <= 0) or np.any(self.L_max < self.L_min):
            raise ConfigError('observer parameters L_min/L_max: need 0 < L_min <= L_max')
        for key in ('gamma', 'mu', 'kappa', 'e_bl'):
            if np.any(getattr(self, key) < 0):
                raise ConfigError(f'observer parameter {key!r} must be >= 0')
        self.x2_hat = np.zeros(6)
        self.z = np.zeros(6)
        self.L = self.L0.copy()
        self.record = AftdoState(self.init, self.x2_hat, self.z, self.L, self.gamma, self.mu,
                                 self.kappa, self.L_min, self.L_max, self.e_bl)

    def reset(self, x1=None, x2=None, d0=None) -> None:
        """Reset; with ``x2`` given, start from it (else from the next update)."""
        self.z[:] = 0.0 if d0 is None else np.asarray(d0, float)
        self.L[:] = self.L0
        if x2 is not None:
            self.x2_hat[:] = np.asarray(x2, float)
        self.init[0] = 0 if x2 is None else 1

    @property
    def params(self) -> dict:
        """The parameters in use (6,) each, defaults applied (constructor keywords)."""
        return {'L0': self.L0.copy(), 'L_min': self.L_min.copy(), 'L_max': self.L_max.copy(),
                'gamma': self.gamma.copy(), 'mu': self.mu.copy(), 'kappa': self.kappa.copy(),
                'e_bl': self.e_bl.copy()}

    @property
    def gain(self) -> np.ndarray:
        """Current adaptive gain ``L`` (6,)."""
        return self.L.copy()

    def update(self, dt, x1, x2, a_nom) -> np.ndarray:
        """Advance one step; return ``d_hat`` (6,) (m/s^2, rad/s^2)."""
        d = np.empty(6)
        aftdo_update(self.record, float(dt), np.asarray(x2, float), np.asarray(a_nom, float), d)
        return d
