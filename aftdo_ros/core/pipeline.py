"""The six pipeline stages: the only thing the nodes and the offline simulator call.

One class per node (docs/internals.md "Pipeline stages"); the offline
simulator (``core.simulator``) calls them in exactly the order of the
lockstep graph, so an offline run and a lockstep run agree. One control tick
``k`` at ``t_k``::

    y     = injector.measure(t_k, wire(plant.state[:13]))
    y_hat = estimator.update(t_k, wire(y), cmd_prev)   # cmd applied over [t_{k-1}, t_k]
    d_hat = observer.update(t_k, y_hat, cmd_prev)
    if k % (Tp/Tc) == 0: q_d, f = position.update(t_k, y_hat, d_hat)
    cmd   = attitude.update(t_k, y_hat, d_hat, q_d, f)
    app   = injector.actuate(t_k, cmd); w = injector.wind(t_k)
    plant.advance(app, cmd, w)                          # -> t_{k+1}

``y_hat`` is the shared state estimate (``scenario.estimator == 'shared'``,
docs/estimation.md) or ``y`` itself (``'none'``): every controller family and
the observer get the same input. ``wire`` (``stages.odometry_wire``) is the
odometry message a node decodes (``simulator`` module docstring).

Periods: ``Tc = 1 / scenario.control_hz``, ``Tp = 1 / scenario.position_hz``,
plant step ``scenario.plant_dt``. The stages take the time of each call and
use the fixed nominal period for their discrete laws (never a measured
wall-clock period); a stage called twice at the same ``t`` does not advance
(``core.clock``).

Each stage owns its numeric state as one record, ``stage.record``, and runs
its tick through one compiled step of :mod:`aftdo_ros.core.stages` (the same
step the compiled loop ``core.closedloop`` calls); ``stage.reset()`` returns
the stage to its state at construction.

Frames and units: state vectors as docs/internals.md; ``d_hat`` (6,):
world m/s^2 and Euler rad/s^2; motor commands rad/s; thrust N (body z).
"""
from dataclasses import replace
import math

import numpy as np

from aftdo_ros.core.controllers.attitude import AttitudeController
from aftdo_ros.core.controllers.laws import FAMILY_KEYS, G, gain_array
from aftdo_ros.core.controllers.position import PositionController
from aftdo_ros.core.controllers.reduced_attitude import ReducedAttitudeController, recoverable
from aftdo_ros.core.controllers.shaper import (average_ticks, new_shaper, shaper_limits,
                                               yaw_limits)
from aftdo_ros.core.estimation import StateEstimator
from aftdo_ros.core.faults.injector import FaultInjector
from aftdo_ros.core.diagnosis.isolation import (EffectivenessEstimator, LossIsolator,
                                                isolation_params)
from aftdo_ros.core.observers import AFTDO, ESO, NDO, eso, make_observer
from aftdo_ros.core.observers.bandwidth import matched_to_aftdo
from aftdo_ros.core.observers.model import MotorModel
from aftdo_ros.core.plant.lumped import lumped_disturbance_kernel
from aftdo_ros.core.plant.quadrotor import Quadrotor, pack_params
from aftdo_ros.core.registry import check_controller, check_estimator, check_observer
from aftdo_ros.core.rotation import quat_to_rot
from aftdo_ros.core import stages as st
from aftdo_ros.core.clock import fresh_tick, new_clock

#: The ESO's bandwidth as a multiple of its loop's (``equal_bandwidth: false`` only).
ESO_BANDWIDTH_RATIO = eso.BANDWIDTH_RATIO


