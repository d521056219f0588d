"""Scenarios: what to fly, with which vehicle, faults, wind, rates and gains.

A scenario is a YAML mapping (``config/scenarios/<name>.yaml``)::

    name: paper_b                 # optional, default the file stem
    description: text
    preset: realistic             # vehicle preset (config/presets/)
    vehicle: {omega_max: 920.0}   # optional: preset parameters replaced (the plant's)
    duration: 20.0                # s
    seed: 1                       # seeds every random element (noise, Dryden)
    rates: {plant_dt: 0.001, control_hz: 250.0, position_hz: 50.0}
    reference:                    # hover point ...
      {kind: hover, position: [0.0, 0.0, 5.0], yaw: 0.0}
    #   ... or a circle (phase rate ramped up over `ramp` s from rest):
    #   {kind: circle, center: [0.0, 0.0], radius: 2.0, period: 10.0,
    #    altitude: 5.0, yaw: 0.0, ramp: 2.0}
    #   ... or a step from `position` to `target` at `start` s:
    #   {kind: step, position: [0.0, 0.0, 5.0], target: [3.0, 2.0, 5.0], start: 5.0}
    initial: {position: [0.0, 0.0, 5.0], yaw: 0.0}   # optional: default p_ref(0)
    wind: {kind: constant, velocity: [2.0, 1.0, 0.0]}  # or a list of wind specs
    faults: [ {kind: loe, motor: 2, efficiency: 0.9, start: 8.5}, ... ]
    limits: {tilt_max_deg: 35.0, saturation_limit_s: 2.0}   # reference_shaper: false: raw
    gains:                        # per family, per loop (defaults in controllers/laws.py,
      aftdo: {position: {k: 5.0}, attitude: {k: 60.0}}   # then config/gains/<family>.yaml)
    observers:                    # per observer, constructor keywords
      aftdo: {L_min: 5.0, mu: 0.01}
    command_filter: 40.0          # optional: command-filter bandwidth (rad/s), attitude.py
    noise:                        # sensor noise (core/faults/noise.py), 1 sigma; not a fault
      {position: 0.005, velocity: 0.010, attitude: 0.002, body_rate: 0.003}
    model:                        # controllers' + observers' nominal model, factor x truth
      {mass: 1.10, inertia: 0.85, k_f: 0.95, motor_time_constant: 1.5}   # or: exact
    fault_time: 8.5               # optional explicit fault time t_f (s) of the metrics
    estimator: shared             # or none (the raw measurement, the ablation): the state
                                  # estimator (docs/estimation.md); default shared

Every reference reaches the position loop through the reference shaper
(``core.controllers.shaper``: speed and acceleration limited, the same for
every family), so a step is flown as a time-optimal trapezoid.

Benchmark conditions (docs/faults.md#sensor-noise). ``noise`` and ``model`` are not
faults: the fault time is the explicit ``fault_time`` or else the earliest
start of the actuator and sensor faults other than ``sensor_noise``.
``noise_scale`` (``load_scenario(noise_scale=K)``, ``--noise-scale K``) scales
every sigma (0: no noise); ``model='exact'`` (``--model exact``) gives the
controllers the plant's own parameters.

Gains and observer parameters: the scenario's ``gains:`` and ``observers:``
replace, key by key, the tuned files ``config/gains/<family>.yaml`` of the
scenario's preset (``core.gainfiles``, docs/tuning.md), which replace the
built-in defaults; ``Scenario.gains`` and ``Scenario.observers`` hold the
layered result and ``Scenario.gains_files`` the files applied
(``load_scenario(shipped_gains=False)``: none, the built-in defaults).
Each family flies its tuned observer; the observer comparison (equal
bandwidths, the observer table on common data) uses
:meth:`Scenario.comparison_observers`: the scenario's own ``observers:``
alone, i.e. the observers' documented equal-bandwidth defaults
(docs/observers.md#equal-bandwidths).

Fault and wind specs are the format of docs/internals.md, parsed here once by
the fault package's parser (``core.faults.schedule.validate_spec``) into typed,
frozen specs (``core.faults.specs``): ``Scenario.faults`` and ``Scenario.wind``
are lists of those, used as they are by the injector. Efficiencies are on
rotor *speed* (thrust effectiveness is their square, docs/faults.md#actuator-faults).
Every error raises ConfigError naming the offending key.
"""
from dataclasses import dataclass, field, replace
import copy
import math
from typing import Any, Optional

