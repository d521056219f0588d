"""``FaultInjector``: everything the fault_injector_node does, ROS-free and deterministic.

It owns the fault schedule, the wind, the sensor and actuator fault models and
the runtime fault commands. The pipeline's ``InjectorStage`` and the
fault_injector_node call it unchanged; every call is plain Python/numpy on
(4,)/(13,) arrays (a few tens of microseconds at most).

Randomness: each random fault/wind draws from its own
``numpy.random.Generator(PCG64)``, seeded with ``SeedSequence([seed, stream,
index])`` (``stream`` 0 = schedule, 1 = wind specs, 2 = runtime commands;
``index`` its position) or with the spec's own ``seed``. The same seed and
the same call sequence give bit-identical outputs.

Runtime commands (JSON text, docs/internals.md)::

    {"op": "add", "fault": {spec}, "id": "name"?, "at": s?}
    {"op": "clear", "id": "name" | "all", "at": s?}

Limits (checked before the JSON is parsed): :data:`MAX_COMMAND_BYTES` bytes,
:data:`MAX_JSON_DEPTH` levels of nesting; ids of at most :data:`MAX_ID_CHARS`
printable characters; :data:`MAX_RUNTIME_FAULTS` added faults per run. Any
input is refused with a reason (never an exception), and a refused command
changes nothing.

``at`` (s, default: the latest time the injector has seen) is when the
command takes effect. An added fault without ``start`` starts at ``at``; one
with ``start`` keeps it but is not applied before ``at``. A cleared fault is
not applied from ``at`` on. A command is validated completely before anything
changes (atomic); on error nothing changes and ``(False, reason)`` returns.
"""
import json
import math
from typing import Any, Iterable, List, Optional, Tuple, Union

import numpy as np

from aftdo_ros.core.errors import ConfigError
from aftdo_ros.core.faults.actuator import ActuatorFault, apply_actuator_faults
from aftdo_ros.core.faults.schedule import (ACTUATOR_KINDS, KINDS, RANDOM_KINDS,
                                            SENSOR_KINDS, WIND_KINDS, FaultSchedule,
                                            parse_specs, validate_spec)
from aftdo_ros.core.faults.specs import FaultSpec
from aftdo_ros.core.faults.noise import SensorNoise
from aftdo_ros.core.faults.sensor import SensorFault, SensorFaults
from aftdo_ros.core.faults.wind import WindModel
from aftdo_ros.core.plant.params import VehicleParams, load_preset

STREAM_SCHEDULE, STREAM_WIND, STREAM_COMMAND = 0, 1, 2

# Limits on runtime commands, checked before the JSON is parsed (a command
# comes from any process on the ROS domain; none may exhaust the node).
MAX_COMMAND_BYTES = 16 * 1024   # UTF-8 size of one command
MAX_JSON_DEPTH = 16             # nesting of arrays/objects ({"op", "fault": {...}} is 2)
MAX_ID_CHARS = 64               # a fault id (echoed in later replies)
MAX_RUNTIME_FAULTS = 1000       # faults added by commands over a run
MAX_REASON_CHARS = 400          # a refusal reason (it may quote the input)


def clip(text: str, limit: int) -> str:
    """Return ``text`` cut to ``limit`` characters (with a note of the full length)."""
    if len(text) <= limit:
        return text
    return text[:max(0, limit - 40)] + f'... ({len(text)} characters)'


def json_depth(text: str, limit: int) -> int:
    """Return the nesting depth of arrays/objects in JSON ``text`` (stops once > ``limit``).

    A linear scan that skips string contents (with escapes); no parsing, so
    it cannot recurse however deep the input is.
    """
    depth = best = 0
    in_str = esc = False
    for ch in text:
        if in_str:
            if esc:
                esc = False
            elif ch == '\\':
                esc = True
            elif ch == '"':
                in_str = False
        elif ch == '"':
            in_str = True
        elif ch in '[{':
            depth += 1
            if depth > best:
                best = depth
                if best > limit:
                    return best
        elif ch in ']}':
            depth -= 1
    return best