def observer_params(scenario, name: str) -> dict:
    """The constructor arguments of observer ``name`` in ``scenario``: the scenario's
    ``observers[name]`` and the bandwidth rule below; the observer applies its own
    defaults (``DEFAULTS`` beside each observer class, e.g. the AFTDO's
    ``e_bl = mu / 4`` for a given ``mu``) to everything else.

    Equal small-signal bandwidths (the benchmark's fair comparison,
    docs/observers.md#equal-bandwidths): unless the scenario sets them, the
    ESO's ``w_o`` and the NDO's ``l`` are tuned per channel so that their
    *measured* 63 % rise time to a small disturbance step equals the AFTDO's
    (``observers.bandwidth``; the AFTDO with the scenario's own AFTDO
    parameters). With the scenario key
    ``observers: {eso: {equal_bandwidth: false}}`` the ESO keeps the older rule
    ``w_o = ESO_BANDWIDTH_RATIO (4) x`` the linear bandwidth of the loop it
    serves (``w_o = 3..5 w_c``, docs/observers.md#eso;
    :func:`aftdo_ros.core.observers.eso.bandwidths`).
    """
    params = {}
    user = dict((scenario.observers or {}).get(name, {}) or {})
    equal = bool(user.pop('equal_bandwidth', True))
    if name in ('eso', 'ndo') and equal:
        key = 'w_o' if name == 'eso' else 'l'
        if key not in user:
            params[key] = matched_to_aftdo(name, observer_params(scenario, 'aftdo'),
                                           scenario.control_dt)
        params.update(user)
        return params
    if name == 'eso':
        preset = getattr(scenario.params, 'name', None)
        w_c = [float(gain_array(loop, 'adrc', family_gains(scenario, 'adrc', loop),
                                preset=preset)[0, G['w_c']])
               for loop in ('position', 'attitude')]
        params['w_o'] = eso.bandwidths(*w_c)
    params.update(user)
    return params


def odometry_wire(state) -> np.ndarray:
    """The 13-state of ``state`` (>= 13,) as a node decodes it from its
    ``nav_msgs/Odometry`` (``stages.odometry_wire``: the world velocity rotated to the
    body frame and back, a few ulp; the rest bit for bit)."""
    out = np.empty(13)
    st.odometry_wire(np.ascontiguousarray(np.asarray(state, dtype=float)[:13]), out)
    return out


def family_gains(scenario, controller: str, loop: str) -> dict:
    """Gain overrides of one loop: ``scenario.gains[family][loop]`` (``smc_robust``
    falls back to ``smc``'s, without the paper ``eta`` it replaces by ``eta_robust``)."""
    g = scenario.gains or {}
    fam = g.get(controller)
    if fam is None and controller == 'smc_robust':
        fam = g.get('smc')
        return {k: v for k, v in ((fam or {}).get(loop, {}) or {}).items()
                if k in FAMILY_KEYS['smc_robust']}
    return dict((fam or {}).get(loop, {}) or {})


class PlantStage:
    """The plant (sim_node): RK4 at ``scenario.plant_dt``, ``Tc / dt`` steps per tick.

    The plant integrates the TRUE parameters (``scenario.params``); the true
    lumped disturbance it publishes is defined against the controllers' nominal
    model (``scenario.nominal_params``, docs/observers.md#lumped-disturbance)::

        d_true(t_k) = a_true(x(t_k)) - a_nom(x(t_k), omega_m(t_k))

    ``a_true`` the plant's acceleration (actual rotor speeds, wind, drag,
    gyroscopic torque), ``a_nom`` the nominal model of the observers on the
    true state, ``omega_m`` the nominal motor model (:class:`MotorModel`, lag
    ``tau_m`` of the nominal parameters) driven by the commanded speeds, the
    same input the observers use. Model mismatch and faults are part of
    ``d_true``; the motor lag the observers already model is not.

    Attributes
    ----------
    t : float
        Sim time (s) of the current state.
    state : ndarray (17,)
        Copy of the true state (docs/internals.md).
    record : PlantState
        The stage's record (``stages.PlantState``).
    d_true : ndarray (6,)
        True lumped disturbance at the current state (world m/s^2, Euler rad/s^2).
    """

    def __init__(self, scenario) -> None:
        self.scenario = scenario
        self.params = scenario.params
        x0 = Quadrotor(self.params, dt=scenario.plant_dt, x0=scenario.initial_state()).x
        motor = MotorModel(scenario.nominal_params, scenario.control_dt, x0[13:17])
        self.record = st.PlantState(
            x0, np.zeros(1), np.array([float(scenario.plant_dt)]),
            np.array([scenario.substeps], dtype=np.int64), pack_params(self.params),
            pack_params(scenario.nominal_params), st.motor_state(motor), np.zeros(6),
            np.zeros((6, 17)))
        self.d_true = self.record.d_true
        lumped_disturbance_kernel(x0, motor.omega, np.zeros(3), self.record.P,
                                  self.record.P_nom, self.d_true)
        self._initial = st.copy_record(self.record)

    def reset(self) -> None:
        """Back to the state at construction."""
        st.restore_record(self.record, self._initial)

    @property
    def t(self) -> float:
        """Sim time (s)."""
        return float(self.record.t[0])

    @property
    def state(self) -> np.ndarray:
        """Copy of the true state (17,)."""
        return self.record.x.copy()

    def advance(self, omega_applied, omega_nominal, wind_world) -> None:
        """Integrate one control period with the applied rotor speeds (after actuator
        faults, rad/s) and the wind (world m/s), then update ``t``, ``state`` and
        ``d_true`` (its model driven by ``omega_nominal``, the commanded speeds)."""
        st.plant_step(self.record, np.array(omega_applied, dtype=float),
                      np.asarray(omega_nominal, dtype=float), np.asarray(wind_world, float))


