"""The pipeline stages' records and their compiled steps: every per-tick rule, once.

Each stage of the tick (docs/internals.md, tick order) owns its numeric state
as one record, a named tuple of numpy arrays (scalars as arrays of one entry,
so the compiled code updates them in place), and exactly one ``@njit`` step
that holds every rule of its tick:

======================  =======================  ===================================
stage (pipeline.py)     record                   step
======================  =======================  ===================================
``InjectorStage``       :class:`WireState`       :func:`measure_step`,
                                                 :func:`actuate_step`
``EstimatorStage``      :class:`EstimatorStageState`  :func:`estimator_stage_step`
                        (``estimation.EstimatorState``)
``ObserverStage``       :class:`ObserverStageState`  :func:`observer_stage_step`
                        (observer, effectiveness,
                        loss isolator)
``PositionStage``       :class:`PositionStageState`  :func:`position_stage_step`
``AttitudeStage``       :class:`AttitudeStageState`  :func:`attitude_stage_step`
``PlantStage``          :class:`PlantState`      :func:`plant_step`
======================  =======================  ===================================

The steps, and the kernels they call every tick (the RK4 derivative, the
control laws, the scalar rotation kernels), are inlined into their compiled
callers (``inline='always'``): a separate compiled call passes every array
as its pointer, shape and strides, and as separate calls taking records the
compiled loop ran about 1.4x slower (``aftdo bench sim``); the RK4 derivative
alone as a call cost about 15 % (``bench/sim_speed_ab.py``). The steps
allocate nothing per tick: scratch arrays live in the records (``work``) and
small vectors are scalar tuples. The cost is a longer first compile.

The stage objects of :mod:`aftdo_ros.core.pipeline` (what the nodes and the
stage loop of ``simulator.simulate`` call) and the compiled loop
:func:`aftdo_ros.core.closedloop.run_ticks` call these same steps on the same
records, so the two loops cannot drift apart (test_closedloop.py).
"""
import math
from typing import NamedTuple

import numpy as np
from numba import njit

from aftdo_ros.core.clock import fresh_tick
from aftdo_ros.core.controllers.attitude import AttitudeState, attitude_step
from aftdo_ros.core.controllers.position import PositionState, position_step
from aftdo_ros.core.controllers.shaper import ShaperState, shape_step
from aftdo_ros.core.estimation.estimator import EstimatorState, estimator_step
from aftdo_ros.core.diagnosis.isolation import (EffState, IsoState, effectiveness_step,
                                                isolation_step)
from aftdo_ros.core.faults.noise import apply_noise
from aftdo_ros.core.faults.wires import actuate_kernel, offsets_kernel
from aftdo_ros.core.observers.aftdo import AftdoState, aftdo_update
from aftdo_ros.core.observers.eso import EsoState, eso_update
from aftdo_ros.core.observers.model import motor_lag_step, observer_inputs
from aftdo_ros.core.observers.ndo import NdoState, ndo_update
from aftdo_ros.core.plant._kernel import rk4_n_into
from aftdo_ros.core.plant.lumped import lumped_disturbance_into
from aftdo_ros.core.rotation import to_body_xyz, to_world_xyz

OBS_NONE, OBS_AFTDO, OBS_NDO, OBS_ESO = 0, 1, 2, 3
OBS_CODE = {'none': OBS_NONE, 'aftdo': OBS_AFTDO, 'ndo': OBS_NDO, 'eso': OBS_ESO}
#: :func:`observer_stage_step` results besides a hypothesis of the loss isolator (>= 0).
NO_DECISION, CACHED, NO_OBSERVER = -1, -2, -3
EST_NONE, EST_SHARED = 0, 1
EST_CODE = {'none': EST_NONE, 'shared': EST_SHARED}


class MotorState(NamedTuple):
    """The nominal motor model (``observers.model.MotorModel``): ``c`` (5,) ``[enabled
    (0/1), decay, avg, w_lo (rad/s), w_hi (rad/s)]``, ``omega`` (4,) the modelled speeds
    and ``u_eff`` (4,) their mean over the last period (rad/s)."""

    c: np.ndarray
    omega: np.ndarray
    u_eff: np.ndarray


def motor_state(model) -> MotorState:
    """The record of a ``MotorModel`` (sharing its arrays)."""
    return MotorState(np.array([1.0 if model.enabled else 0.0, model.decay, model.avg,
                                model.w_lo, model.w_hi]), model.omega, model.u_eff)


class WireState(NamedTuple):
    """The injector's wires as the compiled loop applies them: ``noise`` (5,) ``[on (0/1),
    sigma position (m), velocity (m/s), attitude (rad), body rate (rad/s)]``; ``s_idx``
    (ns,) int the y index of each additive sensor fault (schedule order); ``a_mot``
    (na,) int the motor (0..3) of each speed-effectiveness fault (schedule order);
    ``lim`` (2,) the rotor speed limits (rad/s)."""

    noise: np.ndarray
    s_idx: np.ndarray
    a_mot: np.ndarray
    lim: np.ndarray