import numpy as np

from aftdo_ros.core import gainfiles, paths, registry
from aftdo_ros.core.checks import finite_real, integer, is_finite_real
from aftdo_ros.core.errors import ConfigError
from aftdo_ros.core.faults.noise import GROUPS, UNITS, parse_noise
from aftdo_ros.core.faults.schedule import (ACTUATOR_KINDS, SENSOR_KINDS, WIND_KINDS,
                                            parse_specs)
from aftdo_ros.core.faults.specs import FaultSpec
from aftdo_ros.core.plant.quadrotor import hover_state
from aftdo_ros.core.plant.params import load_preset
from aftdo_ros.core.controllers.laws import gain_array
from aftdo_ros.core.observers import make_observer

#: Fault kinds that are not faults for the fault time (noise is a sensor model).
NOT_FAULT_KINDS = ('sensor_noise', 'constant', 'gust', 'dryden')

#: Longest run accepted, s of sim time (the tick arrays of a longer one fill the memory).
MAX_DURATION_S = 3600.0

KNOWN_KEYS = ('name', 'description', 'preset', 'duration', 'seed', 'rates', 'reference',
              'initial', 'wind', 'faults', 'limits', 'gains', 'observers',
              'command_filter', 'notes', 'noise', 'model', 'fault_time', 'estimator',
              'vehicle')
#: Vehicle parameters a ``model:`` section may scale (factor x the truth).
MODEL_KEYS = ('mass', 'inertia', 'k_f', 'k_m', 'motor_time_constant')


