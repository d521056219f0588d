"""Linear extended state observer (the ADRC baseline's estimator).

Per channel (CONTROL.md section 5), with ``y = x1`` measured and
``b0 u = a_nom``::

    z1' = z2 + 3 w_o (y - z1)
    z2' = z3 + 3 w_o^2 (y - z1) + a_nom
    z3' = w_o^3 (y - z1),            d_hat = z3

The observer is linear, so it is discretised exactly (zero-order hold on
``y`` and ``a_nom`` over the step) with a matrix exponential computed once
per distinct ``dt``. Characteristic polynomial ``(s + w_o)^3``. The measured
``x2`` is used only to initialise ``z2``.
"""
import numpy as np
from scipy.linalg import expm

from .base import Observer, as6


class ESO(Observer):
    """Third-order linear ESO on 6 channels.

    Parameters
    ----------
    w_o : float or (6,)
        Observer bandwidth (rad/s) per channel, typically 3..5 times the
        controller bandwidth.
    """

    name = 'eso'

    def __init__(self, w_o=(15.0, 15.0, 15.0, 60.0, 60.0, 60.0)) -> None:
        super().__init__()
        from aftdo_ros.core.errors import ConfigError
        self.w_o = as6(w_o, 'w_o')
        if np.any(self.w_o <= 0):
            raise ConfigError('observer parameter w_o must be > 0')
        self.z = np.zeros((6, 3))
        self._dt = None
        self._Ad = None
        self._Bd = None

    def _discretise(self, dt: float) -> None:
        Ad = np.zeros((6, 3, 3))
        Bd = np.zeros((6, 3, 2))
        for i, w in enumerate(self.w_o):
            A = np.array([[-3 * w, 1, 0], [-3 * w ** 2, 0, 1], [-w ** 3, 0, 0]])
            B = np.array([[3 * w, 0], [3 * w ** 2, 1], [w ** 3, 0]])
            M = np.zeros((5, 5))
            M[:3, :3] = A
            M[:3, 3:] = B
            E = expm(M * dt)
            Ad[i] = E[:3, :3]
            Bd[i] = E[:3, 3:]
        self._dt, self._Ad, self._Bd = dt, Ad, Bd

    def reset(self, x1=None, x2=None, d0=None) -> None:
        """Reset; with ``x1`` and ``x2`` given, start from them."""
        self.z[:] = 0.0
        if d0 is not None:
            self.z[:, 2] = np.asarray(d0, float)
        if x1 is not None and x2 is not None:
            self.z[:, 0] = np.asarray(x1, float)
            self.z[:, 1] = np.asarray(x2, float)
            self._initialised = True
        else:
            self._initialised = False

    def update(self, dt, x1, x2, a_nom) -> np.ndarray:
        """Advance one step; return ``d_hat = z3`` (6,)."""
        x1 = np.asarray(x1, float)
        if not self._initialised:
            self.z[:, 0] = x1
            self.z[:, 1] = np.asarray(x2, float)
            self._initialised = True
            return self.z[:, 2].copy()
        if self._dt is None or abs(dt - self._dt) > 1e-12:
            self._discretise(float(dt))
        # unwrap the angle channels so z1 follows y across +-pi
        y = x1.copy()
        y[3:] = self.z[3:, 0] + (y[3:] - self.z[3:, 0] + np.pi) % (2 * np.pi) - np.pi
        u = np.stack([y, np.asarray(a_nom, float)], axis=1)  # (6, 2)
        self.z = np.einsum('cij,cj->ci', self._Ad, self.z) + np.einsum('cij,cj->ci',
                                                                       self._Bd, u)
        return self.z[:, 2].copy()
