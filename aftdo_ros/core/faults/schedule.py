"""Fault schedules: THE parser of fault and wind specs, into typed specs (core/faults/specs.py).

Every fault reaches the code through :func:`validate_spec` (the scenario
loader, fault schedules, the injector's live ``fault/command`` JSON, the
campaign overrides), so one bad input gives one message wherever it comes
from (only the location prefix differs: ``faults[2].motor``,
``command.fault.motor``). A schedule is a list of dicts (YAML/JSON/Python), one per fault, as in
docs/internals.md "Fault specs". Every spec has a ``kind``, a ``start`` time
(s, default 0), an optional ``end`` (s, ``null`` = never) and optionally an
``id`` (str) and a ``seed`` (int, random kinds only; default: derived from
the scenario seed and the fault's index). Keys per kind (defaults in
brackets; times in s, speeds in rad/s):

=================  ===========================================================
kind               keys
=================  ===========================================================
loe                motor 1..4, efficiency 0..1 (SPEED effectiveness alpha:
                   applied speed = alpha * command, thrust = alpha^2), ramp [0]
motor_failure      motor, ramp [0] (alpha = 0: speed and thrust are zero)
stuck_rotor        motor, speed [null = the command at onset]
sensor_bias        channel, value (channel units), ramp [0]
sensor_drift       channel, value (channel units per s, offset = value (t - start))
sensor_noise       channel, value (white-noise std, channel units), ramp [0]
sensor_freeze      channel or 'all' (hold the last output value, not flagged)
sensor_dropout     channel or 'all', probability [1.0] (per sample; a dropped
                   sample holds the last output value and is reported dropped)
constant           velocity [3] (world m/s), ramp [0]
gust               amplitude [3] (world m/s), duration (> 0): 1-cosine gust
dryden             airspeed (V > 0, m/s), altitude [5.0] (m), sigma (m/s, scalar
                   or [3] for u, v, w) or w20 (wind at 6 m, m/s), scale_lengths
                   [L_u, L_v, L_w] (m) [MIL-F-8785C low altitude from altitude],
                   mean [0, 0, 0] (world m/s), heading [mean wind direction or
                   0] (rad, direction of the longitudinal axis), dt [dt_control]
=================  ===========================================================

Sensor channels: ``x y z`` (world m), ``vx vy vz`` (world m/s), ``roll pitch
yaw`` (rad, ZYX Euler; the quaternion is rebuilt), ``p q r`` (body rad/s).

Validation raises :class:`ConfigError` naming the fault's index and field,
e.g. ``fault[2].efficiency: must be in [0, 1] ...``.
"""
import json
import math
from pathlib import Path
from typing import Any, Dict, Iterable, List, Optional, Sequence, Union

import numpy as np

from aftdo_ros.core.errors import ConfigError
from aftdo_ros.core.faults.specs import SPEC_TYPES, FaultSpec

ACTUATOR_KINDS = ('loe', 'motor_failure', 'stuck_rotor')
SENSOR_KINDS = ('sensor_bias', 'sensor_drift', 'sensor_noise', 'sensor_freeze',
                'sensor_dropout')
WIND_KINDS = ('constant', 'gust', 'dryden')
KINDS = ACTUATOR_KINDS + SENSOR_KINDS + WIND_KINDS
RANDOM_KINDS = ('sensor_noise', 'sensor_dropout', 'dryden')
CHANNELS = ('x', 'y', 'z', 'vx', 'vy', 'vz', 'roll', 'pitch', 'yaw', 'p', 'q', 'r')
HOLD_KINDS = ('sensor_freeze', 'sensor_dropout')

_COMMON = ('kind', 'start', 'end', 'id')
_KEYS = {
    'loe': ('motor', 'efficiency', 'ramp'),
    'motor_failure': ('motor', 'ramp'),
    'stuck_rotor': ('motor', 'speed'),
    'sensor_bias': ('channel', 'value', 'ramp'),
    'sensor_drift': ('channel', 'value'),
    'sensor_noise': ('channel', 'value', 'ramp', 'seed'),
    'sensor_freeze': ('channel',),
    'sensor_dropout': ('channel', 'probability', 'seed'),
    'constant': ('velocity', 'ramp'),
    'gust': ('amplitude', 'duration'),
    'dryden': ('airspeed', 'altitude', 'sigma', 'w20', 'scale_lengths', 'mean', 'heading',
               'dt', 'seed'),
}
_REQUIRED = {
    'loe': ('motor', 'efficiency'),
    'motor_failure': ('motor',),
    'stuck_rotor': ('motor',),
    'sensor_bias': ('channel', 'value'),
    'sensor_drift': ('channel', 'value'),
    'sensor_noise': ('channel', 'value'),
    'sensor_freeze': ('channel',),
    'sensor_dropout': ('channel',),
    'constant': ('velocity',),
    'gust': ('amplitude', 'duration'),
    'dryden': ('airspeed',),
}