@dataclass
class Scenario:
    """A validated scenario (SI units; world ENU; see the module docstring)."""

    name: str
    preset: str
    duration: float
    seed: int
    plant_dt: float
    control_hz: float
    position_hz: float
    reference: dict
    initial: dict
    wind: list          # of typed wind specs (core.faults.specs), in file order
    faults: list        # of typed actuator/sensor specs, in file order
    tilt_max_deg: float = 35.0
    saturation_limit_s: float = 2.0
    reference_shaper: bool = True   # shape the reference (core.controllers.shaper)
    gains: dict = field(default_factory=dict)
    observers: dict = field(default_factory=dict)
    command_filter: float = 40.0
    description: str = ''
    source: str = ''
    params: Any = None          # VehicleParams (loaded from `preset`): the TRUE plant
    noise: dict = field(default_factory=dict)   # faults.noise.parse_noise of `noise:`
    model: dict = field(default_factory=dict)   # factors of MODEL_KEYS; {} = exact
    explicit_fault_time: Optional[float] = None
    estimator: str = registry.DEFAULT_ESTIMATOR   # the controllers' and observer's input
    gains_files: dict = field(default_factory=dict)   # {family: path} of core.gainfiles
    #: the scenario's own ``observers:`` section, without the gains files' layers
    own_observers: dict = field(default_factory=dict)

    def comparison_observers(self) -> 'Scenario':
        """This scenario with the observers of its own ``observers:`` section alone (no
        gains file): the observers' documented equal-bandwidth defaults, the common
        ground of the observer comparison (``analysis.seeds.observer_bandwidths``,
        ``analysis.observer_table``). Gains and everything else are unchanged."""
        return replace(self, observers=copy.deepcopy(self.own_observers))

    # ---------------------------------------------------------------- rates
    @property
    def control_dt(self) -> float:
        """Control period Tc (s)."""
        return 1.0 / self.control_hz

    @property
    def position_dt(self) -> float:
        """Position period Tp (s)."""
        return 1.0 / self.position_hz

    @property
    def substeps(self) -> int:
        """Plant RK4 steps per control tick, Tc / dt."""
        return int(round(self.control_dt / self.plant_dt))

    @property
    def position_every(self) -> int:
        """Control ticks per position tick, Tp / Tc."""
        return int(round(self.control_hz / self.position_hz))

    @property
    def n_ticks(self) -> int:
        """Control ticks in the run (``duration * control_hz``, rounded)."""
        return int(round(self.duration * self.control_hz))

    @property
    def fault_time(self) -> Optional[float]:
        """Fault time t_f (s): the explicit ``fault_time``, else the earliest start among
        the actuator and sensor faults that are not noise (``sensor_noise``); None if none."""
        if self.explicit_fault_time is not None:
            return float(self.explicit_fault_time)
        starts = [f.start for f in self.faults if f.kind not in NOT_FAULT_KINDS]
        return min(starts) if starts else None

    @property
    def fault_time_source(self) -> Optional[str]:
        """``'explicit'`` (the ``fault_time`` field), ``'schedule'`` or None."""
        if self.explicit_fault_time is not None:
            return 'explicit'
        return 'schedule' if self.fault_time is not None else None

    # ------------------------------------------------------------ benchmark
    @property
    def noise_scale(self) -> float:
        """Scale of every noise sigma (0 = no noise)."""
        return float(self.noise.get('scale', 1.0)) if self.noise else 0.0

    @property
    def model_exact(self) -> bool:
        """True when the controllers' nominal model is the plant itself."""
        return all(float(v) == 1.0 for v in self.model.values())

    @property
    def nominal_params(self):
        """The controllers' and observers' VehicleParams: the truth scaled by ``model``
        (built once per ``params`` object and ``model`` content: every stage asks)."""
        if self.model_exact:
            return self.params
        p = self.params
        key = tuple(self.model.items())
        hit = self.__dict__.get('_nominal')
        if hit is not None and hit[0] is p and hit[1] == key:
            return hit[2]
        ch = {}
        for name, f in key:
            if name == 'inertia':
                ch['inertia'] = [float(v) * f for v in p.inertia]
            else:
                ch[name] = float(getattr(p, name)) * f
        nominal = replace(p.with_overrides(ch), name=p.name)
        self.__dict__['_nominal'] = (p, key, nominal)
        return nominal

    def with_benchmark(self, noise_scale: Optional[float] = None,
                       model: Optional[str] = None,
                       estimator: Optional[str] = None) -> 'Scenario':
        """Copy with the noise scaled to ``noise_scale`` (None: unchanged), for
        ``model='exact'`` the exact nominal model (``'scenario'``/None: unchanged), and
        the state estimator ``estimator`` (``shared`` or ``none``; None: unchanged)."""
        changes = {}
        if estimator not in (None, ''):
            changes['estimator'] = registry.check_estimator(estimator)
        if noise_scale is not None:
            k = float(noise_scale)
            if not (math.isfinite(k) and k >= 0.0):
                raise ConfigError(f'noise_scale: must be a number >= 0, got {noise_scale!r}')
            noise = dict(self.noise) if self.noise else parse_noise({})
            noise['scale'] = k
            changes['noise'] = noise
        if model not in (None, '', 'scenario'):
            if model != 'exact':
                raise ConfigError(f"model: must be 'exact' or 'scenario', got {model!r}")
            changes['model'] = {}
        return replace(self, **changes) if changes else self

    def describe_noise(self) -> dict:
        """``{'scale': K, 'sigma': {...}, 'units': {...}, 'enabled': bool}`` (run/info, --json)."""
        sig = {g: float(self.noise.get(g, 0.0)) for g in GROUPS}
        k = self.noise_scale
        return {'scale': k, 'sigma': sig, 'units': dict(UNITS),
                'enabled': bool(k > 0.0 and any(v > 0.0 for v in sig.values()))}

    def describe_model(self) -> dict:
        """``{'exact': bool, 'factors': {key: factor}}`` (run/info, --json)."""
        return {'exact': self.model_exact,
                'factors': {k: float(self.model.get(k, 1.0)) for k in MODEL_KEYS}}

    # ------------------------------------------------------------ reference
    def reference_at(self, t: float):
        """Reference at time ``t`` (s): ``(p (3) m, v (3) m/s, a (3) m/s^2, yaw rad)``."""
        ref = self.reference
        if ref['kind'] == 'hover':
            p = np.array(ref['position'], float)
            return p, np.zeros(3), np.zeros(3), float(ref['yaw'])
        if ref['kind'] == 'step':
            p = np.array(ref['target'] if t >= ref['start'] else ref['position'], float)
            return p, np.zeros(3), np.zeros(3), float(ref['yaw'])
        c = ref['center']
        r, w, tr = ref['radius'], 2.0 * math.pi / ref['period'], ref['ramp']
        if tr > 0.0 and t < tr:
            th, thd, thdd = 0.5 * w * t * t / tr, w * t / tr, w / tr
        else:
            th, thd, thdd = w * (t - 0.5 * tr), w, 0.0
        ct, st = math.cos(th), math.sin(th)
        p = np.array([c[0] + r * ct, c[1] + r * st, ref['altitude']])
        v = np.array([-r * st * thd, r * ct * thd, 0.0])
        a = np.array([-r * ct * thd * thd - r * st * thdd,
                      -r * st * thd * thd + r * ct * thdd, 0.0])
        return p, v, a, float(ref['yaw'])

    def initial_state(self) -> np.ndarray:
        """Plant state (17,) at rest at the initial position, level, rotors at hover."""
        return hover_state(self.params, position=tuple(self.initial['position']),
                           yaw=float(self.initial['yaw']))

    def with_overrides(self, **changes) -> 'Scenario':
        """Copy with fields replaced (e.g. ``faults=...``, ``seed=...``).

        ``faults`` and ``wind`` may be typed specs or file-format mappings; the
        mappings go through the fault parser like a scenario file's.
        """
        for key in ('faults', 'wind'):
            if key in changes:
                changes[key] = fault_specs(changes[key], key)
        return replace(self, **changes)

    def info(self) -> dict:
        """JSON-able summary for ``run/info`` (rates, preset, vehicle limits)."""
        p = self.params
        return {
            'scenario': self.name, 'preset': self.preset, 'seed': self.seed,
            'duration_s': self.duration, 'plant_dt_s': self.plant_dt,
            'control_rate_hz': self.control_hz, 'position_rate_hz': self.position_hz,
            'fault_time_s': self.fault_time,
            'fault_time_source': self.fault_time_source,
            'noise': self.describe_noise(),
            'model': self.describe_model(),
            'estimator': self.estimator,
            'gains_files': dict(self.gains_files),
            'reference': copy.deepcopy(self.reference),
            'faults': [f.to_dict() for f in self.faults],
            'wind': [w.to_dict() for w in self.wind],
            'limits': {'omega_min': p.omega_min, 'omega_max': p.omega_max,
                       'tilt_max_deg': self.tilt_max_deg,
                       'saturation_limit_s': self.saturation_limit_s,
                       'reference_shaper': self.reference_shaper},
            'vehicle': {'mass': p.mass, 'omega_min': p.omega_min,
                        'omega_max': p.omega_max, 'hover_speed': p.hover_speed},
        }


