"""The offline closed loop compiled: the stages' own steps called from one numba loop.

:func:`aftdo_ros.core.simulator.simulate` runs a scenario tick by tick through
the pipeline stages (the code the nodes run). Per tick that is a few dozen
Python calls around numba steps that take microseconds. Here the same tick
(docs/internals.md, tick order of the lockstep graph) runs inside one
``@njit`` function, :func:`run_ticks`, which keeps only the loop order: it
calls the very steps of :mod:`aftdo_ros.core.stages` the stage objects call,
on the stage objects' own records (``stage.record``), so every per-tick rule
(first-sample starts, persistence counts, the clock) has one home.

The fault injector's models are functions of time only for the kinds
supported here, so :func:`plan` evaluates them in Python *with the injector's
own model objects* (``SensorFault.offset``, ``ActuatorFault.alpha``,
``FaultInjector.wind``, ``Scenario.reference_at``) once per interval where the
active set is constant and nothing ramps, and once per tick where something
varies (ramps, drift, noise, gusts, turbulence), in the tick order of the stage
loop (so seeded noise draws the same numbers). ``run_ticks`` applies them with
``stages.measure_step`` and ``stages.actuate_step`` (the injector's own
arithmetic, ``faults.wires``).

Not supported (``unsupported`` says why and ``simulate`` runs the stage loop):
Euler-angle sensor channels (the injector's Euler round trip),
``sensor_freeze``/``sensor_dropout`` (holds of the last output),
``stuck_rotor`` (captures the command), a ``sink`` (per-tick records). A run
in which the loss isolator reaches a complete-loss decision (after which the
fault-tolerant modes run, in Python) is flown again by the stage loop from
the start (the stages' ``reset()``).
The result equals the stage loop's bit for bit (test_closedloop.py), and so
the lockstep graph's.
"""
import math
from typing import NamedTuple

import numpy as np
from numba import njit

from aftdo_ros.core import stages as st
from aftdo_ros.core.faults.sensor import Y_INDEX
from aftdo_ros.core.loss import saturation_tol, tick_check

OBS_CODE = st.OBS_CODE
STATIC_ACTUATOR = ('loe', 'motor_failure')
TIMED_SENSOR = ('sensor_bias', 'sensor_drift', 'sensor_noise')


class LoopState(NamedTuple):
    """The loop's own variables between the stages: ``c`` (3,) ``[Tc (s), ground_z (m),
    saturation tol (rad/s)]``; ``n`` (2,) int ``[position_every, stop_on_crash]``;
    ``cmd_prev`` (4,) rad/s; ``q_d`` (4,); ``f_T`` (1,) N; ``p_ref`` (3,) m;
    ``yaw_ref`` (1,) rad."""

    c: np.ndarray
    n: np.ndarray
    cmd_prev: np.ndarray
    q_d: np.ndarray
    f_T: np.ndarray
    p_ref: np.ndarray
    yaw_ref: np.ndarray


class Plan(NamedTuple):
    """Per-tick inputs (rows ``k - k0``): ``draw`` (n, 12) sensor-noise normals,
    ``s_on``/``s_off`` (n, ns) additive sensor faults, ``alpha`` (n, na) speed
    effectiveness, ``wind`` (n, 3) world m/s, ``ref`` (n, 10) raw position references
    (the position stage shapes them)."""

    draw: np.ndarray
    s_on: np.ndarray
    s_off: np.ndarray
    alpha: np.ndarray
    wind: np.ndarray
    ref: np.ndarray


class Log(NamedTuple):
    """Per-tick records (rows ``k``), as the stage loop of ``simulate`` keeps them."""

    t: np.ndarray
    state: np.ndarray
    d_true: np.ndarray
    y: np.ndarray
    d_hat: np.ndarray
    p_ref: np.ndarray
    yaw_ref: np.ndarray
    q_d: np.ndarray
    thrust: np.ndarray
    ptick: np.ndarray
    omega_cmd: np.ndarray
    omega_applied: np.ndarray
    wind: np.ndarray
    effectiveness: np.ndarray
    codes: np.ndarray


LOG_FIELDS = tuple(Log.__annotations__)


