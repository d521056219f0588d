"""Common interface of the disturbance observers.

Every observer estimates the lumped disturbance ``d`` (6,) of
docs/observers.md#lumped-disturbance on the six channels
``[x, y, z, phi, theta, psi]``: world-frame
translational acceleration (m/s^2) and Euler-angle acceleration (rad/s^2),
from the per-channel model ``x1' = x2``, ``x2' = a_nom + d``.

``update(dt, x1, x2, a_nom) -> d_hat`` takes

- ``dt`` (s): time since the previous update (the control period),
- ``x1`` (6,): measured position (world, m) and Euler angles (rad),
- ``x2`` (6,): measured world velocity (m/s) and Euler rates (rad/s),
- ``a_nom`` (6,): nominal model acceleration ``f + g u`` for the commanded
  (post-saturation) input applied over the last step,

and returns a new (6,) array. An observer ignores what it does not need.
The first call after ``reset()`` initialises the internal state from the
measurement and returns zeros (no estimate yet).
"""
import numpy as np

from aftdo_ros.core.errors import ConfigError


class Observer:
    """Base class: holds the initialisation flag ``init`` (1,) int (part of the
    observer's record ``record``, one named tuple of arrays the compiled step takes)."""

    name = 'base'

    def __init__(self) -> None:
        self.init = np.zeros(1, dtype=np.int64)

    @property
    def initialised(self) -> bool:
        """True once the state holds a sample (the next update is a step)."""
        return bool(self.init[0])

    def reset(self, x1: np.ndarray | None = None, x2: np.ndarray | None = None,
              d0: np.ndarray | None = None) -> None:
        """Forget the state; the next ``update`` re-initialises from data."""
        self.init[0] = 0

    def update(self, dt: float, x1: np.ndarray, x2: np.ndarray,
               a_nom: np.ndarray) -> np.ndarray:  # pragma: no cover - interface
        """Return the disturbance estimate (6,) after one step of ``dt`` s."""
        raise NotImplementedError


def as6(value, name: str) -> np.ndarray:
    """Broadcast a scalar or 6-sequence to a float (6,) array."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(6, float(arr))
    if arr.shape != (6,) or not np.all(np.isfinite(arr)):
        raise ConfigError(f'observer parameter {name!r} must be a number or 6 numbers, '
                          f'got {value!r}')
    return arr.copy()
