"""Vehicle constants (``VehicleParams``) and preset loading (``load_preset``).

A preset is a YAML file ``config/presets/<name>.yaml`` holding one mapping
with exactly the keys below (every key required; unknown keys are errors).
Values are validated; a missing, unknown, negative, NaN/inf or wrongly typed
value raises :class:`~aftdo_ros.core.errors.ConfigError` naming the key.

=====================  =========  ==============================================
key                    unit       meaning
=====================  =========  ==============================================
mass                   kg         vehicle mass ``m`` (> 0)
gravity                m/s^2      gravity ``g`` (> 0), acts along -z (ENU)
arm_length             m          rotor distance from the centre ``l`` (> 0)
inertia                kg m^2     body inertia diagonal ``[Ix, Iy, Iz]`` (> 0)
k_f                    N s^2      thrust coefficient, ``F_i = k_f Omega_i^2`` (> 0)
k_m                    N m s^2    drag-torque coefficient, ``Q_i = k_m Omega_i^2``
motor_time_constant    s          first-order motor lag ``tau_m`` (0 = no lag)
omega_min, omega_max   rad/s      rotor speed limits (``0 <= min < max``)
rotor_inertia          kg m^2     polar inertia ``I_r`` of one rotor (>= 0)
drag_translational     N s/m      ``K_t`` (3,), force ``-K_t v`` (world axes)
drag_rotational        N m s      ``K_r`` (3,), torque ``-K_r w`` (body axes)
drag_wind              N s/m      ``K_w`` (3,), force ``K_w (v_wind - v)`` (world)
layout                 -          ``'plus'`` or ``'x'`` (see plant.rotors)
spin                   -          (4,) of +1 (CCW seen from above) / -1 (CW)
=====================  =========  ==============================================

Drag coefficients act per world axis (a diagonal drag in the world frame);
this keeps the drag independent of attitude, which is what a lumped-disturbance
observer is expected to absorb.
"""
import copy
from dataclasses import dataclass, fields, replace
import math
import os
from pathlib import Path
from typing import Any, Mapping, Optional, Tuple, Union

import numpy as np

from aftdo_ros.core import paths
from aftdo_ros.core.errors import ConfigError

DEFAULT_PRESET = 'realistic'
_PRESET_CACHE = {}      # (resolved path, mtime, size) -> parsed YAML of a preset file

_VEC3 = ('inertia', 'drag_translational', 'drag_rotational', 'drag_wind')
_SCALARS_POS = ('mass', 'gravity', 'arm_length', 'k_f', 'omega_max')
_SCALARS_NONNEG = ('k_m', 'motor_time_constant', 'omega_min', 'rotor_inertia')
LAYOUTS = ('plus', 'x')


@dataclass(frozen=True)
class VehicleParams:
    """Every constant of the quadrotor plant (SI units; see the module table).

    Vectors are stored as tuples of floats (the dataclass is frozen and
    hashable); use the ``*_array`` properties or ``np.asarray`` for numpy.
    Build one with :func:`load_preset` (validated) or :meth:`from_dict`.
    """

    mass: float
    gravity: float
    arm_length: float
    inertia: Tuple[float, float, float]
    k_f: float
    k_m: float
    motor_time_constant: float
    omega_min: float
    omega_max: float
    rotor_inertia: float
    drag_translational: Tuple[float, float, float]
    drag_rotational: Tuple[float, float, float]
    drag_wind: Tuple[float, float, float]
    layout: str
    spin: Tuple[int, int, int, int]
    name: str = 'custom'

    # ------------------------------------------------------------- derived
    @property
    def c(self) -> float:
        """Drag-to-thrust ratio ``c = k_m / k_f`` (m): yaw torque per newton of thrust."""
        return self.k_m / self.k_f

    @property
    def tau_m(self) -> float:
        """Alias of ``motor_time_constant`` (s)."""
        return self.motor_time_constant

    @property
    def weight(self) -> float:
        """``m g`` (N)."""
        return self.mass * self.gravity

    @property
    def hover_thrust(self) -> float:
        """Thrust per rotor at hover, ``m g / 4`` (N)."""
        return 0.25 * self.mass * self.gravity

    @property
    def hover_speed(self) -> float:
        """Rotor speed at hover, ``sqrt(m g / (4 k_f))`` (rad/s)."""
        return math.sqrt(self.hover_thrust / self.k_f)

    @property
    def f_max(self) -> float:
        """Largest thrust of one rotor, ``k_f omega_max^2`` (N)."""
        return self.k_f * self.omega_max ** 2

    @property
    def f_min(self) -> float:
        """Smallest thrust of one rotor, ``k_f omega_min^2`` (N)."""
        return self.k_f * self.omega_min ** 2

    @property
    def thrust_headroom(self) -> float:
        """Ratio of the total maximum thrust to the weight, ``4 F_max / (m g)``."""
        return 4.0 * self.f_max / self.weight

    @property
    def inertia_array(self) -> np.ndarray:
        """``[Ix, Iy, Iz]`` (kg m^2) as a new array."""
        return np.array(self.inertia, dtype=float)

    @property
    def inertia_matrix(self) -> np.ndarray:
        """``diag(Ix, Iy, Iz)`` (kg m^2)."""
        return np.diag(self.inertia_array)

    @property
    def spin_array(self) -> np.ndarray:
        """Spin directions (4,), +1 CCW / -1 CW seen from above (body +z)."""
        return np.array(self.spin, dtype=float)

    # ------------------------------------------------------------ building
    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str = 'params') -> 'VehicleParams':
        """Validate a mapping with exactly the preset keys and build the parameters.

        Raises
        ------
        ConfigError
            Naming ``source`` and the bad key.
        """
        if not isinstance(data, Mapping):
            raise ConfigError(f'{source}: expected a mapping of parameters, '
                              f'got {type(data).__name__}')
        names = [f.name for f in fields(cls) if f.name != 'name']
        unknown = sorted(set(data) - set(names) - {'name'})
        if unknown:
            raise ConfigError(f'{source}: unknown key(s) {", ".join(map(str, unknown))} '
                              f'(known: {", ".join(names)})')
        missing = [k for k in names if k not in data]
        if missing:
            raise ConfigError(f'{source}: missing key(s) {", ".join(missing)}')
        vals = {}
        for key in _SCALARS_POS:
            vals[key] = _number(data[key], f'{source}: {key}', positive=True)
        for key in _SCALARS_NONNEG:
            vals[key] = _number(data[key], f'{source}: {key}', positive=False)
        for key in _VEC3:
            vals[key] = _vector3(data[key], f'{source}: {key}', positive=(key == 'inertia'))
        if vals['omega_min'] >= vals['omega_max']:
            raise ConfigError(f'{source}: omega_min: must be < omega_max '
                              f'({vals["omega_max"]}), got {vals["omega_min"]}')
        layout = data['layout']
        if not isinstance(layout, str) or layout not in LAYOUTS:
            raise ConfigError(f'{source}: layout: must be one of {", ".join(LAYOUTS)}, '
                              f'got {layout!r}')
        vals['layout'] = layout
        spin = data['spin']
        if (not isinstance(spin, (list, tuple, np.ndarray)) or len(spin) != 4
                or any(isinstance(s, bool) or s not in (1, -1) for s in spin)):
            raise ConfigError(f'{source}: spin: must be 4 values of +1 (CCW) or -1 (CW), '
                              f'got {spin!r}')
        vals['spin'] = tuple(int(s) for s in spin)
        name = data.get('name', source)
        vals['name'] = str(name)
        return cls(**vals)

    def to_dict(self) -> dict:
        """Plain-Python mapping (lists for vectors) that :meth:`from_dict` accepts."""
        out = {}
        for f in fields(self):
            v = getattr(self, f.name)
            out[f.name] = list(v) if isinstance(v, tuple) else v
        return out

    def with_overrides(self, overrides: Optional[Mapping[str, Any]] = None) -> 'VehicleParams':
        """Return a validated copy with some values replaced (e.g. ``{'mass': 2.1}``)."""
        if not overrides:
            return replace(self)
        data = self.to_dict()
        unknown = sorted(set(overrides) - set(data))
        if unknown:
            raise ConfigError(f'{self.name} overrides: unknown key(s) '
                              f'{", ".join(map(str, unknown))} (known: {", ".join(data)})')
        data.update(overrides)
        return VehicleParams.from_dict(data, source=f'{self.name} overrides')