# ------------------------------------------------------------------ parsing
def _num(d: dict, key: str, where: str, default=None, positive=False, nonneg=False):
    if key not in d or d[key] is None:
        if default is None:
            raise ConfigError(f'{where}.{key}: required')
        return float(default)
    v = finite_real(d[key], f'{where}.{key}')
    if positive and v <= 0:
        raise ConfigError(f'{where}.{key}: must be > 0, got {v!r}')
    if nonneg and v < 0:
        raise ConfigError(f'{where}.{key}: must be >= 0, got {v!r}')
    return float(v)


def _vec(d: dict, key: str, where: str, n: int, default=None) -> list:
    if key not in d or d[key] is None:
        if default is None:
            raise ConfigError(f'{where}.{key}: required')
        return list(default)
    v = d[key]
    try:
        arr = [float(x) for x in v]
    except (TypeError, ValueError):
        raise ConfigError(f'{where}.{key}: must be {n} numbers, got {v!r}') from None
    if len(arr) != n or not all(math.isfinite(x) for x in arr):
        raise ConfigError(f'{where}.{key}: must be {n} finite numbers, got {v!r}')
    return arr


def _mapping(v, where: str) -> dict:
    if v is None:
        return {}
    if not isinstance(v, dict):
        raise ConfigError(f'{where}: must be a mapping, got {type(v).__name__}')
    return v


