"""Typed fault and wind specs: one frozen dataclass per kind (docs/faults.md).

A spec is built only by the one parser,
:func:`aftdo_ros.core.faults.schedule.validate_spec` (scenario files, fault
schedules, the live ``fault/command`` JSON and the campaign overrides all go
through it), and turned back into the file format by :meth:`FaultSpec.to_dict`
(``validate_spec(spec.to_dict(), i) == spec``). Units: times in s, rotor
speeds in rad/s, wind in world ENU m/s, sensor values in the SI units of the
channel (``x y z`` m, ``vx vy vz`` m/s, ``roll pitch yaw`` rad, ``p q r``
body rad/s). Vectors are tuples (hashable, immutable); ``to_dict`` gives lists.
"""
from dataclasses import dataclass, fields
import math
from typing import Any, ClassVar, Dict, Optional, Tuple

Vec3 = Tuple[float, float, float]


@dataclass(frozen=True, kw_only=True)
class FaultSpec:
    """Fields every fault and wind spec has.

    Attributes
    ----------
    start : float
        Onset time (s, >= 0).
    end : float
        End time (s, > start); ``inf`` = never (``None`` in the file format).
    id : str or None
        Name given in the file or command (None: the injector names it).
    """

    kind: ClassVar[str] = ''
    start: float = 0.0
    end: float = math.inf
    id: Optional[str] = None

    def window(self, t: float) -> bool:
        """True when ``start <= t < end`` (t in s)."""
        return self.start <= t < self.end

    def to_dict(self) -> Dict[str, Any]:
        """The normalized file-format mapping (JSON-able; key order of the parser)."""
        out: Dict[str, Any] = {'kind': self.kind, 'start': self.start,
                               'end': None if math.isinf(self.end) else self.end}
        if self.id is not None:
            out['id'] = self.id
        for f in fields(self)[3:]:
            v = getattr(self, f.name)
            out[f.name] = list(v) if isinstance(v, tuple) else v
        return out


@dataclass(frozen=True, kw_only=True)
class ActuatorSpec(FaultSpec):
    """An actuator fault on one motor.

    Attributes
    ----------
    motor : int
        Motor number 1..4 (docs/physics.md rotor layout).
    """

    motor: int


@dataclass(frozen=True, kw_only=True)
class Loe(ActuatorSpec):
    """Loss of effectiveness: applied speed = alpha * command (thrust alpha^2).

    Attributes
    ----------
    ramp : float
        Time (s) over which alpha goes linearly from 1 to ``efficiency`` (0: a step).
    efficiency : float
        Final SPEED effectiveness alpha, in [0, 1].
    """

    kind: ClassVar[str] = 'loe'
    ramp: float = 0.0
    efficiency: float


@dataclass(frozen=True, kw_only=True)
class MotorFailure(ActuatorSpec):
    """Motor failure: a ``loe`` with efficiency 0 (speed and thrust zero).

    Attributes
    ----------
    ramp : float
        Time (s) over which the speed effectiveness goes from 1 to 0.
    """

    kind: ClassVar[str] = 'motor_failure'
    ramp: float = 0.0


@dataclass(frozen=True, kw_only=True)
class StuckRotor(ActuatorSpec):
    """Stuck rotor: the motor command is frozen.

    Attributes
    ----------
    speed : float or None
        Frozen command (rad/s, 0..1e4); None = the command seen at onset.
    """

    kind: ClassVar[str] = 'stuck_rotor'
    speed: Optional[float] = None


@dataclass(frozen=True, kw_only=True)
class SensorSpec(FaultSpec):
    """A sensor fault on one measured channel (``all``: every channel, hold kinds only)."""


@dataclass(frozen=True, kw_only=True)
class SensorBias(SensorSpec):
    """Constant additive offset.

    Attributes
    ----------
    ramp : float
        Time (s) over which the offset grows linearly to ``value``.
    channel : str
        One of ``CHANNELS``.
    value : float
        Offset in the channel's units (|value| <= 1e3).
    """

    kind: ClassVar[str] = 'sensor_bias'
    ramp: float = 0.0
    channel: str
    value: float