def _num(spec: dict, key: str, where: str, lo: float = -math.inf, hi: float = math.inf,
         lo_open: bool = False, default: Any = ..., allow_none: bool = False,
         hint: str = '') -> Optional[float]:
    v = spec.get(key)
    if v is None:
        if key in spec and allow_none:
            return None
        if default is ...:
            raise ConfigError(f'{where}.{key}: missing')
        return default
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise ConfigError(f'{where}.{key}: must be a number{hint}, got {v!r}')
    v = float(v)
    if not math.isfinite(v):
        raise ConfigError(f'{where}.{key}: must be finite{hint}, got {v}')
    if v < lo or (lo_open and v <= lo) or v > hi:
        lo_s = '(' if lo_open else '['
        rng = (f'in {lo_s}{lo:g}, {hi:g}]' if math.isfinite(hi)
               else (f'> {lo:g}' if lo_open else f'>= {lo:g}'))
        raise ConfigError(f'{where}.{key}: must be {rng}{hint}, got {v:g}')
    return v


# Sanity bounds of physical inputs (no sensible flight beyond them).
MAX_WIND_MS = 100.0          # wind velocity/amplitude/mean per axis, m/s
MAX_ROTOR_SPEED = 1.0e4      # stuck-rotor speed, rad/s
MAX_SENSOR_VALUE = 1.0e3     # sensor bias/drift/noise value, SI units of the channel
MAX_TIME_S = 3600.0          # fault start/end, ramp and gust duration, s


def _vec(spec: dict, key: str, where: str, n: int = 3, default: Any = ...,
         nonneg: bool = False, bound: float = math.inf) -> Optional[List[float]]:
    if key not in spec or spec[key] is None:
        if default is ...:
            raise ConfigError(f'{where}.{key}: missing')
        return default
    v = spec[key]
    if isinstance(v, (str, bytes, dict)) or not hasattr(v, '__len__') or len(v) != n:
        raise ConfigError(f'{where}.{key}: must be a list of {n} numbers, got {v!r}')
    out = []
    for i, e in enumerate(v):
        if isinstance(e, bool) or not isinstance(e, (int, float, np.integer, np.floating)) \
                or not math.isfinite(float(e)):
            raise ConfigError(f'{where}.{key}[{i}]: must be a finite number, got {e!r}')
        if nonneg and float(e) < 0.0:
            raise ConfigError(f'{where}.{key}[{i}]: must be >= 0, got {float(e):g}')
        if abs(float(e)) > bound:
            raise ConfigError(f'{where}.{key}[{i}]: must be within +-{bound:g}, '
                              f'got {float(e):g}')
        out.append(float(e))
    return out


