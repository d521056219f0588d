"""Linear extended state observer (the ADRC baseline's estimator).

Per channel (docs/observers.md#eso), with ``y = x1`` measured and
``b0 u = a_nom``::

    z1' = z2 + 3 w_o (y - z1)
    z2' = z3 + 3 w_o^2 (y - z1) + a_nom
    z3' = w_o^3 (y - z1),            d_hat = z3

Discrete form (one call per control period ``dt``): a predictor-corrector
("current") estimator on the exact discretisation of the chain
``z1' = z2, z2' = z3 + a_nom, z3' = 0`` (``a_nom`` held over the step)::

    z_pred = Phi z + Gamma a_nom,     z = z_pred + K (y - z1_pred)

with ``K`` placed by Ackermann's formula so that the error dynamics
``(I - K C) Phi`` have the triple eigenvalue ``exp(-w_o dt)``, the image of the
continuous ``(s + w_o)^3``. This is exact for the model (a constant ``d``
gives zero steady error even for a ramping ``y``), which a zero-order hold of
the continuous observer is not. The measured ``x2`` only initialises ``z2``.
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


@njit(cache=True)
def eso_step(x1, a_nom, z, Phi, Gam, K):
    """One ESO step on all channels, in place on ``z`` (6, 3): predict with ``Phi``,
    ``Gam`` and ``a_nom``, correct with the innovation on ``x1`` (angle channels
    3..5 wrapped to [-pi, pi))."""
    zp = np.empty(3)
    for i in range(z.shape[0]):
        for r in range(3):
            zp[r] = (z[i, 0] * Phi[r, 0] + z[i, 1] * Phi[r, 1] + z[i, 2] * Phi[r, 2]
                     + a_nom[i] * Gam[r])
        innov = x1[i] - zp[0]
        if i >= 3:
            innov = (innov + math.pi) % (2 * math.pi) - math.pi
        for r in range(3):
            z[i, r] = zp[r] + K[i, r] * innov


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
        eso_step(x1, a_nom, z, s.Phi, s.Gam, s.K)
    for i in range(6):
        d[i] = z[i, 2]


class ESO(Observer):
    """Third-order linear ESO on 6 channels.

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
        C = np.array([1.0, 0.0, 0.0])
        O = np.vstack([C @ Phi, C @ Phi @ Phi, C @ Phi @ Phi @ Phi])  # noqa: E741
        Oinv_e3 = np.linalg.solve(O, np.array([0.0, 0.0, 1.0]))
        K = np.zeros((6, 3))
        for i, w in enumerate(self.w_o):
            p = np.exp(-w * dt)
            # alpha(Phi) = (Phi - p I)^3
            M = Phi - p * np.eye(3)
            K[i] = (M @ M @ M) @ Oinv_e3
        self.dt = dt
        self.record.Phi[:] = Phi
        self.record.Gam[:] = Gam
        self.record.K[:] = K
        self.Ad = np.array([(np.eye(3) - np.outer(K[i], C)) @ Phi for i in range(6)])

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