def _parse_reference(ref: Any) -> dict:
    ref = _mapping(ref, 'reference')
    kind = ref.get('kind', 'hover')
    if kind == 'hover':
        extra = set(ref) - {'kind', 'position', 'yaw'}
        if extra:
            raise ConfigError(f'reference.{sorted(extra)[0]}: unknown key for a hover')
        return {'kind': 'hover', 'position': _vec(ref, 'position', 'reference', 3),
                'yaw': _num(ref, 'yaw', 'reference', 0.0)}
    if kind == 'circle':
        extra = set(ref) - {'kind', 'center', 'radius', 'period', 'altitude', 'yaw', 'ramp'}
        if extra:
            raise ConfigError(f'reference.{sorted(extra)[0]}: unknown key for a circle')
        return {'kind': 'circle', 'center': _vec(ref, 'center', 'reference', 2, (0.0, 0.0)),
                'radius': _num(ref, 'radius', 'reference', positive=True),
                'period': _num(ref, 'period', 'reference', positive=True),
                'altitude': _num(ref, 'altitude', 'reference', positive=True),
                'yaw': _num(ref, 'yaw', 'reference', 0.0),
                'ramp': _num(ref, 'ramp', 'reference', 2.0, nonneg=True)}
    if kind == 'step':
        extra = set(ref) - {'kind', 'position', 'target', 'start', 'yaw'}
        if extra:
            raise ConfigError(f'reference.{sorted(extra)[0]}: unknown key for a step')
        return {'kind': 'step', 'position': _vec(ref, 'position', 'reference', 3),
                'target': _vec(ref, 'target', 'reference', 3),
                'start': _num(ref, 'start', 'reference', nonneg=True),
                'yaw': _num(ref, 'yaw', 'reference', 0.0)}
    raise ConfigError(f"reference.kind: must be 'hover', 'circle' or 'step', got {kind!r}")


def fault_specs(v: Any, where: str) -> list:
    """The typed specs of a scenario's ``faults`` (``where='faults'``) or ``wind`` section.

    One mapping is a list of one; each entry goes through the fault parser
    (``validate_spec``; errors name ``faults[i].key``); ``faults`` takes the
    actuator and sensor kinds, ``wind`` the wind kinds.
    """
    if v is None:
        return []
    if isinstance(v, (dict, FaultSpec)):
        v = [v]
    if not isinstance(v, (list, tuple)):
        raise ConfigError(f'{where}: must be a list of specs')
    kinds = WIND_KINDS if where == 'wind' else ACTUATOR_KINDS + SENSOR_KINDS
    return parse_specs(v, prefix=where, kinds=kinds)


def _parse_model(v) -> dict:
    """Validate a ``model:`` section: ``exact``/None -> {}, else factors > 0 of MODEL_KEYS."""
    if v is None or v == 'exact':
        return {}
    if not isinstance(v, dict):
        raise ConfigError(f"model: must be 'exact' or a mapping of factors "
                          f"({', '.join(MODEL_KEYS)})")
    out = {}
    for key, f in v.items():
        if key not in MODEL_KEYS:
            raise ConfigError(f'model.{key}: unknown key (known: {", ".join(MODEL_KEYS)})')
        if not is_finite_real(f) or f <= 0:
            raise ConfigError(f'model.{key}: must be a factor > 0, got {f!r}')
        out[key] = float(f)
    return out


def _check_layered(gains: dict, observers: dict, files: dict, preset: str) -> None:
    """Validate the scenario's sections layered on the gains files (the combination)."""
    for fam, path in files.items():
        for loop, values in gains.get(fam, {}).items():
            gain_array(loop, fam, values, where=f'gains.{fam}.{loop} (on {path})',
                       preset=preset)
    for obs, kw in observers.items():
        kw = dict(kw)
        kw.pop('equal_bandwidth', None)
        try:
            make_observer(obs, kw)
        except ConfigError as exc:
            raise ConfigError(f'observers.{obs} (on the gains files): {exc}') from None