def parse_command(text: Union[str, bytes, dict]) -> dict:
    """Return the command object of a runtime command, checking the limits first.

    Raises
    ------
    ConfigError
        Not text, larger than :data:`MAX_COMMAND_BYTES`, nested deeper than
        :data:`MAX_JSON_DEPTH`, not valid JSON, or not a JSON object.
    """
    if isinstance(text, dict):
        cmd = text
    else:
        if isinstance(text, (bytes, bytearray)):
            if len(text) > MAX_COMMAND_BYTES:
                raise ConfigError(f'command: {len(text)} bytes, more than the limit '
                                  f'{MAX_COMMAND_BYTES}')
            try:
                text = bytes(text).decode('utf-8')
            except UnicodeDecodeError as exc:
                raise ConfigError(f'command: not UTF-8 text: {exc}') from None
        if not isinstance(text, str):
            raise ConfigError(f'command: must be JSON text, got {type(text).__name__}')
        size = len(text.encode('utf-8', errors='surrogatepass'))
        if size > MAX_COMMAND_BYTES:
            raise ConfigError(f'command: {size} bytes, more than the limit {MAX_COMMAND_BYTES}')
        depth = json_depth(text, MAX_JSON_DEPTH)
        if depth > MAX_JSON_DEPTH:
            raise ConfigError(f'command: nested more than {MAX_JSON_DEPTH} levels deep')
        try:
            cmd = json.loads(text)
        except (TypeError, ValueError, RecursionError) as exc:
            raise ConfigError(f'command: not valid JSON: {exc}') from None
    if not isinstance(cmd, dict):
        raise ConfigError(f'command: must be a JSON object, got {clip(repr(cmd), 80)}')
    return cmd


def _check_id(value: Any, where: str) -> None:
    if value is not None and (not isinstance(value, str) or not value
                              or len(value) > MAX_ID_CHARS or not value.isprintable()):
        raise ConfigError(f'{where}: must be a non-empty printable string of at most '
                          f'{MAX_ID_CHARS} characters, got {clip(repr(value), 80)}')


def check_command(cmd: Union[str, bytes, dict]) -> None:
    """Validate a runtime command without the running injector (ConfigError naming the field).

    What can be checked offline: the limits, the op and its keys, ``at``, the
    ids and an added fault's spec, on a scratch injector of the default
    vehicle (a ``clear`` of an unknown id is only known to the running one).
    """
    cmd = parse_command(cmd)
    if cmd.get('op') == 'clear' and isinstance(cmd.get('id'), str):
        _check_id(cmd['id'], 'command.id')
        cmd = dict(cmd, id='all')
    ok, reason = FaultInjector(load_preset('realistic')).command(cmd)
    if not ok:
        raise ConfigError(reason)


def request_id(text: Union[str, bytes, dict]) -> Optional[str]:
    """Return the ``id`` of a runtime command for its reply, or None (never raises)."""
    try:
        cmd = parse_command(text)
        fid = cmd.get('id')
        _check_id(fid, 'id')
    except ConfigError:
        return None
    return fid


def fault_rng(seed: int, stream: int, index: int,
              spec_seed: Optional[int] = None) -> np.random.Generator:
    """The generator of one fault: PCG64 of ``spec_seed`` or of ``[seed, stream, index]``."""
    if spec_seed is not None:
        return np.random.Generator(np.random.PCG64(spec_seed))
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence([seed, stream, index])))


class _Entry:
    __slots__ = ('id', 'fault', 'model', 't_from', 't_until')

    def __init__(self, fid: str, fault: FaultSpec, model: Any, t_from: float = -math.inf,
                 t_until: float = math.inf) -> None:
        self.id = fid
        self.fault = fault
        self.model = model
        self.t_from = t_from
        self.t_until = t_until

    def active(self, t: float) -> bool:
        f = self.fault
        return (self.t_from <= t < self.t_until) and f.start <= t < f.end