def new_log(N: int) -> Log:
    """An empty :class:`Log` of ``N`` ticks."""
    return Log(np.zeros(N), np.zeros((N, 17)), np.zeros((N, 6)), np.zeros((N, 13)),
               np.zeros((N, 6)), np.zeros((N, 3)), np.zeros(N), np.zeros((N, 4)), np.zeros(N),
               np.zeros(N, dtype=np.bool_), np.zeros((N, 4)), np.zeros((N, 4)),
               np.zeros((N, 3)), np.zeros((N, 4)), np.zeros(N, dtype=np.int64))


@njit(cache=True)
def run_ticks(k0, k1, loop, plan, log, wires, plant, est, obs, pos, att):
    """Ticks ``k0 .. k1 - 1`` of the closed loop (module docstring), in place.

    ``loop`` a :class:`LoopState`, ``plan`` the :class:`Plan` rows of these ticks,
    ``log`` the :class:`Log`; ``wires``, ``plant``, ``est``, ``obs``, ``pos``, ``att``
    the records of the stages (``stages``). The observer and the controllers read
    ``est.y``, the estimator stage's output (the shared estimate or ``y``). Returns
    the number of ticks run (less than ``k1 - k0`` after a crash with
    ``stop_on_crash`` or a non-finite state), or -1 when the loss isolator reaches a
    decision (left to the stage loop).
    """
    # the records' arrays as locals: one reference each for the whole call
    Lt, Lstate, Ldtrue, Ly, Ldhat = log.t, log.state, log.d_true, log.y, log.d_hat
    Lpref, Lyaw, Lqd, Lthrust, Lptick = log.p_ref, log.yaw_ref, log.q_d, log.thrust, log.ptick
    Lcmd, Lapp, Lwind, Leff, Lcodes = (log.omega_cmd, log.omega_applied, log.wind,
                                       log.effectiveness, log.codes)
    draw, s_on, s_off, alpha, wind, ref = (plan.draw, plan.s_on, plan.s_off, plan.alpha,
                                           plan.wind, plan.ref)
    cmd_prev, q_d, f_T, p_ref, yaw_ref = (loop.cmd_prev, loop.q_d, loop.f_T, loop.p_ref,
                                          loop.yaw_ref)
    x, d_true = plant.x, plant.d_true
    d, eff, p_out, a_out = obs.d, obs.eff.norm, pos.ctrl.out, att.ctrl.out
    p_shaped = pos.ref
    yh = est.y
    Tc, ground_z, tol = loop.c[0], loop.c[1], loop.c[2]
    every, stop_crash = loop.n[0], loop.n[1] != 0
    lo, hi = wires.lim[0], wires.lim[1]
    y = np.empty(13)
    xw = np.empty(13)
    yw = np.empty(13)
    no_off = np.zeros(4, dtype=np.bool_)   # no rotor switched off: no mode runs here
    dha = np.empty(3)
    app = np.empty(4)
    cmd = np.empty(4)
    for k in range(k0, k1):
        j = k - k0
        t = k * Tc
        for i in range(17):
            Lstate[k, i] = x[i]
        # the odometry wires of the graph: sim/odom to the injector, sensors/odom to its
        # reader (stages.odometry_wire; estimator/odom's inside the estimator stage)
        st.odometry_wire(x, xw)
        st.measure_step(wires, xw, draw[j], s_on[j], s_off[j], y)
        st.odometry_wire(y, yw)
        st.estimator_stage_step(est, t, yw, cmd_prev)
        hyp = st.observer_stage_step(obs, t, yh, cmd_prev, math.nan)
        if hyp >= 0:
            return -1
        for i in range(3):
            dha[i] = d[3 + i]
        is_pos = (k % every) == 0
        if is_pos:
            st.position_stage_step(pos, t, yh, ref[j], d)
            for i in range(3):
                p_ref[i] = p_shaped[i]
            yaw_ref[0] = p_shaped[9]
            for i in range(4):
                q_d[i] = p_out[i]
            f_T[0] = p_out[4]
        st.attitude_stage_step(att, t, yh, q_d, f_T[0], dha)
        for i in range(4):
            cmd[i] = a_out[i]
        st.actuate_step(wires, cmd, alpha[j], app)
        # record tick k
        Lt[k] = t
        for i in range(6):
            Ldtrue[k, i] = d_true[i]
            Ldhat[k, i] = d[i]
        for i in range(13):
            Ly[k, i] = y[i]
        for i in range(3):
            Lpref[k, i] = p_ref[i]
            Lwind[k, i] = wind[j, i]
        Lyaw[k] = yaw_ref[0]
        for i in range(4):
            Lqd[k, i] = q_d[i]
            Lcmd[k, i] = cmd[i]
            Lapp[k, i] = app[i]
            Leff[k, i] = eff[i]
        Lthrust[k] = f_T[0]
        Lptick[k] = is_pos
        code = tick_check(x, cmd, lo, hi, tol, ground_z, no_off, False)
        Lcodes[k] = code
        crash = code % 10
        if crash != 0 and (stop_crash or crash == 3):
            return j + 1
        st.plant_step(plant, app, cmd, wind[j])
        for i in range(4):
            cmd_prev[i] = cmd[i]
    return k1 - k0


