"""Sensor noise of the benchmark: seeded white Gaussian noise on the measured outputs.

Not a fault (it never sets the fault time): the output of a good onboard
state estimator, present in every shipped scenario (``noise:`` section of the
scenario, docs/faults.md#sensor-noise). One standard deviation per group, scaled by
``scale``:

- ``position`` (m): added to the world position ``x y z``;
- ``velocity`` (m/s): added to the world velocity ``vx vy vz``;
- ``attitude`` (rad): a small body-frame rotation ``q_meas = q (x) dq(n)``,
  ``dq = [n/2, 1]`` normalised, ``n ~ N(0, sigma^2 I_3)`` (no Euler round trip,
  no gimbal lock);
- ``body_rate`` (rad/s): added to the body rates ``p q r``.

Common random numbers: the draw of control tick ``k`` is a pure function of
``(seed, k)``. Ticks are grouped in blocks of :data:`BLOCK` ticks; block
``b`` is drawn from ``PCG64(SeedSequence([seed, STREAM, b]))`` as a
``(BLOCK, 12)`` standard-normal array (columns position, velocity, attitude,
body rate). So every controller of a comparison sees exactly the same noise
sequence, whatever it does, and the fault injector node (which is called once
per ``sim/odom`` message, possibly more than once per tick) and the offline
simulator produce bit-identical measurements.
"""
import math

import numpy as np
from numba import njit

from aftdo_ros.core.errors import ConfigError

#: Noise groups, their units, in the order of the 12 columns of a draw.
GROUPS = ('position', 'velocity', 'attitude', 'body_rate')
UNITS = {'position': 'm', 'velocity': 'm/s', 'attitude': 'rad', 'body_rate': 'rad/s'}
#: Default 1-sigma levels (docs/faults.md#sensor-noise).
DEFAULT_SIGMA = {'position': 0.005, 'velocity': 0.010, 'attitude': 0.002, 'body_rate': 0.003}
#: Seed stream of the noise (0..2 are the fault injector's schedule, wind, commands).
STREAM = 3
#: Ticks per generated block.
BLOCK = 1024


def parse_noise(data, where: str = 'noise') -> dict:
    """Validate a ``noise:`` mapping; return ``{group: sigma, ..., 'scale': K}``.

    Missing groups are 0 (no noise on them); ``scale`` defaults to 1. ``None``
    or an empty mapping means no noise.
    """
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f'{where}: must be a mapping of {", ".join(GROUPS)}, scale')
    out = {}
    for key in data:
        if key not in GROUPS + ('scale',):
            raise ConfigError(f'{where}.{key}: unknown key (known: {", ".join(GROUPS)}, scale)')
    for key in GROUPS + ('scale',):
        v = data.get(key, 1.0 if key == 'scale' else 0.0)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                or v < 0:
            raise ConfigError(f'{where}.{key}: must be a number >= 0, got {v!r}')
        out[key] = float(v)
    return out


@njit(cache=True, inline='always')
def apply_noise(y, n, s_pos, s_vel, s_att, s_rate, out):
    """Noisy copy of ``y`` (13,) into ``out``: ``n`` (12,) standard normals."""
    for i in range(3):
        out[i] = y[i] + s_pos * n[i]
        out[3 + i] = y[3 + i] + s_vel * n[3 + i]
        out[10 + i] = y[10 + i] + s_rate * n[9 + i]
    hx = 0.5 * s_att * n[6]
    hy = 0.5 * s_att * n[7]
    hz = 0.5 * s_att * n[8]
    qx, qy, qz, qw = y[6], y[7], y[8], y[9]
    # q (x) [h, 1]  (Hamilton product, xyzw)
    rx = qw * hx + qx + qy * hz - qz * hy
    ry = qw * hy - qx * hz + qy + qz * hx
    rz = qw * hz + qx * hy - qy * hx + qz
    rw = qw - qx * hx - qy * hy - qz * hz
    nrm = math.sqrt(rx * rx + ry * ry + rz * rz + rw * rw)
    out[6] = rx / nrm
    out[7] = ry / nrm
    out[8] = rz / nrm
    out[9] = rw / nrm


class SensorNoise:
    """White Gaussian measurement noise, a pure function of ``(seed, tick)``.

    Parameters
    ----------
    sigma : dict
        ``{position (m), velocity (m/s), attitude (rad), body_rate (rad/s),
        scale}`` as returned by :func:`parse_noise`.
    seed : int
        Scenario seed.
    dt_control : float
        Control period (s): ``k = round(t / dt_control)``.
    """

    def __init__(self, sigma: dict, seed: int, dt_control: float) -> None:
        sigma = parse_noise(sigma)
        k = sigma['scale']
        self.scale = k
        self.sigma = {g: sigma[g] for g in GROUPS}
        self._s = np.array([k * sigma[g] for g in GROUPS])
        self.seed = int(seed)
        self.dt = float(dt_control)
        self._block = -1
        self._draws = None
        self._out = np.empty(13)

    @property
    def sigmas(self) -> np.ndarray:
        """Scaled sigmas (4,): position (m), velocity (m/s), attitude (rad), body rate (rad/s)."""
        return self._s.copy()

    @property
    def enabled(self) -> bool:
        """True when any scaled sigma is > 0."""
        return bool(np.any(self._s > 0.0))

    def draws(self, n: int) -> np.ndarray:
        """The standard normals (n, 12) of ticks ``0 .. n - 1`` (rows of :meth:`draw`)."""
        blocks = []
        for b in range((int(n) + BLOCK - 1) // BLOCK):
            self.draw(b * BLOCK)
            blocks.append(self._draws.copy())
        return np.concatenate(blocks)[:n] if blocks else np.zeros((0, 12))

    def draw(self, k: int) -> np.ndarray:
        """The 12 standard normals of tick ``k`` (a view; do not modify)."""
        b, i = divmod(int(k), BLOCK)
        if b != self._block:
            rng = np.random.Generator(np.random.PCG64(
                np.random.SeedSequence([self.seed, STREAM, b])))
            self._draws = rng.standard_normal((BLOCK, 12))
            self._block = b
        return self._draws[i]

    def apply(self, t: float, y13) -> np.ndarray:
        """Noisy measurement (13,) of ``y13`` at time ``t`` (s); a new array."""
        y = np.asarray(y13, dtype=float)
        if not self.enabled:
            return y.copy()
        k = int(round(float(t) / self.dt))
        s = self._s
        out = np.empty(13)
        apply_noise(y, self.draw(k), s[0], s[1], s[2], s[3], out)
        return out

    def describe(self) -> dict:
        """JSON-able ``{'scale': K, 'sigma': {group: sigma}, 'units': ..., 'seed': s}``."""
        return {'scale': self.scale, 'sigma': dict(self.sigma), 'units': dict(UNITS),
                'seed': self.seed, 'stream': STREAM}