def validate_spec(raw: Any, index: Optional[int], prefix: str = 'fault',
                  kinds: Sequence[str] = KINDS) -> FaultSpec:
    """Validate one fault/wind spec and return it as its typed spec (``specs.SPEC_TYPES``).

    Parameters
    ----------
    raw : dict or FaultSpec
        The spec (file format, see the module docstring); a typed spec is
        already valid and returned as is when its kind is accepted here.
    index : int or None
        Its index, used in messages (``fault[3].motor``) and as seed stream;
        None names the spec by ``prefix`` alone (``command.fault.motor``).
    prefix : str
        Name used in messages (``'fault'``, ``'wind'``, ``'command.fault'``).
    kinds : sequence of str
        Kinds accepted here.

    Raises
    ------
    ConfigError
    """
    where = prefix if index is None else f'{prefix}[{index}]'
    if isinstance(raw, FaultSpec) and raw.kind in kinds:
        return raw
    if isinstance(raw, FaultSpec):
        raw = raw.to_dict()
    if not isinstance(raw, dict):
        raise ConfigError(f'{where}: must be a mapping with a "kind", got {raw!r}')
    kind = raw.get('kind')
    if kind not in kinds:
        raise ConfigError(f'{where}.kind: unknown kind {kind!r} (known kinds: '
                          f'{", ".join(kinds)})')
    allowed = _COMMON + _KEYS[kind]
    unknown = sorted(str(k) for k in raw if k not in allowed)
    if unknown:
        raise ConfigError(f'{where}: unknown key(s) {", ".join(unknown)} for kind {kind!r} '
                          f'(allowed: {", ".join(allowed)})')
    for key in _REQUIRED[kind]:
        if key not in raw or raw[key] is None:
            raise ConfigError(f'{where}.{key}: missing (required for kind {kind!r})')
    spec: Dict[str, Any] = {'kind': kind}
    spec['start'] = _num(raw, 'start', where, lo=0.0, hi=MAX_TIME_S, default=0.0)
    spec['end'] = _num(raw, 'end', where, lo=0.0, hi=MAX_TIME_S, default=None,
                       allow_none=True)
    if spec['end'] is not None and spec['end'] <= spec['start']:
        raise ConfigError(f'{where}.end: must be after start ({spec["start"]:g} s), '
                          f'got {spec["end"]:g}')
    if 'id' in raw and raw['id'] is not None:
        if not isinstance(raw['id'], str) or not raw['id']:
            raise ConfigError(f'{where}.id: must be a non-empty string, got {raw["id"]!r}')
        spec['id'] = raw['id']
    keys = _KEYS[kind]
    if 'motor' in keys:
        m = raw['motor']
        if isinstance(m, bool) or not isinstance(m, (int, np.integer)) or not 1 <= m <= 4:
            raise ConfigError(f'{where}.motor: must be an integer motor number 1..4, '
                              f'got {m!r}')
        spec['motor'] = int(m)
    if 'ramp' in keys:
        spec['ramp'] = _num(raw, 'ramp', where, lo=0.0, hi=MAX_TIME_S, default=0.0)
    if kind == 'loe':
        spec['efficiency'] = _num(
            raw, 'efficiency', where, lo=0.0, hi=1.0,
            hint=' (speed effectiveness alpha; thrust effectiveness is alpha^2)')
    elif kind == 'stuck_rotor':
        spec['speed'] = _num(raw, 'speed', where, lo=0.0, hi=MAX_ROTOR_SPEED, default=None,
                             allow_none=True, hint=' (rad/s)')
    if 'channel' in keys:
        ch = raw['channel']
        ok = CHANNELS + (('all',) if kind in HOLD_KINDS else ())
        if not isinstance(ch, str) or ch not in ok:
            raise ConfigError(f'{where}.channel: unknown channel {ch!r} (known: '
                              f'{", ".join(ok)})')
        spec['channel'] = ch
    if kind in ('sensor_bias', 'sensor_drift'):
        spec['value'] = _num(raw, 'value', where, lo=-MAX_SENSOR_VALUE, hi=MAX_SENSOR_VALUE)
    elif kind == 'sensor_noise':
        spec['value'] = _num(raw, 'value', where, lo=0.0, hi=MAX_SENSOR_VALUE,
                             hint=' (noise std)')
    elif kind == 'sensor_dropout':
        spec['probability'] = _num(raw, 'probability', where, lo=0.0, hi=1.0, default=1.0)
    elif kind == 'constant':
        spec['velocity'] = _vec(raw, 'velocity', where, bound=MAX_WIND_MS)
    elif kind == 'gust':
        spec['amplitude'] = _vec(raw, 'amplitude', where, bound=MAX_WIND_MS)
        spec['duration'] = _num(raw, 'duration', where, lo=0.0, lo_open=True, hi=MAX_TIME_S)
    elif kind == 'dryden':
        _dryden(raw, spec, where)
    if 'seed' in keys:
        s = raw.get('seed')
        if s is not None and (isinstance(s, bool) or not isinstance(s, (int, np.integer))
                              or s < 0):
            raise ConfigError(f'{where}.seed: must be a non-negative integer, got {s!r}')
        spec['seed'] = None if s is None else int(s)
    return _typed(spec)


def _typed(spec: Dict[str, Any]) -> FaultSpec:
    """The typed spec of a normalized mapping (vectors as tuples, ``end`` None as inf)."""
    kw = {k: (tuple(v) if isinstance(v, list) else v) for k, v in spec.items() if k != 'kind'}
    if kw['end'] is None:
        kw['end'] = math.inf
    return SPEC_TYPES[spec['kind']](**kw)