@njit(cache=True, inline='always')
def measure_step(w, x, draw, s_on, s_off, y):
    """``injector.measure``: ``y`` (13,) <- the true ``x[:13]`` with the sensor noise of
    the standard normal ``draw`` (12,), then ``+ s_off[s]`` on ``y[s_idx[s]]`` where
    ``s_on[s]``, in schedule order."""
    sig = w.noise
    if sig[0] != 0.0:
        apply_noise(x, draw, sig[1], sig[2], sig[3], sig[4], y)
    else:
        for i in range(13):
            y[i] = x[i]
    offsets_kernel(y, w.s_idx, s_on, s_off)


@njit(cache=True, inline='always')
def actuate_step(w, cmd, alpha, app):
    """``injector.actuate``: ``app`` (4,) <- ``cmd`` times ``alpha[a]`` on motor
    ``a_mot[a]`` in schedule order, then clipped to ``lim`` (rad/s)."""
    actuate_kernel(cmd, w.a_mot, alpha, w.lim[0], w.lim[1], app)


@njit(cache=True, inline='always')
def odometry_wire(s, out):
    """``out`` (13,) <- the 13-state ``s`` as a node decodes it from a ``nav_msgs/Odometry``
    (``messages.py``): the world velocity rotated to the body frame and back
    (``rotation.to_body_xyz``, ``to_world_xyz``; a few ulp off ``v``), every other entry
    copied. The offline loops put it on the wires the graph sends as odometry (``sim/odom``
    to the injector, ``sensors/odom`` and ``estimator/odom`` to their readers), so that
    they compute on the bits the lockstep graph's nodes receive."""
    for i in range(13):
        out[i] = s[i]
    q0, q1, q2, q3 = s[6], s[7], s[8], s[9]
    b0, b1, b2 = to_body_xyz(q0, q1, q2, q3, s[3], s[4], s[5])
    out[3], out[4], out[5] = to_world_xyz(q0, q1, q2, q3, b0, b1, b2)


class EstimatorStageState(NamedTuple):
    """The estimator stage's record: ``kind`` (1,) int (:data:`EST_CODE`); ``est`` the
    shared estimator's record (``estimation.EstimatorState``, unused for ``none``;
    ``est.out[:13]`` the estimate estimator_node publishes); ``y`` (13,) the
    controllers' and the observer's input of the last tick (the estimate in the
    measurement layout as its readers decode it from ``estimator/odom``,
    :func:`odometry_wire`, or the stage's input itself for ``none``)."""

    kind: np.ndarray
    est: EstimatorState
    y: np.ndarray


@njit(cache=True, inline='always')
def estimator_stage_step(s, t, y, u_prev):
    """One estimator tick at ``t`` (s): ``s.y`` (13,) <- the estimate from the
    measurement ``y`` (13,) and the command ``u_prev`` (4,) rad/s applied over the
    period ending at ``t`` (``estimation.estimator_step``; a call at a time not after
    the last tick keeps the last estimate) through :func:`odometry_wire` (what the
    readers of ``estimator/odom`` decode), or ``y`` itself for ``none``."""
    if s.kind[0] == EST_NONE:
        for i in range(13):
            s.y[i] = y[i]
        return
    odometry_wire(estimator_step(s.est, y, u_prev, t), s.y)


class ObserverStageState(NamedTuple):
    """The observer stage's record.

    ``kind`` (1,) int (:data:`OBS_CODE`); ``clock`` (2,) (``core.clock``); ``dt`` (1,)
    the control period (s); ``motor`` the nominal motor model; ``P`` the packed
    nominal parameters; ``u``, ``x1``, ``x2``, ``a`` the inputs of the last tick
    (step-mean rotor speeds, measured channels, nominal accelerations); ``d`` (6,)
    ``d_hat``; one record per observer kind (those not in use are unused defaults);
    ``eff`` and ``iso`` the diagnosis (``diagnosis.isolation``).
    """

    kind: np.ndarray
    clock: np.ndarray
    dt: np.ndarray
    motor: MotorState
    P: np.ndarray
    u: np.ndarray
    x1: np.ndarray
    x2: np.ndarray
    a: np.ndarray
    d: np.ndarray
    aftdo: AftdoState
    ndo: NdoState
    eso: EsoState
    eff: EffState
    iso: IsoState


