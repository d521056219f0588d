"""Sensor fault models on the measured state ``y`` (13,) = ``[p, v, q, w]``.

Channels (docs/faults.md#sensor-faults): ``x y z`` world position (m), ``vx vy vz``
world velocity (m/s), ``roll pitch yaw`` ZYX Euler angles (rad; the faulted
angles are turned back into the quaternion of ``y``), ``p q r`` body rates
(rad/s). Per active fault at time ``t``:

* ``sensor_bias``: ``+ r(t) value`` (a step, or ramped over ``ramp`` s).
* ``sensor_drift``: ``+ value (t - start)`` (value in units per second).
* ``sensor_noise``: ``+ r(t) value n``, ``n ~ N(0, 1)`` drawn per call from the
  fault's own seeded generator.
* ``sensor_freeze``: output the channel's last output value (silent).
* ``sensor_dropout``: each sample is dropped with ``probability`` (drawn from
  the fault's generator); a dropped sample holds the last output value and is
  reported in :attr:`SensorFaults.dropped`.

Additive faults are applied first, holds last. When no attitude channel is
faulted the quaternion passes through untouched (no Euler round trip).
"""
from typing import Iterable, List, Optional, Tuple

import numpy as np

from aftdo_ros.core import rotation
from aftdo_ros.core.faults.actuator import ramp_fraction
from aftdo_ros.core.faults.schedule import CHANNELS, HOLD_KINDS
from aftdo_ros.core.faults.specs import SensorSpec
from aftdo_ros.core.faults.wires import offsets_kernel

#: Index into the 12-channel vector ``[x, y, z, vx, vy, vz, roll, pitch, yaw, p, q, r]``.
CHANNEL_INDEX = {name: i for i, name in enumerate(CHANNELS)}
#: Channel (0..11) -> its index in ``y`` (13,); -1 for the Euler angles (they live in
#: the quaternion ``y[6:10]``, so their offsets are added in Euler space).
Y_INDEX = (0, 1, 2, 3, 4, 5, -1, -1, -1, 10, 11, 12)


def channels_of(y13: np.ndarray) -> np.ndarray:
    """The 12 channel values ``[x, y, z, vx, vy, vz, roll, pitch, yaw, p, q, r]`` of ``y``."""
    y = np.asarray(y13, dtype=float)
    return np.concatenate([y[0:6], rotation.quat_to_euler(y[6:10]), y[10:13]])


class SensorFault:
    """Run-time state of one sensor fault (its generator for random kinds).

    Parameters
    ----------
    fault : SensorSpec
        A typed spec of a sensor kind.
    rng : numpy.random.Generator, optional
        Required for ``sensor_noise`` and ``sensor_dropout``.
    """

    def __init__(self, fault: SensorSpec, rng: Optional[np.random.Generator] = None) -> None:
        self.fault = fault
        self.kind = fault.kind
        ch = fault.channel
        self.channels: Tuple[int, ...] = (tuple(range(12)) if ch == 'all'
                                          else (CHANNEL_INDEX[ch],))
        self.rng = rng

    def offset(self, t: float) -> float:
        """Additive offset at ``t`` (bias, drift, noise; 0 for holds). Draws noise."""
        s = self.fault
        if self.kind == 'sensor_bias':
            return ramp_fraction(s.start, s.ramp, t) * s.value
        if self.kind == 'sensor_drift':
            return s.value * (t - s.start)
        if self.kind == 'sensor_noise':
            return ramp_fraction(s.start, s.ramp, t) * s.value * float(self.rng.standard_normal())
        return 0.0

    def holds(self) -> bool:
        """For hold kinds: True when this sample is held (freeze: always). Draws for dropout."""
        if self.kind == 'sensor_freeze':
            return True
        if self.kind == 'sensor_dropout':
            p = self.fault.probability
            return p >= 1.0 or float(self.rng.random()) < p
        return False


class SensorFaults:
    """Applies a set of active sensor faults to measurements; remembers the last output.

    Attributes
    ----------
    dropped : tuple of str
        Channels dropped (held by ``sensor_dropout``) in the last :meth:`apply`.
    """

    def __init__(self) -> None:
        self._last: Optional[np.ndarray] = None
        self.dropped: Tuple[str, ...] = ()

    def apply(self, t: float, y13: np.ndarray, faults: Iterable[SensorFault]) -> np.ndarray:
        """Return the faulted measurement (13,) of the true ``y13`` at time ``t`` (s).

        ``faults`` are the sensor faults active at ``t``, in schedule order
        (the order fixes the random draws, so it must be deterministic).
        """
        y = np.array(y13, dtype=float)
        faults = list(faults)
        ch = channels_of(y)
        if not faults:
            self._last = ch
            self.dropped = ()
            return y
        held: List[int] = []
        dropped: List[str] = []
        adds = []
        for f in faults:
            if f.kind in HOLD_KINDS:
                if f.holds():
                    held.extend(f.channels)
                    if f.kind == 'sensor_dropout':
                        dropped.extend(CHANNELS[i] for i in f.channels)
            else:
                adds.append((f.channels[0], f.offset(t)))
        # the additive faults: the one kernel the compiled loop runs (wires.offsets_kernel)
        # on y's own entries, in schedule order; Euler channels in Euler space
        eul = ch[6:9].copy()
        lin = [(Y_INDEX[c], off) for c, off in adds if Y_INDEX[c] >= 0]
        if lin:
            offsets_kernel(y, np.array([i for i, _ in lin], dtype=np.int64),
                           np.ones(len(lin), dtype=np.bool_),
                           np.array([off for _, off in lin]))
        for c, off in adds:
            if Y_INDEX[c] < 0:
                eul[c - 6] += off
        out = np.concatenate([y[0:6], eul, y[10:13]])
        if held and self._last is not None:
            idx = sorted(set(held))
            out[idx] = self._last[idx]
        y[0:6] = out[0:6]
        y[10:13] = out[9:12]
        if np.any(out[6:9] != ch[6:9]):
            y[6:10] = rotation.euler_to_quat(out[6:9])
        self._last = out
        self.dropped = tuple(dict.fromkeys(dropped))
        return y