@dataclass(frozen=True, kw_only=True)
class SensorDrift(SensorSpec):
    """Linearly growing offset ``value * (t - start)``.

    Attributes
    ----------
    channel : str
    value : float
        Drift rate, channel units per s.
    """

    kind: ClassVar[str] = 'sensor_drift'
    channel: str
    value: float


@dataclass(frozen=True, kw_only=True)
class SensorNoiseFault(SensorSpec):
    """Extra white noise on one channel (a fault; the benchmark noise is ``noise:``).

    Attributes
    ----------
    ramp : float
        Time (s) over which the std grows linearly to ``value``.
    channel : str
    value : float
        Noise std, channel units (>= 0).
    seed : int or None
        Own generator seed (None: derived from the scenario seed and index).
    """

    kind: ClassVar[str] = 'sensor_noise'
    ramp: float = 0.0
    channel: str
    value: float
    seed: Optional[int] = None


@dataclass(frozen=True, kw_only=True)
class SensorFreeze(SensorSpec):
    """The channel holds its last output value (not flagged).

    Attributes
    ----------
    channel : str
        A channel or ``'all'``.
    """

    kind: ClassVar[str] = 'sensor_freeze'
    channel: str


@dataclass(frozen=True, kw_only=True)
class SensorDropout(SensorSpec):
    """Samples dropped at random: a dropped sample holds the last value and is reported.

    Attributes
    ----------
    channel : str
        A channel or ``'all'``.
    probability : float
        Drop probability per sample, in [0, 1].
    seed : int or None
    """

    kind: ClassVar[str] = 'sensor_dropout'
    channel: str
    probability: float = 1.0
    seed: Optional[int] = None


@dataclass(frozen=True, kw_only=True)
class WindSpec(FaultSpec):
    """A wind component (world ENU m/s); the active ones add up."""


@dataclass(frozen=True, kw_only=True)
class ConstantWind(WindSpec):
    """Constant wind.

    Attributes
    ----------
    ramp : float
        Time (s) over which the wind grows linearly to ``velocity``.
    velocity : tuple of 3 float
        World m/s (|v_i| <= 100).
    """

    kind: ClassVar[str] = 'constant'
    ramp: float = 0.0
    velocity: Vec3


@dataclass(frozen=True, kw_only=True)
class Gust(WindSpec):
    """1-cosine gust ``0.5 amplitude (1 - cos(2 pi (t - start) / duration))``.

    Attributes
    ----------
    amplitude : tuple of 3 float
        Peak wind, world m/s.
    duration : float
        Gust length (s, > 0).
    """

    kind: ClassVar[str] = 'gust'
    amplitude: Vec3
    duration: float


@dataclass(frozen=True, kw_only=True)
class Dryden(WindSpec):
    """Dryden turbulence (MIL-F-8785C low altitude) around a mean wind.

    Attributes
    ----------
    airspeed : float
        V (m/s, > 0) of the shaping filters.
    altitude : float
        m (> 0), for the default scale lengths.
    sigma : tuple of 3 float or None
        Std of u, v, w (m/s); None when ``w20`` is given.
    w20 : float or None
        Wind at 6 m (m/s) giving sigma; None when ``sigma`` is given.
    scale_lengths : tuple of 3 float or None
        L_u, L_v, L_w (m); None = from ``altitude``.
    mean : tuple of 3 float
        Mean wind, world m/s.
    heading : float or None
        Direction of the longitudinal axis (rad); None = of the mean wind (or 0).
    dt : float or None
        Sample time (s); None = the control period.
    seed : int or None
    """

    kind: ClassVar[str] = 'dryden'
    airspeed: float
    altitude: float = 5.0
    sigma: Optional[Vec3] = None
    w20: Optional[float] = None
    scale_lengths: Optional[Vec3] = None
    mean: Vec3 = (0.0, 0.0, 0.0)
    heading: Optional[float] = None
    dt: Optional[float] = None
    seed: Optional[int] = None


#: The spec class of each kind, in ``KINDS`` order.
SPEC_TYPES: Dict[str, type] = {c.kind: c for c in (
    Loe, MotorFailure, StuckRotor, SensorBias, SensorDrift, SensorNoiseFault, SensorFreeze,
    SensorDropout, ConstantWind, Gust, Dryden)}