def _dryden(raw: dict, spec: dict, where: str) -> None:
    spec['airspeed'] = _num(raw, 'airspeed', where, lo=0.0, lo_open=True, hi=MAX_WIND_MS,
                            hint=' (m/s)')
    spec['altitude'] = _num(raw, 'altitude', where, lo=0.0, lo_open=True, default=5.0)
    sig = raw.get('sigma')
    if sig is not None and raw.get('w20') is not None:
        raise ConfigError(f'{where}.sigma: give either sigma or w20, not both')
    if sig is None and raw.get('w20') is None:
        raise ConfigError(f'{where}.sigma: missing (give sigma [m/s] or w20 [m/s])')
    if sig is not None:
        if isinstance(sig, (list, tuple)):
            spec['sigma'] = _vec(raw, 'sigma', where, nonneg=True, bound=MAX_WIND_MS)
        else:
            spec['sigma'] = [_num(raw, 'sigma', where, lo=0.0, hi=MAX_WIND_MS)] * 3
        spec['w20'] = None
    else:
        spec['w20'] = _num(raw, 'w20', where, lo=0.0, hi=MAX_WIND_MS)
        spec['sigma'] = None
    spec['scale_lengths'] = _vec(raw, 'scale_lengths', where, default=None)
    if spec['scale_lengths'] is not None:
        for i, v in enumerate(spec['scale_lengths']):
            if v <= 0.0:
                raise ConfigError(f'{where}.scale_lengths[{i}]: must be > 0, got {v:g}')
    spec['mean'] = _vec(raw, 'mean', where, default=[0.0, 0.0, 0.0], bound=MAX_WIND_MS)
    spec['heading'] = _num(raw, 'heading', where, default=None, allow_none=True)
    spec['dt'] = _num(raw, 'dt', where, lo=0.0, lo_open=True, default=None, allow_none=True)


def parse_specs(specs: Optional[Iterable[Any]], prefix: str = 'fault',
                kinds: Sequence[str] = KINDS) -> List[FaultSpec]:
    """Validate a list of specs into typed specs; ids must be unique. ``None`` is ``[]``."""
    if specs is None:
        return []
    if isinstance(specs, (dict, str, bytes)) or not hasattr(specs, '__iter__'):
        raise ConfigError(f'{prefix}s: must be a list of fault specs, got {specs!r}')
    out = [validate_spec(s, i, prefix, kinds) for i, s in enumerate(specs)]
    seen = set()
    for i, f in enumerate(out):
        if f.id is not None:
            if f.id in seen:
                raise ConfigError(f'{prefix}[{i}].id: duplicate id {f.id!r}')
            seen.add(f.id)
    return out


class FaultSchedule:
    """A validated list of fault (and optionally wind) specs.

    Build with ``FaultSchedule(specs)`` (a list of dicts) or :meth:`load`.

    Attributes
    ----------
    faults : list of FaultSpec
        Typed specs (``specs.py``), in schedule order (the index is the seed stream).
    """

    def __init__(self, specs: Optional[Iterable[Any]] = None, prefix: str = 'fault') -> None:
        self.faults = parse_specs(specs, prefix)

    def __len__(self) -> int:
        return len(self.faults)

    def __iter__(self):
        return iter(self.faults)

    def to_list(self) -> List[dict]:
        """The normalized specs (JSON-able mappings)."""
        return [f.to_dict() for f in self.faults]

    @classmethod
    def load(cls, source: Union[None, str, Path, Iterable[Any], dict, 'FaultSchedule']
             ) -> 'FaultSchedule':
        """Build from a schedule, a list of dicts, ``{'faults': [...]}``, or a YAML/JSON file.

        A string that is not an existing file is parsed as JSON/YAML text.
        """
        if isinstance(source, FaultSchedule):
            return source
        if isinstance(source, (str, Path)):
            source = _read_text_or_file(source)
        if isinstance(source, dict):
            unknown = sorted(str(k) for k in source if k != 'faults')
            if unknown:
                raise ConfigError(f'fault schedule: unknown key(s) {", ".join(unknown)} '
                                  f'(expected a list, or a mapping with "faults")')
            source = source.get('faults')
        return cls(source)


def _read_text_or_file(source: Union[str, Path]) -> Any:
    import yaml    # lazy: only a schedule given as a file or text needs the parser
    path = Path(source)
    try:
        is_file = path.is_file()
    except OSError:
        is_file = False
    if is_file:
        try:
            text = path.read_text(encoding='utf-8')
        except OSError as exc:
            raise ConfigError(f'fault schedule: cannot read {path}: {exc}') from None
    else:
        text = str(source)
    try:
        return json.loads(text)
    except ValueError:
        pass
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f'fault schedule: not valid YAML/JSON ({source}): {exc}') from None