class FaultInjector:
    """Sensor, actuator and wind faults of one vehicle.

    Parameters
    ----------
    params : VehicleParams
        Vehicle (for the rotor speed limits).
    schedule : FaultSchedule, list of FaultSpec or dict, str/Path (YAML/JSON), or None
        Faults (wind kinds allowed here too). Typed specs (``Scenario.faults``)
        are used as they are; dicts go through the one parser.
    wind_specs : list of FaultSpec or dict, optional
        Wind specs (constant, gust, dryden).
    seed : int
        Scenario seed.
    dt_control : float
        Control period (s): the default Dryden sample time.
    noise : dict, optional
        Sensor noise sigmas (``faults.noise.parse_noise``); applied to the true
        state before the sensor faults. Not a fault: never in :meth:`active`.
    """

    def __init__(self, params: VehicleParams,
                 schedule: Union[None, FaultSchedule, Iterable[dict], str] = None,
                 wind_specs: Optional[Iterable[dict]] = None, seed: int = 0,
                 dt_control: float = 0.004, noise: Optional[dict] = None) -> None:
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ConfigError(f'seed: must be a non-negative integer, got {seed!r}')
        if not (isinstance(dt_control, (int, float)) and math.isfinite(dt_control)
                and dt_control > 0.0):
            raise ConfigError(f'dt_control: must be a positive number of seconds, '
                              f'got {dt_control!r}')
        self.params = params
        self.seed = int(seed)
        self.dt_control = float(dt_control)
        faults = FaultSchedule.load(schedule).faults
        winds = parse_specs(wind_specs, prefix='wind', kinds=WIND_KINDS)
        self._entries: List[_Entry] = []
        self._n_cmd = 0
        ids = set()
        for stream, lst, tag in ((STREAM_SCHEDULE, faults, 'f'), (STREAM_WIND, winds, 'w')):
            for index, f in enumerate(lst):
                fid = f.id or f'{tag}{index}'
                if fid in ids:
                    raise ConfigError(f'{"fault" if tag == "f" else "wind"}[{index}].id: '
                                      f'duplicate id {fid!r}')
                ids.add(fid)
                self._entries.append(_Entry(fid, f, self._model(f, stream, index)))
        self._sensor = SensorFaults()
        self.noise = SensorNoise(noise or {}, self.seed, self.dt_control)
        self._t_latest = 0.0
        self._last_ids: Optional[Tuple[str, ...]] = None

    # ----------------------------------------------------------- internals
    def _model(self, f: FaultSpec, stream: int, index: int) -> Any:
        rng = (fault_rng(self.seed, stream, index, f.seed)
               if f.kind in RANDOM_KINDS else None)
        if f.kind in ACTUATOR_KINDS:
            return ActuatorFault(f)
        if f.kind in SENSOR_KINDS:
            return SensorFault(f, rng)
        return WindModel(f, rng, self.dt_control)

    @property
    def entries(self) -> Tuple[Any, ...]:
        """The schedule's entries in schedule order (``fault`` spec, ``model``, ``active(t)``)."""
        return tuple(self._entries)

    def see(self, t: float) -> float:
        """Note ``t`` (s) as seen (the time of a runtime command without ``at``); ``t``."""
        t = float(t)
        if t > self._t_latest:
            self._t_latest = t
        return t

    def _active(self, t: float, kinds) -> list:
        return [e.model for e in self._entries if e.fault.kind in kinds and e.active(t)]

    # ----------------------------------------------------------------- API
    def measure(self, t: float, x13: np.ndarray) -> np.ndarray:
        """Measured state ``y`` (13,) at ``t`` (s) from the true ``x[:13]`` (noise, then
        sensor faults)."""
        t = self.see(t)
        y = self.noise.apply(t, np.asarray(x13, dtype=float)[:13])
        return self._sensor.apply(t, y, self._active(t, SENSOR_KINDS))

    @property
    def dropped(self) -> Tuple[str, ...]:
        """Channels dropped (``sensor_dropout``) in the last :meth:`measure` call."""
        return self._sensor.dropped

    def actuate(self, t: float, omega_cmd: np.ndarray) -> np.ndarray:
        """Rotor speeds (4,) rad/s reaching the motors after actuator faults at ``t`` (s)."""
        t = self.see(t)
        return apply_actuator_faults(self._active(t, ACTUATOR_KINDS), t, omega_cmd,
                                     self.params.omega_min, self.params.omega_max)

    def speed_effectiveness(self, t: float) -> np.ndarray:
        """Per-motor speed effectiveness ``alpha`` (4,) of active LOE/failures (stuck: nan)."""
        alpha = np.ones(4)
        for m in self._active(t, ACTUATOR_KINDS):
            if m.fault.kind == 'stuck_rotor':
                alpha[m.motor] = math.nan
            else:
                alpha[m.motor] *= m.alpha(t)
        return alpha

    def wind(self, t: float) -> np.ndarray:
        """Wind velocity (3,) world m/s at ``t`` (s): the sum of the active wind specs."""
        t = self.see(t)
        w = np.zeros(3)
        for m in self._active(t, WIND_KINDS):
            w += m.velocity(t)
        return w

    def active(self, t: float) -> dict:
        """``{"t": t, "faults": [spec + {"id": ...}, ...]}`` of the faults/winds active at t."""
        return {'t': float(t),
                'faults': [dict(e.fault.to_dict(), id=e.id) for e in self._entries
                           if e.active(t)]}

    def active_ids(self, t: float) -> Tuple[str, ...]:
        """Ids of the faults/winds active at ``t``, in schedule order."""
        return tuple(e.id for e in self._entries if e.active(t))

    def changed(self, t: float) -> bool:
        """True when the active set at ``t`` differs from the one at the previous call.

        The first call compares with the empty set.
        """
        ids = self.active_ids(t)
        prev = self._last_ids if self._last_ids is not None else ()
        self._last_ids = ids
        return ids != prev

    @property
    def ids(self) -> Tuple[str, ...]:
        """Ids of every fault/wind known (active or not)."""
        return tuple(e.id for e in self._entries)

    def command(self, text: Union[str, bytes, dict]) -> Tuple[bool, str]:
        """Apply one runtime JSON command atomically; returns ``(ok, message)``."""
        try:
            msg = self._command(text)
        except ConfigError as exc:
            return False, clip(str(exc), MAX_REASON_CHARS)
        except (ValueError, TypeError, ArithmeticError, RecursionError) as exc:
            # e.g. an integer too large for a float: refused like any bad value
            return False, clip(f'command: invalid value: {type(exc).__name__}: {exc}',
                               MAX_REASON_CHARS)
        return True, msg

    def _command(self, text: Union[str, bytes, dict]) -> str:
        cmd = parse_command(text)
        op = cmd.get('op')
        allowed = {'add': ('op', 'fault', 'id', 'at'), 'clear': ('op', 'id', 'at')}
        if op not in allowed:
            raise ConfigError(f'command.op: must be "add" or "clear", got {op!r}')
        unknown = sorted(str(k) for k in cmd if k not in allowed[op])
        if unknown:
            raise ConfigError(f'command: unknown key(s) {", ".join(unknown)} for op {op!r} '
                              f'(allowed: {", ".join(allowed[op])})')
        at = cmd.get('at')
        if at is None:
            at = self._t_latest
        elif (isinstance(at, bool) or not isinstance(at, (int, float))
              or not math.isfinite(at) or at < 0.0):
            raise ConfigError(f'command.at: must be a time >= 0 s, got {at!r}')
        at = float(at)
        fid = cmd.get('id')
        _check_id(fid, 'command.id')
        known = self.ids
        if op == 'clear':
            if fid is None:
                raise ConfigError('command.id: missing (an id or "all")')
            if fid != 'all' and fid not in known:
                raise ConfigError(f'command.id: unknown id {fid!r} (known: '
                                  f'{", ".join(known) or "none"}, or "all")')
            for e in self._entries:
                if fid == 'all' or e.id == fid:
                    e.t_until = min(e.t_until, at)
            return f'cleared {fid} at t={at:g} s'
        raw = cmd.get('fault')
        if not isinstance(raw, dict):
            raise ConfigError(f'command.fault: must be a fault spec object, got {raw!r}')
        raw = dict(raw)
        spec_id = raw.get('id')
        _check_id(spec_id, 'command.fault.id')
        if self._n_cmd >= MAX_RUNTIME_FAULTS:
            raise ConfigError(f'command: {MAX_RUNTIME_FAULTS} faults already added by '
                              'commands in this run (the limit)')
        if fid is not None and spec_id is not None and spec_id != fid:
            raise ConfigError(f'command.id: {fid!r} differs from command.fault.id {spec_id!r}')
        if raw.get('start') is None:
            raw['start'] = at
        fault = validate_spec(raw, None, 'command.fault', KINDS)
        index = self._n_cmd
        fid = fid or spec_id or f'c{index}'
        if fid in known or fid == 'all':
            raise ConfigError(f'command.id: id {fid!r} already used (known: '
                              f'{", ".join(known)})')
        model = self._model(fault, STREAM_COMMAND, index)
        self._entries.append(_Entry(fid, fault, model, t_from=at))
        self._n_cmd += 1
        return f'added {fault.kind} id={fid} from t={max(at, fault.start):g} s'