class InjectorStage:
    """Faults on the wires (fault_injector_node); delegates to ``faults.injector``.

    ``measure(t, state13) -> y13``, ``actuate(t, omega_cmd4) -> omega_applied4``,
    ``wind(t) -> (3,)``, ``command(text) -> (ok, message)``, ``active(t) -> dict``,
    ``changed(t) -> bool`` (docs/internals.md).
    """

    def __init__(self, scenario) -> None:
        self.scenario = scenario
        self.reset()

    def reset(self) -> None:
        """Back to the state at construction (a new injector of the scenario's faults)."""
        sc = self.scenario
        self._inj = FaultInjector(sc.params, sc.faults, sc.wind, seed=sc.seed,
                                  dt_control=sc.control_dt, noise=sc.noise)

    @property
    def injector(self):
        """The underlying ``faults.injector.FaultInjector``."""
        return self._inj

    def measure(self, t: float, state13) -> np.ndarray:
        """Measured state (13,) after the sensor faults active at ``t``."""
        return self._inj.measure(t, state13)

    def actuate(self, t: float, omega_cmd4) -> np.ndarray:
        """Rotor speeds (4,) rad/s reaching the motors after actuator faults."""
        return self._inj.actuate(t, omega_cmd4)

    def wind(self, t: float) -> np.ndarray:
        """Wind velocity (3,) world m/s at ``t``."""
        return self._inj.wind(t)

    def command(self, text: str):
        """Apply a runtime JSON fault command atomically; ``(ok, message)``."""
        return self._inj.command(text)

    def active(self, t: float) -> dict:
        """``{"t": t, "faults": [spec, ...]}`` of the faults active at ``t``."""
        return self._inj.active(t)

    def changed(self, t: float) -> bool:
        """True when the active set changed since the last call."""
        return self._inj.changed(t)


class EstimatorStage:
    """The shared state estimator (estimator_node; docs/estimation.md).

    ``update(t, y13, omega_cmd_prev4) -> y_hat13``: the estimate in the measurement
    layout ``[p, v, q, w]`` from the raw measurement and the command applied over
    ``[t_prev, t]``, as the readers of ``estimator/odom`` decode it
    (``stages.odometry_wire``), or the measurement itself for ``scenario.estimator ==
    'none'``. The position and attitude controllers of every family and the
    observer read ``y_hat`` where they would read ``y``. :attr:`estimate` is the
    estimate itself (what estimator_node publishes).

    Attributes
    ----------
    name : str
        ``'shared'`` or ``'none'``.
    estimator : StateEstimator
        The filter (``core.estimation``), sharing the stage's record ``record.est``.
    """

    def __init__(self, scenario, estimator: str | None = None) -> None:
        self.scenario = scenario
        self.name = check_estimator(estimator or scenario.estimator)
        self.estimator = StateEstimator(scenario.nominal_params, scenario.control_dt,
                                        noise=scenario.noise)
        self.record = st.EstimatorStageState(
            np.array([st.EST_CODE[self.name]], dtype=np.int64), self.estimator.state,
            np.zeros(13))
        self._initial = st.copy_record(self.record)

    @property
    def shared(self) -> bool:
        """True when the stage runs the shared estimator."""
        return self.name == 'shared'

    def reset(self) -> None:
        """Back to the state at construction."""
        st.restore_record(self.record, self._initial)

    def update(self, t: float, y13, omega_cmd_prev4) -> np.ndarray:
        """The controllers' input (13,) at ``t`` (s): the estimate, or ``y13``."""
        st.estimator_stage_step(self.record, float(t), np.asarray(y13, dtype=float),
                                np.asarray(omega_cmd_prev4, dtype=float))
        return self.record.y.copy()

    @property
    def estimate(self) -> np.ndarray:
        """The last estimate (13,) ``[p, v, q, w]`` before the odometry wire (``shared``)."""
        return self.estimator.measurement()

    @property
    def gyro_bias(self) -> np.ndarray:
        """The gyro bias estimate (3,), rad/s, body (zeros for ``none``)."""
        return self.estimator.gyro_bias

    def odometry_covariance(self) -> tuple:
        """``(pose, twist)`` 6 x 6 covariances of the estimate
        (``StateEstimator.odometry_covariance``)."""
        return self.estimator.odometry_covariance()


