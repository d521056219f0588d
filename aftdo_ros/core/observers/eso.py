"""Linear extended state observer (the ADRC baseline's estimator).

Per channel (docs/observers.md#eso), with ``y1 = x1`` (position or Euler angle)
and ``y2 = x2`` (velocity or Euler rate) both measured and ``b0 u = a_nom``::

    z1' = z2 + w_o (y1 - z1)
    z2' = z3 + 2 w_o (y2 - z2) + a_nom
    z3' = w_o^2 (y2 - z2),            d_hat = z3

The ESO is corrected on both outputs: ``[z2, z3]`` is the reduced-order ESO
on ``[v, d]`` driven by the measured velocity (double pole at ``-w_o``, the
structure of the linear core of the AFTDO), and ``z1`` follows ``z2``
corrected by the measured position (a pole at ``-w_o``). The error dynamics
are block triangular, ``(s + w_o) (s + w_o)^2``: a triple pole at ``-w_o``
(the pole rule). Nothing is differentiated: ``d_hat`` comes from the velocity
innovation, as for the AFTDO and the NDO.

Discrete form (one call per control period ``dt``): a predictor-corrector
("current") estimator on the exact discretisation of the chain
``z1' = z2, z2' = z3 + a_nom, z3' = 0`` (``a_nom`` held over the step)::

    z_pred = Phi z + Gamma a_nom
    z1 = z1_pred + k1 (y1 - z1_pred)
    z2 = z2_pred + k2 (y2 - z2_pred);   z3 = z3_pred + k3 (y2 - z2_pred)

with ``p = exp(-w_o dt)``, ``k1 = 1 - p``, ``k2 = 1 - p^2`` and
``k3 = (1 - p)^2 / dt``: the error dynamics ``(I - K C) Phi``
(``C = [[1, 0, 0], [0, 1, 0]]``) then have the triple eigenvalue ``p``, the
image of ``(s + w_o)^3`` (their 2 x 2 block on ``[z2, z3]`` has trace ``2 p``
and determinant ``1 - k2 = p^2``). This is exact for the model (a constant
``d`` gives zero steady error even for a ramping ``y``). The ADRC law feeds
back ``z1``, ``z2`` (docs/controllers.md#adrc).
"""
import math
from typing import NamedTuple

from numba import njit
import numpy as np

from aftdo_ros.core.errors import ConfigError

from .base import Observer, as6

#: Observer bandwidth over the loop bandwidth it serves: inside the
#: ``w_o = 3..5 w_c`` rule of docs/observers.md#eso.
BANDWIDTH_RATIO = 4.0

#: Defaults: ``w_o`` (rad/s per channel) when no loop bandwidth is known; a run
#: takes :func:`bandwidths` of its ADRC gains instead (``pipeline.observer_params``).
DEFAULTS = {'w_o': (15.0, 15.0, 15.0, 60.0, 60.0, 60.0)}


def bandwidths(w_c_position: float, w_c_attitude: float) -> list:
    """Default ``w_o`` (6,) rad/s: :data:`BANDWIDTH_RATIO` times the linear bandwidth
    ``w_c`` (rad/s) of the position loop (x y z) and of the attitude loop (Euler)."""
    return ([BANDWIDTH_RATIO * float(w_c_position)] * 3
            + [BANDWIDTH_RATIO * float(w_c_attitude)] * 3)


def gains(w_o: float, dt: float) -> np.ndarray:
    """Innovation gains ``[k1, k2, k3]`` of one channel for the bandwidth ``w_o``
    (rad/s) at the period ``dt`` (s): the triple eigenvalue ``exp(-w_o dt)`` of the
    error dynamics (module docstring)."""
    p = math.exp(-w_o * dt)
    return np.array([1.0 - p, 1.0 - p * p, (1.0 - p) ** 2 / dt])


def innovation_matrix(k) -> np.ndarray:
    """The (3, 2) gain matrix of ``[k1, k2, k3]``: ``z += K [y1 - z1, y2 - z2]``."""
    return np.array([[k[0], 0.0], [0.0, k[1]], [0.0, k[2]]])