@njit(cache=True, inline='always')
def observer_stage_step(s, t, y, u_prev, cmd_t):
    """One observer tick at ``t`` (s) from ``y`` (13,) and the previous command
    ``u_prev`` (4,) rad/s stamped ``cmd_t`` (s; nan: the command of the previous tick).

    Returns :data:`NO_OBSERVER` (observer ``none``: nothing runs), :data:`CACHED`
    (``t`` not after the last tick: nothing changes), else the loss isolator's
    hypothesis (``diagnosis.isolation.isolation_step``, -1 for none) after the
    observer's step (``s.d``) and the effectiveness estimate (``s.eff.norm``). The
    isolator's pair counts only when this tick is one period after the last one and
    the command is the one of the last tick (``LossIsolator.update``, ``paired``).
    """
    kind = s.kind[0]
    if kind == OBS_NONE:
        return NO_OBSERVER
    started = s.clock[1] != 0.0
    t_prev = s.clock[0]
    if not fresh_tick(s.clock, t):
        return CACHED
    dt = s.dt[0]
    tol = 1e-3 * dt
    paired = (started and abs(t - t_prev - dt) <= tol
              and (math.isnan(cmd_t) or abs(cmd_t - t_prev) <= tol))
    m = s.motor
    observer_inputs(y, u_prev, m.omega, m.c[0] != 0.0 and started, m.c[1], m.c[2], m.c[3],
                    m.c[4], s.P, s.u, s.x1, s.x2, s.a)
    if kind == OBS_AFTDO:
        aftdo_update(s.aftdo, dt, s.x2, s.a, s.d)
    elif kind == OBS_NDO:
        ndo_update(s.ndo, dt, s.x2, s.a, s.d)
    else:
        eso_update(s.eso, s.x1, s.x2, s.a, s.d)
    # the roll and pitch of y: observer_inputs' measured channels (x1 = [p, eta])
    effectiveness_step(s.eff, y, s.d, s.u, s.x1[3], s.x1[4])
    return isolation_step(s.iso, t, y, s.x2, s.a, s.u, u_prev, paired, s.x1[3], s.x1[4])


class PositionStageState(NamedTuple):
    """The position stage's record: ``clock`` (2,); ``c`` (2,) ``[dt (s), t_free (s):
    heading free after this time, nan: never]``; ``ctrl`` the controller's record;
    ``shape`` the reference shaper's (``controllers.shaper``); ``ref`` (10,) the shaped
    reference of the last tick ``[p (3) m, v (3) m/s, a (3) m/s^2, yaw rad]``."""

    clock: np.ndarray
    c: np.ndarray
    ctrl: PositionState
    shape: ShaperState
    ref: np.ndarray


@njit(cache=True, inline='always')
def position_stage_step(s, t, y, ref, dhat):
    """One position tick at ``t`` (s); ``ref`` (10,) the raw reference at ``t``, shaped
    into ``s.ref`` (``controllers.shaper.shape_step``) for the law
    (``controllers.position.position_step``). False (nothing changes) when ``t`` is
    not after the last tick. After ``t_free`` the controller is heading free."""
    if not fresh_tick(s.clock, t):
        return False
    if not math.isnan(s.c[1]) and t > s.c[1] + 1e-9:
        s.ctrl.hf[0] = 1
    shape_step(s.shape, s.c[0], ref, s.ref)
    position_step(s.ctrl, s.c[0], y, s.ref, dhat)
    return True


class AttitudeStageState(NamedTuple):
    """The attitude stage's record: ``clock`` (2,); ``dt`` (1,) s; ``ctrl`` the
    controller's record (``ctrl.out`` the last command, rad/s)."""

    clock: np.ndarray
    dt: np.ndarray
    ctrl: AttitudeState


@njit(cache=True, inline='always')
def attitude_stage_step(s, t, y, qd, thrust, dhat):
    """One attitude tick at ``t`` (s) into ``s.ctrl.out``; False (nothing changes)
    when ``t`` is not after the last tick."""
    if not fresh_tick(s.clock, t):
        return False
    attitude_step(s.ctrl, s.dt[0], y, qd, thrust, dhat)
    return True


class PlantState(NamedTuple):
    """The plant stage's record: ``x`` (17,) true state; ``t`` (1,) s; ``dt`` (1,) RK4
    step (s); ``n`` (1,) int steps per tick; ``P``, ``P_nom`` packed true and nominal
    parameters; ``motor`` the nominal motor model of ``d_true``; ``d_true`` (6,); ``work``
    (6, 17) scratch of the step (RK4 stages, the true derivative)."""

    x: np.ndarray
    t: np.ndarray
    dt: np.ndarray
    n: np.ndarray
    P: np.ndarray
    P_nom: np.ndarray
    motor: MotorState
    d_true: np.ndarray
    work: np.ndarray


@njit(cache=True, inline='always')
def plant_step(s, app, cmd, wind):
    """One control period: ``n`` RK4 steps with the applied speeds ``app`` (4,) rad/s
    and ``wind`` (3,) world m/s, the nominal motor model driven by the commands
    ``cmd`` (4,), then ``d_true`` at the new state (``pipeline.PlantStage``)."""
    m = s.motor
    rk4_n_into(s.x, app, wind, s.P, s.dt[0], s.n[0], s.work)
    motor_lag_step(cmd, m.omega, m.c[0] != 0.0, m.c[1], m.c[2], m.c[3], m.c[4], m.u_eff)
    lumped_disturbance_into(s.x, m.omega, wind, s.P, s.P_nom, s.d_true, s.work[5])
    s.t[0] += s.n[0] * s.dt[0]


def copy_record(rec):
    """A deep copy of a record (named tuple of arrays and records)."""
    return type(rec)(*[copy_record(v) if isinstance(v, tuple) else v.copy() for v in rec])


def restore_record(rec, saved) -> None:
    """Copy ``saved`` (from :func:`copy_record`) back into ``rec``'s arrays, in place."""
    for v, w in zip(rec, saved):
        if isinstance(v, tuple):
            restore_record(v, w)
        else:
            v[...] = w