class ObserverStage:
    """Disturbance observer (observer_node).

    ``update(t, y13, omega_cmd_prev4) -> d_hat6`` (or ``None`` for observer
    ``'none'``). After each update, ``effectiveness`` (4,) holds the per-motor
    thrust effectiveness estimated from ``d_hat`` and ``isolation`` a new
    complete-loss decision dict (else ``None``), see ``diagnosis.isolation``.
    The nominal model acceleration is evaluated on the measured
    state ``y`` (P's nominal model, numba form in ``plant.lumped``) with the
    command applied over the last period.

    The model is the controllers' nominal one (``scenario.nominal_params``:
    mass, inertia, k_f, tau_m possibly mismatched against the plant).

    Known motor lag (``motor_model=True``, the default): the nominal model is
    fed with the *modelled* rotor speeds, the commands through the nominal
    first-order lag ``tau_m`` (:class:`MotorModel`, averaged over the step),
    instead of the raw commands; the plant's ``d_true`` is defined with the
    same motor model (:class:`PlantStage`), so the observer estimates exactly
    the lumped disturbance that is scored. Without it an observer fast enough
    to track an actuator fault tries to invert the motor lag and makes the
    attitude loop ring. With ``motor_model=False`` the raw commands are used
    (then ``d_true`` carries the lag term the observer does not model).

    The tick (inputs, the observer's step, effectiveness, the isolator's counts)
    is ``stages.observer_stage_step`` on ``state``; :meth:`update` adds the
    isolator's decision (``LossIsolator.decide``).
    """

    def __init__(self, scenario, observer: str, motor_model: bool = True) -> None:
        self.scenario = scenario
        self.name = check_observer(observer)
        self.observer = make_observer(self.name, observer_params(scenario, self.name))
        nominal = scenario.nominal_params
        self._dt = scenario.control_dt
        self._motor = MotorModel(nominal, self._dt, np.full(4, float(nominal.hover_speed)),
                                 enabled=motor_model)
        self.motor_model = self._motor.enabled
        cfg = isolation_params(getattr(scenario, 'isolation', None))
        self._eff = EffectivenessEstimator(nominal, self._dt, cfg)
        # without the motor model the nominal model has no lag: no faster one to allow for
        self._iso = LossIsolator(nominal, self._dt,
                                 cfg if self.motor_model else replace(cfg, lag_fast=1.0))
        if isinstance(self.observer, ESO):
            self.observer.prepare(self._dt)
        rec = {cls: (self.observer if isinstance(self.observer, cls) else cls()).record
               for cls in (AFTDO, NDO, ESO)}
        self.record = st.ObserverStageState(
            np.array([st.OBS_CODE[self.name]], dtype=np.int64), new_clock(),
            np.array([self._dt]), st.motor_state(self._motor), pack_params(nominal),
            np.zeros(4), np.zeros(6), np.zeros(6), np.zeros(6), np.zeros(6),
            rec[AFTDO], rec[NDO], rec[ESO],
            self._eff.record, self._iso.record)
        self._initial = st.copy_record(self.record)
        self._start()

    def _start(self) -> None:
        self.effectiveness = None if self.observer is None else np.ones(4)
        self.isolation = None
        self._iso.isolated.clear()
        self._iso.decisions.clear()

    def reset(self) -> None:
        """Back to the state at construction."""
        st.restore_record(self.record, self._initial)
        self._start()

    @property
    def d_hat(self) -> np.ndarray | None:
        """Copy of the last estimate (6,), None for observer ``'none'``."""
        return None if self.observer is None else self.record.d.copy()

    def update(self, t: float, y13, omega_cmd_prev4, cmd_t: float | None = None
               ) -> np.ndarray | None:
        """Estimate ``d_hat`` (6,) at ``t`` from ``y`` (13,) and the previous command.

        ``cmd_t`` (s, optional) is the stamp of ``omega_cmd_prev4``; ``None``: the
        command applied over ``[t_prev, t]`` (offline, lockstep). The loss isolator
        only uses the one-step residual when this tick is exactly one control period
        after the previous one and the command is the one stamped at the previous
        tick (``cmd_t == t_prev``); otherwise (a missed tick or a stale or newer
        command in realtime) its residual pair is reset and the tick does not count
        toward a decision (``LossIsolator.update``, ``paired``).
        """
        if self.observer is None:
            return None
        j = st.observer_stage_step(self.record, float(t), np.asarray(y13, dtype=float),
                                   np.asarray(omega_cmd_prev4, dtype=float),
                                   math.nan if cmd_t is None else float(cmd_t))
        if j == st.CACHED:
            return self.record.d.copy()
        self.effectiveness = self.record.eff.norm.copy()
        self.isolation = self._iso.decide(j, t, self.effectiveness)
        return self.record.d.copy()