def _first_tick(T: float, Tc: float, n: int) -> int:
    """Smallest k in [0, n] with ``k * Tc >= T`` (the loop's own ``t = k * Tc``)."""
    if T <= 0.0:
        return 0
    if not math.isfinite(T):
        return n
    k = max(0, min(n, int(math.ceil(T / Tc))))
    while k > 0 and (k - 1) * Tc >= T:
        k -= 1
    while k < n and k * Tc < T:
        k += 1
    return k


def unsupported(stages, observer: str) -> str | None:
    """Why the compiled loop cannot run these stages (None: it can)."""
    if observer not in OBS_CODE:
        return f'observer {observer!r}'
    obs = stages['observer']
    if obs.observer is not None and not obs.motor_model:
        return 'observer without the motor model'
    for e in stages['injector'].injector.entries:
        kind = e.fault.kind
        if kind in ('sensor_freeze', 'sensor_dropout', 'stuck_rotor'):
            return f'fault kind {kind}'
        if kind in TIMED_SENSOR:
            ch = e.model.channels
            if len(ch) != 1 or Y_INDEX[ch[0]] < 0:
                return f'{kind} on channel {e.fault.channel!r}'
    return None


def plan(scenario, injector, N: int):
    """Per-tick injector inputs and position references for ticks 0..N-1.

    Returns ``segments`` (list of ``(k0, k1, changed)``: intervals with one
    active set; ``changed`` is True where the active set differs from the
    previous tick's), ``s_idx``, ``s_off`` (N, ns), ``a_mot``, ``a_alpha``
    (N, na), ``wind`` (N, 3), ``ref`` (N, 10) (rows of position ticks filled).
    """
    Tc = scenario.control_dt
    entries = injector.entries
    cuts = {0, N}
    for e in entries:
        f = e.fault
        for T in (f.start, f.end, e.t_from, e.t_until,
                  f.start + getattr(f, 'ramp', 0.0)):
            if math.isfinite(T):
                cuts.add(_first_tick(T, Tc, N))
    cuts = sorted(c for c in cuts if 0 <= c <= N)
    sensors = [e for e in entries if e.fault.kind in TIMED_SENSOR]
    actuators = [e for e in entries if e.fault.kind in STATIC_ACTUATOR]
    s_idx = np.array([Y_INDEX[e.model.channels[0]] for e in sensors], dtype=np.int64)
    a_mot = np.array([e.model.motor for e in actuators], dtype=np.int64)
    s_off = np.zeros((N, len(sensors)))
    s_on = np.zeros((N, len(sensors)), dtype=np.bool_)
    a_alpha = np.ones((N, len(actuators)))
    wind = np.zeros((N, 3))
    segments = []
    for k0, k1 in zip(cuts[:-1], cuts[1:]):
        if k1 <= k0:
            continue
        t0 = k0 * Tc
        active = [e for e in entries if e.active(t0)]
        segments.append((k0, k1, injector.changed(t0)))

        per_tick = [e for e in active
                    if e.fault.kind in ('sensor_drift', 'sensor_noise', 'gust', 'dryden')
                    or getattr(e.fault, 'ramp', 0.0) > 0.0]
        timed = bool(per_tick)
        ticks = range(k0, k1) if timed else (k0,)
        for k in ticks:
            t = k * Tc
            for j, e in enumerate(sensors):
                if e in active:
                    s_off[k, j] = e.model.offset(t)
                    s_on[k, j] = True
            for j, e in enumerate(actuators):
                if e in active:
                    a_alpha[k, j] = e.model.alpha(t)
            wind[k] = injector.wind(t)
        if not timed:
            s_off[k0:k1] = s_off[k0]
            s_on[k0:k1] = s_on[k0]
            a_alpha[k0:k1] = a_alpha[k0]
            wind[k0:k1] = wind[k0]
    ref = np.zeros((N, 10))
    every = scenario.position_every
    if scenario.reference['kind'] == 'hover':
        p, v, a, yaw = scenario.reference_at(0.0)
        ref[::every, 0:3], ref[::every, 3:6], ref[::every, 6:9] = p, v, a
        ref[::every, 9] = yaw
    else:
        for k in range(0, N, every):
            p, v, a, yaw = scenario.reference_at(k * Tc)
            ref[k, 0:3], ref[k, 3:6], ref[k, 6:9] = p, v, a
            ref[k, 9] = yaw
    return segments, s_idx, s_on, s_off, a_mot, a_alpha, wind, ref


