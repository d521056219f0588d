"""One run's signals on the control-tick grid: the run type every part shares.

:class:`RunData` is what the offline simulator returns (``core.simulator``
returns a :class:`RunData` subclass with the simulator's verdicts), what the
bag loader (``analysis.rundata.load_run``) returns, and what the metrics
(``core.metrics``) and figures work on. :class:`TickRecord` is one tick of it,
with the same field names, as the simulator hands it to a sink (a bag
writer) while it runs.

Conventions: SI units, world frame ENU (z up), ZYX Euler angles
``[roll, pitch, yaw]`` in rad, quaternions ``[x, y, z, w]``, times in s.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Iterator, Optional

import numpy as np

from aftdo_ros.core import rotation
from aftdo_ros.core.faults.schedule import WIND_KINDS as SCHEDULE_WIND_KINDS

__all__ = ['RunData', 'TickRecord', 'fault_time', 'WIND_KINDS', 'NOT_FAULT_KINDS']


@dataclass
class TickRecord:
    """One control tick of a run (the fields of :class:`RunData` at tick k); SI units.

    Attributes
    ----------
    t : float
        Tick time t_k, s.
    state : ndarray (17,)
        True plant state ``[p, v (world), q xyzw, w (body), Omega]``.
    d_true : ndarray (6,)
        True lumped disturbance at ``t_k``.
    y : ndarray (13,)
        Measured state (after sensor faults).
    d_hat : ndarray (6,) or None
        Observer estimate (None: no estimator).
    pos_ref : ndarray (3,)
        Position reference, m, world.
    yaw_ref : float
        Yaw reference, rad.
    q_d : ndarray (4,) or None
        Desired attitude (``control/attitude_setpoint``), xyzw (None: not known).
    thrust_sp : float or None
        Collective thrust setpoint, N (None: not known).
    position_tick : bool
        The position loop ran on this tick (reference and setpoints published).
    motor_cmd : ndarray (4,)
        Nominal rotor speed commands, rad/s.
    motor_applied : ndarray (4,) or None
        Commands after actuator faults, rad/s (None: not known).
    wind : ndarray (3,) or None
        Wind velocity, world, m/s (None: not known).
    fault_active : dict or None
        The ``fault/active`` event, on the ticks where the active set changed.
    effectiveness : ndarray (4,) or None
        Per-motor thrust-effectiveness estimate (``observer/effectiveness``).
    isolation : dict or None
        The complete-loss decision taken on this tick (``fault/isolation``).
    mode_event : dict or None
        The fault-tolerant mode switch of this tick (``control/mode``).
    """

    t: float
    state: np.ndarray
    d_true: np.ndarray
    y: np.ndarray
    d_hat: Optional[np.ndarray]
    pos_ref: np.ndarray
    yaw_ref: float
    q_d: np.ndarray
    thrust_sp: float
    position_tick: bool
    motor_cmd: np.ndarray
    motor_applied: np.ndarray
    wind: np.ndarray
    fault_active: Optional[dict] = None
    effectiveness: Optional[np.ndarray] = None
    isolation: Optional[dict] = None
    mode_event: Optional[dict] = None


#: Fault kinds that describe wind, not a fault: they never set the fault time
#: (the schedule's wind kinds, and ``wind`` as older bags name them).
WIND_KINDS = frozenset(SCHEDULE_WIND_KINDS) | {'wind'}
#: Kinds that never set the fault time: wind and sensor noise (noise is not a fault).
NOT_FAULT_KINDS = WIND_KINDS | {'sensor_noise'}


def fault_time(fault_events: Iterable[dict]) -> Optional[float]:
    """Return the fault time t_f: the first ``fault/active`` event with a fault.

    Parameters
    ----------
    fault_events : iterable of dict
        ``{"t": s, "faults": [spec, ...]}`` as published on ``fault/active``.

    Returns
    -------
    float or None
        The smallest ``t`` whose ``faults`` list holds at least one spec whose
        ``kind`` is neither wind nor noise (:data:`NOT_FAULT_KINDS`); None if
        there is none.
    """
    times = []
    for event in fault_events:
        faults = event.get('faults') or []
        if any(str(f.get('kind', '')) not in NOT_FAULT_KINDS for f in faults
               if isinstance(f, dict)):
            times.append(float(event.get('t', 0.0)))
    return min(times) if times else None


def _as2d(a: Any, cols: int, name: str, n: int) -> np.ndarray:
    arr = np.asarray(a, dtype=float)
    if arr.shape != (n, cols):
        raise ValueError(f'RunData.{name}: expected shape ({n}, {cols}), got {arr.shape}')
    return arr


@dataclass
class RunData:
    """Signals of one run on the control-tick grid (all arrays float64).

    Attributes
    ----------
    t : ndarray (N,)
        Tick times t_k, s (sim time).
    pos_true, vel_true : ndarray (N, 3)
        True position (m) and velocity (m/s), world ENU.
    euler_true : ndarray (N, 3)
        True attitude, ZYX Euler ``[roll, pitch, yaw]``, rad.
    pos_meas, euler_meas : ndarray (N, 3)
        Measured position (m, world) and attitude (rad), after sensor faults.
    pos_ref : ndarray (N, 3)
        Position reference, m, world (held between position ticks).
    d_true : ndarray (N, 6)
        True lumped disturbance ``[dx, dy, dz (m/s^2, world), dphi, dtheta,
        dpsi (rad/s^2)]``.
    d_hat : ndarray (N, 6) or None
        Observer estimate, same layout; None when the run has no estimator.
        NaN on ticks before the first estimate.
    motor_cmd : ndarray (N, 4)
        Nominal rotor speed commands, rad/s (after saturation, before faults).
    rotor_speed : ndarray (N, 4)
        Actual rotor speeds of the plant, rad/s.
    fault_events : list of dict
        The ``fault/active`` events ``{"t": s, "faults": [...]}`` in time order.
    info : dict
        The ``run/info`` JSON (scenario, preset, controller, observer, seed,
        rates, vehicle limits such as ``omega_min``/``omega_max``).
    yaw_ref : ndarray (N,) or None
        Yaw reference, rad.
    euler_des : ndarray (N, 3) or None
        Desired attitude from ``control/attitude_setpoint``, rad.
    thrust_sp : ndarray (N,) or None
        Collective thrust setpoint, N.
    motor_applied : ndarray (N, 4) or None
        Rotor speed commands after actuator faults (``sim/motor_cmd``), rad/s.
    wind : ndarray (N, 3) or None
        Wind velocity, world, m/s.
    source : str
        Where the data came from (bag path or ``'offline'``).
    state : ndarray (N, 17) or None
        The full true state ``[p, v (world), q xyzw, w (body), Omega]`` where
        the source has it (simulator, bags); ``pos_true`` etc. are its slices.
    y : ndarray (N, 13) or None
        The full measured state (same layout, no rotor speeds).
    q_d : ndarray (N, 4) or None
        Desired attitude quaternions (``euler_des`` is their Euler form).
    position_tick : ndarray (N,) bool or None
        Ticks on which the position loop ran (setpoints published).
    effectiveness : ndarray (N, 4) or None
        Per-motor thrust-effectiveness estimates (motor-loss isolation).
    isolation_events : list of dict
        Complete-loss decisions (``core.diagnosis.isolation``; key ``t_detect`` s).
    mode_events : list of dict
        Fault-tolerant mode switches (``pipeline.AttitudeStage``; key ``t`` s).
    """

    t: np.ndarray
    pos_true: np.ndarray
    vel_true: np.ndarray
    euler_true: np.ndarray
    pos_meas: np.ndarray
    euler_meas: np.ndarray
    pos_ref: np.ndarray
    d_true: np.ndarray
    d_hat: Optional[np.ndarray]
    motor_cmd: np.ndarray
    rotor_speed: np.ndarray
    fault_events: list = field(default_factory=list)
    info: dict = field(default_factory=dict)
    yaw_ref: Optional[np.ndarray] = None
    euler_des: Optional[np.ndarray] = None
    thrust_sp: Optional[np.ndarray] = None
    motor_applied: Optional[np.ndarray] = None
    wind: Optional[np.ndarray] = None
    source: str = ''
    state: Optional[np.ndarray] = None
    y: Optional[np.ndarray] = None
    q_d: Optional[np.ndarray] = None
    position_tick: Optional[np.ndarray] = None
    effectiveness: Optional[np.ndarray] = None
    isolation_events: list = field(default_factory=list)
    mode_events: list = field(default_factory=list)

    def __post_init__(self) -> None:
        """Convert to float arrays and check every shape against ``t``."""
        self.t = np.asarray(self.t, dtype=float).reshape(-1)
        n = self.t.size
        if n == 0:
            raise ValueError('RunData.t: a run needs at least one tick')
        if np.any(np.diff(self.t) < 0):
            raise ValueError('RunData.t: tick times must be non-decreasing')
        for name, cols in (('pos_true', 3), ('vel_true', 3), ('euler_true', 3),
                           ('pos_meas', 3), ('euler_meas', 3), ('pos_ref', 3),
                           ('d_true', 6), ('motor_cmd', 4), ('rotor_speed', 4)):
            setattr(self, name, _as2d(getattr(self, name), cols, name, n))
        for name, cols in (('d_hat', 6), ('euler_des', 3), ('motor_applied', 4),
                           ('wind', 3), ('state', 17), ('y', 13), ('q_d', 4),
                           ('effectiveness', 4)):
            if getattr(self, name) is not None:
                setattr(self, name, _as2d(getattr(self, name), cols, name, n))
        for name in ('yaw_ref', 'thrust_sp'):
            if getattr(self, name) is not None:
                arr = np.asarray(getattr(self, name), dtype=float).reshape(-1)
                if arr.size != n:
                    raise ValueError(f'RunData.{name}: expected {n} values, got {arr.size}')
                setattr(self, name, arr)
        if self.position_tick is not None:
            self.position_tick = np.asarray(self.position_tick, dtype=bool).reshape(-1)
            if self.position_tick.size != n:
                raise ValueError(f'RunData.position_tick: expected {n} values, '
                                 f'got {self.position_tick.size}')
        self.fault_events = sorted((dict(e) for e in (self.fault_events or [])),
                                   key=lambda e: float(e.get('t', 0.0)))
        self.info = dict(self.info or {})
        self.isolation_events = list(self.isolation_events or [])
        self.mode_events = list(self.mode_events or [])

    @property
    def n(self) -> int:
        """Number of ticks."""
        return int(self.t.size)

    @property
    def fault_time(self) -> Optional[float]:
        """Fault time t_f (s): run/info's explicit ``fault_time_s`` (``fault_time_source``
        ``'explicit'``), else the first recorded fault event that is not wind or noise
        (:func:`fault_time`); None if no fault."""
        if self.info.get('fault_time_source') == 'explicit' and \
                self.info.get('fault_time_s') is not None:
            return float(self.info['fault_time_s'])
        return fault_time(self.fault_events)

    @property
    def label(self) -> str:
        """Short name for tables and legends: the controller (and observer if not default)."""
        ctrl = self.info.get('controller')
        if ctrl:
            return str(ctrl)
        if not self.source:
            return 'run'
        path = Path(self.source)
        # DIR/<controller>/bag (aftdo run / compare layout): name the run by its folder.
        return path.parent.name if path.name == 'bag' and path.parent.name else path.name

    @classmethod
    def from_vectors(cls, t, state, y, d_true, d_hat, pos_ref, yaw_ref, q_d, thrust_sp,
                     position_tick, motor_cmd, motor_applied, wind, fault_events=(),
                     info: Optional[dict] = None, source: str = 'offline',
                     effectiveness=None, isolation_events=(), mode_events=(),
                     **extra) -> 'RunData':
        """Build a run from the stacked tick vectors (what the simulator keeps).

        Parameters
        ----------
        t : (N,) s;  state : (N, 17);  y : (N, >=13);  d_true : (N, 6)
        d_hat : (N, 6) or None (NaN rows: no estimate on that tick)
        pos_ref : (N, 3) m;  yaw_ref : (N,) rad;  q_d : (N, 4) xyzw;  thrust_sp : (N,) N
        position_tick : (N,) bool
        motor_cmd, motor_applied : (N, 4) rad/s;  wind : (N, 3) world m/s
        fault_events : list of dict;  info : dict;  source : str
        effectiveness : (N, 4) or None;  isolation_events, mode_events : lists of dict
        **extra
            Further fields of a subclass (e.g. the simulator's verdicts).

        Notes
        -----
        The named signals are views or conversions of the vectors:
        ``pos_true = state[:, 0:3]``, ``vel_true = state[:, 3:6]``,
        ``euler_true`` from ``state[:, 6:10]``, ``rotor_speed = state[:, 13:17]``,
        ``pos_meas``/``euler_meas`` from ``y``, ``euler_des`` from ``q_d``.
        """
        state = np.asarray(state, dtype=float)
        y = np.asarray(y, dtype=float)[:, :13]
        q_d = np.asarray(q_d, dtype=float)
        return cls(
            t=t, pos_true=state[:, 0:3], vel_true=state[:, 3:6],
            euler_true=rotation.quat_to_euler(state[:, 6:10]),
            pos_meas=y[:, 0:3], euler_meas=rotation.quat_to_euler(y[:, 6:10]),
            pos_ref=pos_ref, d_true=d_true, d_hat=d_hat, motor_cmd=motor_cmd,
            rotor_speed=state[:, 13:17], fault_events=[dict(e) for e in fault_events],
            info=dict(info or {}), yaw_ref=yaw_ref,
            euler_des=rotation.quat_to_euler(q_d), thrust_sp=thrust_sp,
            motor_applied=motor_applied, wind=wind, source=source, state=state, y=y,
            q_d=q_d, position_tick=np.asarray(position_tick, dtype=bool),
            effectiveness=effectiveness, isolation_events=list(isolation_events),
            mode_events=list(mode_events), **extra)

    @classmethod
    def from_records(cls, records: Iterable[Any], info: Optional[dict] = None,
                     source: str = 'offline') -> 'RunData':
        """Build a run from :class:`TickRecord` objects (one per control tick).

        Parameters
        ----------
        records : iterable of TickRecord
            Any objects with the :class:`TickRecord` fields.
        info : dict, optional
            The run/info dict (controller, limits, ...).
        source : str
            Label of the origin.

        Notes
        -----
        Same conventions as the bag loader: ``euler_true`` from the state's
        quaternion, ``d_hat`` NaN where a record has none (None if no record
        has one), ``fault_events`` from the records' ``fault_active``.
        """
        recs = list(records)
        if not recs:
            raise ValueError('RunData.from_records: no tick records')

        def stack(name):
            return np.array([np.asarray(getattr(r, name), dtype=float) for r in recs])

        d_hat = None
        if any(r.d_hat is not None for r in recs):
            d_hat = np.array([np.full(6, np.nan) if r.d_hat is None
                              else np.asarray(r.d_hat, dtype=float) for r in recs])
        events = []
        for r in recs:
            if getattr(r, 'fault_active', None) is not None:
                ev = dict(r.fault_active)
                ev.setdefault('t', float(r.t))
                events.append(ev)
        effectiveness = None
        if any(getattr(r, 'effectiveness', None) is not None for r in recs):
            effectiveness = np.array([np.full(4, np.nan) if r.effectiveness is None
                                      else np.asarray(r.effectiveness, dtype=float)
                                      for r in recs])
        return cls.from_vectors(
            t=stack('t'), state=stack('state'), y=stack('y'), d_true=stack('d_true'),
            d_hat=d_hat, pos_ref=stack('pos_ref'), yaw_ref=stack('yaw_ref'), q_d=stack('q_d'),
            thrust_sp=stack('thrust_sp'),
            position_tick=[bool(r.position_tick) for r in recs], motor_cmd=stack('motor_cmd'),
            motor_applied=stack('motor_applied'), wind=stack('wind'), fault_events=events,
            info=info, source=source, effectiveness=effectiveness,
            isolation_events=[r.isolation for r in recs
                              if getattr(r, 'isolation', None) is not None],
            mode_events=[r.mode_event for r in recs
                         if getattr(r, 'mode_event', None) is not None])

    def records(self, position_every: int = 5) -> Iterator[TickRecord]:
        """Iterate the ticks as :class:`TickRecord` (what the offline bag writer takes).

        A run built from named signals only (no tick vectors) gets them rebuilt:
        ``state`` from ``pos_true``, ``vel_true``, ``euler_true`` (body rates 0)
        and ``rotor_speed``; ``y`` from ``pos_meas``, ``vel_true`` and
        ``euler_meas``; ``q_d`` from ``euler_des`` (None without it);
        ``position_tick`` every ``position_every`` ticks; ``yaw_ref`` 0 without
        it. ``thrust_sp``, ``motor_applied`` and ``wind`` stay None where the
        run has none; a ``d_hat`` row that is not finite is None (no estimate).
        """
        n = self.n
        state, y, q_d = self.state, self.y, self.q_d
        if state is None:
            state = np.concatenate([self.pos_true, self.vel_true,
                                    rotation.euler_to_quat(self.euler_true), np.zeros((n, 3)),
                                    self.rotor_speed], axis=1)
        if y is None:
            y = np.concatenate([self.pos_meas, self.vel_true,
                                rotation.euler_to_quat(self.euler_meas), np.zeros((n, 3))],
                               axis=1)
        if q_d is None and self.euler_des is not None:
            q_d = rotation.euler_to_quat(self.euler_des)
        pos_tick = (np.asarray(self.position_tick, dtype=bool) if self.position_tick is not None
                    else np.arange(n) % int(position_every) == 0)
        yaw_ref = self.yaw_ref if self.yaw_ref is not None else np.zeros(n)

        def row(a, k):
            return None if a is None else a[k]

        events = {round(float(ev['t']), 9): ev for ev in self.fault_events}
        isos = {round(float(ev['t_detect']), 9): ev for ev in self.isolation_events}
        modes = {round(float(ev['t']), 9): ev for ev in self.mode_events}
        for k in range(n):
            t = float(self.t[k])
            key = round(t, 9)
            d_hat = row(self.d_hat, k)
            yield TickRecord(
                t=t, state=state[k], d_true=self.d_true[k], y=y[k],
                d_hat=d_hat if d_hat is not None and np.all(np.isfinite(d_hat)) else None,
                pos_ref=self.pos_ref[k], yaw_ref=float(yaw_ref[k]), q_d=row(q_d, k),
                thrust_sp=None if self.thrust_sp is None else float(self.thrust_sp[k]),
                position_tick=bool(pos_tick[k]), motor_cmd=self.motor_cmd[k],
                motor_applied=row(self.motor_applied, k), wind=row(self.wind, k),
                fault_active=events.get(key),
                effectiveness=row(self.effectiveness, k),
                isolation=isos.get(key), mode_event=modes.get(key))