def _shaper(scenario):
    """The reference shaper's record of ``scenario`` (unlimited, the raw reference, with
    ``limits: {reference_shaper: false}``)."""
    if not getattr(scenario, 'reference_shaper', True):
        return new_shaper(np.full(4, np.inf))
    return new_shaper(shaper_limits(scenario.nominal_params, scenario.tilt_max_deg),
                      average_ticks(scenario.position_dt), yaw_limits(scenario.nominal_params))


class PositionStage:
    """Reference and position controller (position_node).

    ``update(t, y13, d_hat6 | None) -> (q_d (4) xyzw, thrust N)``; the raw
    reference ``scenario.reference_at(t)`` (``reference(t)``) goes through the
    reference shaper (``controllers.shaper``, limits from the nominal vehicle and
    the tilt limit, ``shaper_limits`` and ``yaw_limits``; none with the scenario's ``limits:
    {reference_shaper: false}``) before the law; ``last_reference`` is the
    shaped ``(p (3) m, yaw rad)`` of the last tick, ``shaped`` the whole shaped
    reference (10,).
    """

    def __init__(self, scenario, controller: str) -> None:
        self.scenario = scenario
        self.controller = check_controller(controller)
        self.ctrl = PositionController(self.controller, scenario.nominal_params,
                                       family_gains(scenario, self.controller, 'position'),
                                       tilt_max_deg=scenario.tilt_max_deg)
        self.record = st.PositionStageState(
            new_clock(), np.array([scenario.position_dt, math.nan]), self.ctrl.record,
            _shaper(scenario), np.zeros(10))
        self._zero = np.zeros(3)
        self._initial = st.copy_record(self.record)
        self._start()

    def _start(self) -> None:
        p, _, _, yaw = self.scenario.reference_at(0.0)
        self.last_reference = p, yaw

    def reset(self) -> None:
        """Back to the state at construction."""
        st.restore_record(self.record, self._initial)
        self._start()

    def reference(self, t: float):
        """Raw position reference (3,) world m and yaw reference (rad) at ``t`` (before
        the shaper)."""
        p, _, _, yaw = self.scenario.reference_at(t)
        return p, yaw

    @property
    def shaped(self) -> np.ndarray:
        """Copy of the shaped reference of the last tick (10,) ``[p, v, a, yaw]``."""
        return self.record.ref.copy()

    def update(self, t: float, y13, d_hat6):
        """Attitude set-point quaternion (4,) [x, y, z, w] and thrust (N)."""
        p, v, a, yaw = self.scenario.reference_at(t)
        ref = np.empty(10)
        ref[0:3], ref[3:6], ref[6:9], ref[9] = p, v, a, yaw
        dh = self._zero if d_hat6 is None else np.asarray(d_hat6, float)[:3]
        if st.position_stage_step(self.record, float(t), np.asarray(y13, dtype=float), ref,
                                  dh):
            r = self.record.ref
            self.last_reference = (r[0:3].copy(), float(r[9]))
        out = self.record.ctrl.out
        return out[:4].copy(), float(out[4])

    def on_isolation(self, decision: dict) -> None:
        """Complete-loss decision: the ``aftdo`` family enters the reduced-attitude mode
        (``heading_free``: tilt from the reference yaw, so that ``R(q_d) e3`` is the
        commanded force direction for any heading) from the next tick on."""
        if self.controller == 'aftdo':
            self.record.c[1] = float(decision['t_detect'])