def run(scenario, stages: dict, stop_on_loss: bool, ground_z: float, progress=None) -> dict:
    """Run the whole scenario through :func:`run_ticks` on the stage objects' records.

    ``stages``: ``plant``, ``injector``, ``estimator``, ``observer``, ``position``,
    ``attitude`` (pipeline stage objects, fresh). Returns the per-tick arrays of :class:`Log`
    (``codes`` the loss-of-control codes of ``tick_check``), ``n`` (ticks run) and
    ``events`` (``injector.active`` dicts where the active set changed); None when
    the loss isolator reaches a decision (the stages are then spent: ``reset()``
    them for the stage loop).
    """
    N = scenario.n_ticks
    Tc = scenario.control_dt
    plant, inj = stages['plant'], stages['injector']
    obs, pos, att = stages['observer'], stages['position'], stages['attitude']
    params = scenario.params
    w_lo, w_hi = float(params.omega_min), float(params.omega_max)
    segments, s_idx, s_on, s_off, a_mot, a_alpha, wind, ref = plan(scenario, inj.injector, N)
    noise = inj.injector.noise
    n_on = bool(noise.enabled)
    draw = noise.draws(N) if n_on else np.zeros((N, 12))
    wires = st.WireState(np.concatenate([[1.0 if n_on else 0.0], noise.sigmas]), s_idx,
                         a_mot, np.array([w_lo, w_hi]))
    p0, yaw0 = pos.last_reference
    loop = LoopState(np.array([Tc, float(ground_z), saturation_tol(w_hi)]),
                     np.array([scenario.position_every, 1 if stop_on_loss else 0],
                              dtype=np.int64),
                     np.full(4, float(params.hover_speed)), np.array([0.0, 0.0, 0.0, 1.0]),
                     np.array([float(params.weight)]), np.array(p0, dtype=float),
                     np.array([float(yaw0)]))
    log = new_log(N)
    records = (wires, plant.record, stages['estimator'].record, obs.record, pos.record,
               att.record)
    events = []
    n_done = 0
    for k0, k1, changed in segments:
        if changed:
            events.append(inj.active(k0 * Tc))
        sl = slice(k0, k1)
        rows = Plan(draw[sl], s_on[sl], s_off[sl], a_alpha[sl], wind[sl], ref[sl])
        ran = run_ticks(k0, k1, loop, rows, log, *records)
        if ran < 0:
            return None
        n_done = k0 + ran
        if progress is not None:
            progress(n_done, N)
        if ran < k1 - k0:
            break
    # the Python side of the stages as the stage loop leaves it
    if n_done:
        inj.injector.see((n_done - 1) * Tc)
        if obs.observer is not None:
            obs.effectiveness = obs.record.eff.norm.copy()
        if ref.shape[0]:
            pos.last_reference = (loop.p_ref.copy(), float(loop.yaw_ref[0]))
    res = {k: v[:n_done] for k, v in zip(LOG_FIELDS, log)}
    if obs.observer is None:
        res['d_hat'] = None
        res['effectiveness'] = None
    res['n'] = n_done
    res['events'] = events
    return res