def _number(value: Any, what: str, positive: bool) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ConfigError(f'{what}: must be a number, got {value!r}')
    v = float(value)
    if not math.isfinite(v):
        raise ConfigError(f'{what}: must be finite, got {v}')
    if positive and v <= 0.0:
        raise ConfigError(f'{what}: must be > 0, got {v}')
    if v < 0.0:
        raise ConfigError(f'{what}: must be >= 0, got {v}')
    return v


def _vector3(value: Any, what: str, positive: bool) -> Tuple[float, float, float]:
    if isinstance(value, (str, bytes)) or not hasattr(value, '__len__') or len(value) != 3:
        raise ConfigError(f'{what}: must be a list of 3 numbers, got {value!r}')
    return tuple(_number(v, f'{what}[{i}]', positive) for i, v in enumerate(value))


def load_preset(name_or_path: Union[str, Path] = DEFAULT_PRESET,
                overrides: Optional[Mapping[str, Any]] = None) -> VehicleParams:
    """Load and validate a vehicle preset, optionally overriding single values.

    Parameters
    ----------
    name_or_path : str or Path
        ``'realistic'`` (default), ``'paper'``, another name in
        ``config/presets/``, or a path to a YAML file.
    overrides : mapping, optional
        Keys of the preset to replace (validated the same way), e.g.
        ``{'mass': 2.1, 'inertia': [0.03, 0.03, 0.05]}`` for Monte Carlo runs.

    Raises
    ------
    ConfigError
        Unknown preset, unreadable YAML, or a bad/missing/unknown key (named).
    """
    import yaml    # lazy: only a preset file read needs the parser

    try:
        path = paths.resolve('presets', str(name_or_path))
    except FileNotFoundError as exc:
        raise ConfigError(f'preset: {exc}') from None
    label = f'preset {path.stem!r}'
    try:
        st = os.stat(path)
        key = (str(Path(path).resolve()), st.st_mtime_ns, st.st_size)
        if key not in _PRESET_CACHE:    # a campaign loads the same preset per run
            with open(path, encoding='utf-8') as fh:
                _PRESET_CACHE[key] = yaml.safe_load(fh)
        data = copy.deepcopy(_PRESET_CACHE[key])
    except (OSError, yaml.YAMLError) as exc:
        raise ConfigError(f'{label}: cannot read {path}: {exc}') from None
    if isinstance(data, dict):
        data = dict(data)
        data.setdefault('name', path.stem)
        if overrides:
            unknown = sorted(set(overrides) - {f.name for f in fields(VehicleParams)})
            if unknown:
                raise ConfigError(f'{label} overrides: unknown key(s) '
                                  f'{", ".join(map(str, unknown))}')
            data.update(overrides)
            label += ' (with overrides)'
    return VehicleParams.from_dict(data, source=label)