class AttitudeStage:
    """Attitude controller and allocation (attitude_node).

    ``update(t, y13, d_hat6 | None, q_d4, thrust_N) -> omega_cmd4`` (rad/s,
    nominal commands after allocation saturation, before actuator faults).

    Fault-tolerant mode (``controllers.reduced_attitude``): ``on_isolation(dec)``
    with a decision of ``diagnosis.isolation`` switches the ``aftdo`` family
    (AFTDO-FTC) to the reduced-attitude controller from the first tick after
    ``dec["t_detect"]`` (the same tick offline and in the lockstep graph);
    the other families keep their controller (no mode). ``mode_events`` lists
    the switches (``{"t", "mode", "motors", "recoverable", "reason"}``).
    """

    def __init__(self, scenario, controller: str) -> None:
        self.scenario = scenario
        self.controller = check_controller(controller)
        self.ctrl = AttitudeController(self.controller, scenario.nominal_params,
                                       family_gains(scenario, self.controller, 'attitude'),
                                       filter_bandwidth=scenario.command_filter)
        self.record = st.AttitudeStageState(new_clock(), np.array([scenario.control_dt]),
                                            self.ctrl.record)
        self._zero = np.zeros(3)
        self._initial = st.copy_record(self.record)
        self._start()

    def _start(self) -> None:
        self.reduced = None
        self._pending = None
        self.mode_events = []

    def reset(self) -> None:
        """Back to the state at construction."""
        st.restore_record(self.record, self._initial)
        self._start()

    def on_isolation(self, decision: dict) -> None:
        """Take a complete-loss decision; the mode switch happens at the next tick."""
        if self.controller == 'aftdo':
            self._pending = dict(decision)

    def _switch(self, t: float) -> None:
        dec, self._pending = self._pending, None
        motors = [int(i) for i in dec.get('motors', [dec['motor']])]
        ok, reason = recoverable(motors)
        self.reduced = ReducedAttitudeController(self.scenario.nominal_params, motors)
        self.mode_events.append({'t': float(t), 'mode': 'reduced_attitude', 'motors': motors,
                                 'recoverable': ok, 'reason': reason})

    def update(self, t: float, y13, d_hat6, q_d4, thrust_N) -> np.ndarray:
        """Rotor speed commands (4,) rad/s (the last tick's again when ``t`` is not
        after it)."""
        y = np.asarray(y13, dtype=float)
        qd = np.asarray(q_d4, dtype=float)
        out = self.record.ctrl.out
        if d_hat6 is None:
            dh = self._zero
        else:
            dh = np.asarray(d_hat6, float)
            dh = np.ascontiguousarray(dh[3:6] if dh.shape[0] == 6 else dh)
        if self.reduced is None and self._pending is None:
            st.attitude_stage_step(self.record, float(t), y, qd, float(thrust_N), dh)
            return out.copy()
        # fault-tolerant mode (Python): the same clock rule, then the reduced controller;
        # its command is kept in ctrl.out as the cached output
        if not fresh_tick(self.record.clock, float(t)):
            return out.copy()
        if self._pending is not None and t > self._pending['t_detect'] + 1e-9:
            self._switch(t)
        if self.reduced is not None:
            n_des = quat_to_rot(qd)[:, 2]
            out[:] = self.reduced.update(float(self.record.dt[0]), y,
                                         None if d_hat6 is None else np.asarray(d_hat6, float),
                                         n_des, float(thrust_N))
        else:
            st.attitude_step(self.record.ctrl, self.record.dt[0], y, qd, float(thrust_N), dh)
        return out.copy()