def scenario_from_dict(data: dict, source: str = 'scenario', preset: Optional[str] = None,
                       seed: Optional[int] = None, duration: Optional[float] = None,
                       name: Optional[str] = None, shipped_gains: bool = True,
                       gains_dir=None, estimator: Optional[str] = None) -> Scenario:
    """Validate a scenario mapping (see the module docstring) and load its preset.

    ``shipped_gains``: layer the tuned gains files of ``gains_dir`` (default
    ``config/gains``) under the scenario's ``gains:`` and ``observers:``
    (:func:`aftdo_ros.core.gainfiles.apply`; only files tuned with the run's
    estimator, ``estimator`` or else the scenario's); False: the built-in defaults.
    """
    data = _mapping(data, source)
    for key in data:
        if key not in KNOWN_KEYS:
            raise ConfigError(f'{source}: unknown key {key!r} (known: {", ".join(KNOWN_KEYS)})')
    preset_name = str(preset or data.get('preset') or 'realistic')
    params = load_preset(preset_name)
    vehicle = _mapping(data.get('vehicle'), 'vehicle')
    if vehicle:
        try:
            params = replace(params.with_overrides(vehicle), name=params.name)
        except ConfigError as exc:
            raise ConfigError(f'vehicle: {exc}') from None
    if duration is not None:
        dur = float(duration)
    else:
        dur = _num(data, 'duration', 'scenario', positive=True)
    if not (math.isfinite(dur) and 0 < dur <= MAX_DURATION_S):
        raise ConfigError(f'duration: must be in (0, {MAX_DURATION_S:g}] s, got {dur!r}')
    sd = integer(data.get('seed', 0) if seed is None else seed, 'seed', 0)
    rates = _mapping(data.get('rates'), 'rates')
    for key in rates:
        if key not in ('plant_dt', 'control_hz', 'position_hz'):
            raise ConfigError(f'rates.{key}: unknown key (plant_dt, control_hz, position_hz)')
    dt = _num(rates, 'plant_dt', 'rates', 0.001, positive=True)
    chz = _num(rates, 'control_hz', 'rates', 250.0, positive=True)
    phz = _num(rates, 'position_hz', 'rates', 50.0, positive=True)
    nsub = (1.0 / chz) / dt
    if abs(nsub - round(nsub)) > 1e-6 or round(nsub) < 1:
        raise ConfigError(f'rates.plant_dt: the control period 1/{chz:g} s must be an integer '
                          f'multiple of plant_dt = {dt:g} s')
    ratio = chz / phz
    if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
        raise ConfigError(f'rates.position_hz: control_hz ({chz:g}) must be an integer '
                          f'multiple of position_hz ({phz:g})')
    reference = _parse_reference(data.get('reference', {'kind': 'hover',
                                                        'position': [0.0, 0.0, 5.0]}))
    limits = _mapping(data.get('limits'), 'limits')
    for key in limits:
        if key not in ('tilt_max_deg', 'saturation_limit_s', 'reference_shaper'):
            raise ConfigError(f'limits.{key}: unknown key (tilt_max_deg, saturation_limit_s, '
                              'reference_shaper)')
    shaper = limits.get('reference_shaper', True)
    if not isinstance(shaper, bool):
        raise ConfigError(f'limits.reference_shaper: must be true or false, got {shaper!r}')
    tilt = _num(limits, 'tilt_max_deg', 'limits', 35.0, positive=True)
    if tilt >= 80.0:
        raise ConfigError(f'limits.tilt_max_deg: must be < 80, got {tilt!r}')
    sat_s = _num(limits, 'saturation_limit_s', 'limits', 2.0, positive=True)
    gains = _mapping(data.get('gains'), 'gains')
    for fam, g in gains.items():
        registry.check_controller(fam, f'gains.{fam}')
        for loop in _mapping(g, f'gains.{fam}'):
            if loop not in ('position', 'attitude'):
                raise ConfigError(f'gains.{fam}.{loop}: unknown loop (position, attitude)')
    for fam, g in gains.items():
        for loop, values in _mapping(g, f'gains.{fam}').items():
            gain_array(loop, fam, _mapping(values, f'gains.{fam}.{loop}'),
                       where=f'gains.{fam}.{loop}', preset=params.name)
    observers = _mapping(data.get('observers'), 'observers')
    for obs in observers:
        if obs not in registry.OBSERVERS:
            raise ConfigError(f'observers.{obs}: unknown observer (one of '
                              f'{", ".join(registry.OBSERVERS)})')
        try:
            kw = dict(_mapping(observers[obs], f'observers.{obs}'))
            if obs in ('eso', 'ndo'):
                kw.pop('equal_bandwidth', None)   # pipeline.observer_params
            make_observer(obs, kw)
        except ConfigError as exc:
            msg = str(exc)
            raise ConfigError(msg if msg.startswith('observers.') else
                              f'observers.{obs}: {msg}') from None
    own_observers = copy.deepcopy(observers)
    gains_files = {}
    if shipped_gains:
        run_est = registry.check_estimator(estimator or data.get('estimator'))
        gains, observers, gains_files = gainfiles.apply(params.name, gains, observers,
                                                        gains_dir, estimator=run_est)
        _check_layered(gains, observers, gains_files, params.name)
    faults = fault_specs(data.get('faults'), 'faults')
    wind = fault_specs(data.get('wind'), 'wind')
    noise = parse_noise(data.get('noise'))
    model = _parse_model(data.get('model'))
    t_f = None
    if data.get('fault_time') is not None:
        t_f = _num(data, 'fault_time', 'scenario', nonneg=True)
    ref_p = (reference['position'] if reference['kind'] == 'hover' else None)
    scen = Scenario(
        name=str(name or data.get('name') or source), preset=preset_name, duration=dur,
        seed=int(sd), plant_dt=dt, control_hz=chz, position_hz=phz, reference=reference,
        initial={}, wind=wind, faults=faults, tilt_max_deg=tilt, saturation_limit_s=sat_s,
        reference_shaper=shaper,
        gains=copy.deepcopy(gains), observers=copy.deepcopy(observers),
        command_filter=_num(data, 'command_filter', 'scenario', 40.0, positive=True),
        description=str(data.get('description', '')),
        source=str(source), params=params, noise=noise, model=model,
        explicit_fault_time=t_f, gains_files=gains_files, own_observers=own_observers,
        estimator=registry.check_estimator(data.get('estimator', registry.DEFAULT_ESTIMATOR)))
    if ref_p is None:
        ref_p = [float(v) for v in scen.reference_at(0.0)[0]]
    init = _mapping(data.get('initial'), 'initial')
    for key in init:
        if key not in ('position', 'yaw'):
            raise ConfigError(f'initial.{key}: unknown key (position, yaw)')
    scen.initial = {'position': _vec(init, 'position', 'initial', 3, ref_p),
                    'yaw': _num(init, 'yaw', 'initial', reference['yaw'])}
    return scen