@njit(cache=True)
def eso_step(x1, x2, a_nom, z, Phi, Gam, K):
    """One ESO step on all channels, in place on ``z`` (6, 3): predict with ``Phi``,
    ``Gam`` and ``a_nom``, correct ``z1`` with ``K[:, 0]`` times the innovation on ``x1``
    (angle channels 3..5 wrapped to [-pi, pi)) and ``z2``, ``z3`` with ``K[:, 1:]`` times
    the innovation on ``x2``."""
    zp = np.empty(3)
    for i in range(z.shape[0]):
        for r in range(3):
            zp[r] = (z[i, 0] * Phi[r, 0] + z[i, 1] * Phi[r, 1] + z[i, 2] * Phi[r, 2]
                     + a_nom[i] * Gam[r])
        r1 = x1[i] - zp[0]
        if i >= 3:
            r1 = (r1 + math.pi) % (2 * math.pi) - math.pi
        r2 = x2[i] - zp[1]
        z1 = zp[0] + K[i, 0] * r1
        if i >= 3:
            z1 = (z1 + math.pi) % (2 * math.pi) - math.pi
        z[i, 0] = z1
        z[i, 1] = zp[1] + K[i, 1] * r2
        z[i, 2] = zp[2] + K[i, 2] * r2


class EsoState(NamedTuple):
    """The ESO's numeric state: ``init`` (1,) int (1 once ``z`` holds a sample), ``z``
    (6, 3) ``[z1, z2, z3 = d_hat]`` per channel, and its discretisation ``Phi``
    (3, 3), ``Gam`` (3,), ``K`` (6, 3) (:meth:`ESO.prepare`)."""

    init: np.ndarray
    z: np.ndarray
    Phi: np.ndarray
    Gam: np.ndarray
    K: np.ndarray


@njit(cache=True, inline='always')
def eso_update(s, x1, x2, a_nom, d):
    """The ESO's step of one tick on its record ``s``; ``d`` (6,) <- ``d_hat = z3``.
    The first call after a reset starts ``z1, z2`` from the measured ``x1, x2``."""
    z = s.z
    if s.init[0] == 0:
        for i in range(6):
            z[i, 0] = x1[i]
            z[i, 1] = x2[i]
        s.init[0] = 1
    else:
        eso_step(x1, x2, a_nom, z, s.Phi, s.Gam, s.K)
    for i in range(6):
        d[i] = z[i, 2]


class ESO(Observer):
    """Third-order linear ESO on 6 channels, corrected on the measured x1 and x2.

    Parameters
    ----------
    w_o : float or (6,), optional
        Observer bandwidth (rad/s) per channel, typically 3..5 times the
        controller bandwidth; default :data:`DEFAULTS`.
    """

    name = 'eso'

    DEFAULTS = DEFAULTS

    def __init__(self, w_o=None) -> None:
        super().__init__()
        w_o = self.DEFAULTS['w_o'] if w_o is None else w_o
        self.w_o = as6(w_o, 'w_o')
        if np.any(self.w_o <= 0):
            raise ConfigError('observer parameter w_o must be > 0')
        self.z = np.zeros((6, 3))
        self.dt = None
        self.Ad = None
        self.record = EsoState(self.init, self.z, np.zeros((3, 3)), np.zeros(3),
                               np.zeros((6, 3)))

    @property
    def params(self) -> dict:
        """The parameters in use, defaults applied (constructor keywords)."""
        return {'w_o': self.w_o.copy()}

    def prepare(self, dt: float) -> None:
        """Discretise for the period ``dt`` (s) unless already done (in place on the
        record's ``Phi``, ``Gam``, ``K``)."""
        if self.dt is None or abs(dt - self.dt) > 1e-12:
            self._discretise(float(dt))

    def _discretise(self, dt: float) -> None:
        Phi = np.array([[1.0, dt, 0.5 * dt * dt], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
        Gam = np.array([0.5 * dt * dt, dt, 0.0])
        K = np.zeros((6, 3))
        for i, w in enumerate(self.w_o):
            K[i] = gains(float(w), dt)
        self.dt = dt
        self.record.Phi[:] = Phi
        self.record.Gam[:] = Gam
        self.record.K[:] = K
        C = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
        self.Ad = np.array([(np.eye(3) - innovation_matrix(K[i]) @ C) @ Phi
                            for i in range(6)])

    def reset(self, x1=None, x2=None, d0=None) -> None:
        """Reset; with ``x1`` and ``x2`` given, start from them."""
        self.z[:] = 0.0
        if d0 is not None:
            self.z[:, 2] = np.asarray(d0, float)
        if x1 is not None and x2 is not None:
            self.z[:, 0] = np.asarray(x1, float)
            self.z[:, 1] = np.asarray(x2, float)
        self.init[0] = 0 if x1 is None or x2 is None else 1

    def update(self, dt, x1, x2, a_nom) -> np.ndarray:
        """Advance one step; return ``d_hat = z3`` (6,)."""
        if self.init[0]:
            self.prepare(float(dt))
        d = np.empty(6)
        eso_update(self.record, np.asarray(x1, float), np.asarray(x2, float),
                   np.asarray(a_nom, float), d)
        return d