def load_scenario(name_or_path: str, preset: Optional[str] = None, seed: Optional[int] = None,
                  duration: Optional[float] = None, noise_scale: Optional[float] = None,
                  model: Optional[str] = None, estimator: Optional[str] = None,
                  shipped_gains: bool = True, gains_dir=None) -> Scenario:
    """Load and validate a scenario by name (``config/scenarios/``) or path.

    Parameters
    ----------
    name_or_path : str
        ``'paper_b'`` or a path to a YAML file.
    preset, seed, duration : optional
        Override the scenario's preset name, seed and duration (s).
    noise_scale : float, optional
        Scale every noise sigma (0 = no noise); see :meth:`Scenario.with_benchmark`.
    model : str, optional
        ``'exact'``: the controllers' model is the plant (``'scenario'``: as written).
    estimator : str, optional
        ``'shared'`` or ``'none'`` (overrides the scenario's ``estimator:``).
    shipped_gains, gains_dir : optional
        Apply the tuned gains files (default: those of ``config/gains``); see
        :func:`scenario_from_dict`.

    Raises
    ------
    ConfigError
        Unknown scenario, unreadable YAML, or a bad key (named in the message).
    """
    data, path = paths.load_yaml('scenarios', name_or_path)
    scen = scenario_from_dict(data, source=path.stem, preset=preset, seed=seed,
                              duration=duration, name=None, shipped_gains=shipped_gains,
                              gains_dir=gains_dir, estimator=estimator)
    return scen.with_benchmark(noise_scale=noise_scale, model=model, estimator=estimator)
