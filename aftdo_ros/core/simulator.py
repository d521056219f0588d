"""Offline closed loop over the pipeline stages (no ROS): ``simulate()``.

The loop calls the stages of :mod:`aftdo_ros.core.pipeline` in exactly the tick
order of docs/internals.md (the lockstep graph's order), so an offline run and
a lockstep run of the same scenario and seed agree::

    y     = injector.measure(t_k, wire(plant.state[:13]))
    y_hat = estimator.update(t_k, wire(y), cmd_prev)  # the shared estimate, or y ('none')
    d_hat = observer.update(t_k, y_hat, cmd_prev)
    if k % (Tp/Tc) == 0: q_d, f = position.update(t_k, y_hat, d_hat)
    cmd   = attitude.update(t_k, y_hat, d_hat, q_d, f)
    app   = injector.actuate(t_k, cmd); w = injector.wind(t_k)
    record tick k (state, d_true at t_k, ...); plant.advance(app, cmd, w)

``wire`` is ``stages.odometry_wire``: a state as a node decodes it from the
``nav_msgs/Odometry`` of ``sim/odom`` or ``sensors/odom`` (the world velocity
rotated to the body frame and back, a few ulp), so the stages compute on the
bits the lockstep graph's nodes receive; the estimator stage puts its estimate
through the same wire (``estimator/odom``).
``cmd_prev`` at the first tick is the hover command (the plant starts in a
trimmed hover). Deterministic for a given scenario seed (the only random
elements are the injector's seeded noise/turbulence).

Loss of control (docs/metrics.md#loss-of-control), checked on the true state every tick:

- ``tilt > 90 deg`` (angle between body z and world z),
- ``altitude below ground`` (true z < 0 m),
- ``rotor saturation``: some nominal command at a speed limit
  (``omega_min`` or ``omega_max``) continuously for more than
  ``scenario.saturation_limit_s`` (default 2 s).

Policy: the first event is reported (time, reason) in
``SimResult.loss_of_control``; with ``stop_on_loss=True`` (default) the run
stops at a tilt or ground event (nothing after a crash is meaningful) and
``SimResult.stopped_early`` is set; a saturation event is reported and the
run continues. A non-finite state always stops the run (reason
``'non-finite state'``). Nothing is hidden: the arrays end at the last
simulated tick.
"""
from dataclasses import dataclass, field
import time
from typing import Callable, Optional

import numpy as np

from aftdo_ros.core import closedloop
from aftdo_ros.core.loss import CODE_NONFINITE, LossMonitor
from aftdo_ros.core.metrics import compute_metrics, saturation_limit
from aftdo_ros.core.pipeline import (AttitudeStage, EstimatorStage, InjectorStage,
                                     ObserverStage, odometry_wire, PlantStage, PositionStage)
from aftdo_ros.core.registry import check_controller, check_observer
from aftdo_ros.core.run import RunData, TickRecord


@dataclass
class SimResult(RunData):
    """An offline run: the run type of the core plus the simulator's verdicts.

    Every :class:`~aftdo_ros.core.run.RunData` field is set, the tick vectors
    too (``state`` (N, 17), ``y`` (N, 13), ``q_d`` (N, 4), ``position_tick``);
    N = ticks actually run.

    Attributes
    ----------
    loss_of_control : dict
        ``{"lost": bool, "time_s": float | None, "reason": str | None,
        "events": [(t, reason), ...]}`` (:class:`aftdo_ros.core.loss.LossMonitor`).
    stopped_early : bool
        The run stopped at a crash.
    wall_time_s : float
        Wall time of the run, s.
    """

    loss_of_control: dict = field(default_factory=dict)
    stopped_early: bool = False
    wall_time_s: float = 0.0

    def metrics(self) -> dict:
        """``core.metrics.compute_metrics`` of this run, plus the simulator's
        loss-of-control verdict (``loss_of_control``, ``loss_of_control_time_s``,
        ``loss_of_control_reason``)."""
        out = compute_metrics(self, saturation_limit_s=saturation_limit(self.info))
        loc = self.loss_of_control
        out['loss_of_control'] = bool(loc.get('lost'))
        out['loss_of_control_time_s'] = loc.get('time_s')
        out['loss_of_control_reason'] = loc.get('reason')
        out['loss_of_control_events'] = [[float(a), str(b)] for a, b in loc.get('events', [])]
        out['stopped_early'] = bool(self.stopped_early)
        out['stopped_at_s'] = float(self.t[-1]) if self.stopped_early and self.n else None
        return out


def run_info(scenario, controller: str, observer: str) -> dict:
    """The ``run/info`` dict of an offline run."""
    info = dict(scenario.info())
    info.update({'controller': controller, 'observer': observer, 'mode': 'offline'})
    return info


def _compiled_result(scenario, controller, observer, stages, monitor, progress,
                     wall0) -> Optional[SimResult]:
    r = closedloop.run(scenario, stages, monitor.stop_on_crash, monitor.ground_z, progress)
    if r is None:
        return None
    stopped = monitor.feed_codes(r['codes'], scenario.control_dt)
    if progress is not None:
        progress(scenario.n_ticks if not stopped else r['n'], scenario.n_ticks)
    return SimResult.from_vectors(
        t=r['t'], state=r['state'], y=r['y'], d_true=r['d_true'], d_hat=r['d_hat'],
        pos_ref=r['p_ref'], yaw_ref=r['yaw_ref'], q_d=r['q_d'], thrust_sp=r['thrust'],
        position_tick=r['ptick'], motor_cmd=r['omega_cmd'], motor_applied=r['omega_applied'],
        wind=r['wind'], fault_events=r['events'],
        info=run_info(scenario, controller, observer), source='offline',
        effectiveness=r['effectiveness'], isolation_events=[], mode_events=[],
        loss_of_control=monitor.summary(), stopped_early=stopped,
        wall_time_s=time.perf_counter() - wall0)


def simulate(scenario, controller: str = 'aftdo', observer: Optional[str] = None,
             sink=None, progress: Optional[Callable[[int, int], None]] = None,
             stop_on_loss: bool = True, ground_z: float = 0.0,
             compiled: Optional[bool] = None) -> SimResult:
    """Run ``scenario`` closed loop offline through the pipeline stages.

    Parameters
    ----------
    scenario : Scenario
        From :func:`aftdo_ros.core.scenario.load_scenario`.
    controller : str
        One of ``registry.CONTROLLERS``.
    observer : str, optional
        One of ``registry.OBSERVER_CHOICES``; default: the family's
        (``registry.DEFAULT_OBSERVER``).
    sink : object, optional
        Gets ``sink.tick(TickRecord)`` every tick and ``sink.close()`` at the end
        (e.g. ``aftdo_ros.recording.offline.OfflineBagRecorder``).
    progress : callable, optional
        ``progress(ticks_done, ticks_total)`` about every 1 % of the run.
    stop_on_loss : bool
        Stop at a tilt/ground loss of control (see the module docstring).
    ground_z : float
        Ground altitude (m).
    compiled : bool, optional
        Run the ticks in the compiled loop of :mod:`aftdo_ros.core.closedloop`
        (same kernels, same stage state, same result bit for bit). Default: when
        it supports the scenario and there is no ``sink``; ``False``: the stage
        loop; ``True``: ValueError (saying why) where it does not. A run that
        reaches the motor-loss isolation threshold is flown by the stage loop.

    Returns
    -------
    SimResult
    """
    controller = check_controller(controller)
    observer = check_observer(observer, controller)
    wall0 = time.perf_counter()
    plant = PlantStage(scenario)
    inj = InjectorStage(scenario)
    est = EstimatorStage(scenario)
    obs = ObserverStage(scenario, observer)
    pos = PositionStage(scenario, controller)
    att = AttitudeStage(scenario, controller)
    N = scenario.n_ticks
    every = scenario.position_every
    Tc = scenario.control_dt
    params = scenario.params
    monitor = LossMonitor(params.omega_min, params.omega_max,
                          saturation_limit_s=scenario.saturation_limit_s, ground_z=ground_z,
                          stop_on_crash=stop_on_loss)

    L = {k: [] for k in ('t', 'state', 'd_true', 'y', 'd_hat', 'p_ref', 'yaw_ref', 'q_d',
                         'thrust', 'ptick', 'omega_cmd', 'omega_applied', 'wind')}
    (Lt, Lstate, Ldtrue, Ly, Ldhat, Lpref, Lyaw, Lqd, Lthrust, Lptick, Lcmd, Lapp,
     Lwind) = L.values()
    if compiled is not False:
        stages = {'plant': plant, 'injector': inj, 'estimator': est, 'observer': obs,
                  'position': pos, 'attitude': att}
        why = 'a sink' if sink is not None else closedloop.unsupported(stages, observer)
        if why is None:
            res = _compiled_result(scenario, controller, observer, stages, monitor, progress,
                                   wall0)
            if res is not None:
                return res
            why = 'a run that reaches the motor-loss isolation'
            monitor = LossMonitor(params.omega_min, params.omega_max,
                                  saturation_limit_s=scenario.saturation_limit_s,
                                  ground_z=ground_z, stop_on_crash=stop_on_loss)
            for stage in stages.values():
                stage.reset()
        elif compiled:
            raise ValueError(f'compiled loop: not for {why}')
    events = []
    iso_events = []
    Leff = []
    off = np.zeros(4, dtype=np.bool_)    # rotors switched off by the reduced-attitude mode
    cmd_prev = np.full(4, params.hover_speed)
    q_d = np.array([0.0, 0.0, 0.0, 1.0])
    f_T = params.weight
    stopped = False
    step_progress = max(1, N // 100)
    n_done = 0
    for k in range(N):
        t = k * Tc
        x = plant.state
        # the odometry wires: sim/odom to the injector, sensors/odom to its reader
        y = inj.measure(t, odometry_wire(x))
        y_hat = est.update(t, odometry_wire(y), cmd_prev)
        d_hat = obs.update(t, y_hat, cmd_prev)
        dec = obs.isolation
        if dec is not None:
            iso_events.append(dec)
            pos.on_isolation(dec)
            att.on_isolation(dec)
        n_modes = len(att.mode_events)
        is_pos = (k % every) == 0
        if is_pos:
            q_d, f_T = pos.update(t, y_hat, d_hat)
            p_ref, yaw_ref = pos.last_reference
        cmd = att.update(t, y_hat, d_hat, q_d, f_T)
        app = inj.actuate(t, cmd)
        wind = inj.wind(t)
        fa = None
        if inj.changed(t):
            fa = inj.active(t)
            events.append(fa)
        Lt.append(t)
        Lstate.append(x)
        Ldtrue.append(plant.d_true.copy())
        Ly.append(y)
        Ldhat.append(d_hat)
        Lpref.append(p_ref)
        Lyaw.append(yaw_ref)
        Lqd.append(q_d)
        Lthrust.append(f_T)
        Lptick.append(is_pos)
        Lcmd.append(cmd)
        Lapp.append(app)
        Lwind.append(wind)
        Leff.append(obs.effectiveness)
        mode_ev = att.mode_events[-1] if len(att.mode_events) > n_modes else None
        n_done = k + 1
        if sink is not None:
            sink.tick(TickRecord(t=t, state=x, d_true=plant.d_true.copy(), y=y, d_hat=d_hat,
                                 pos_ref=p_ref, yaw_ref=yaw_ref, q_d=q_d, thrust_sp=f_T,
                                 position_tick=is_pos, motor_cmd=cmd, motor_applied=app,
                                 wind=wind, fault_active=fa, effectiveness=obs.effectiveness,
                                 isolation=dec, mode_event=mode_ev))
        # loss-of-control checks on the true state at t_k
        if att.reduced is not None:
            off[:] = False
            off[[m - 1 for m in att.reduced.failed]] = True
        crash = monitor.check(t, x, cmd, off, att.reduced is not None)
        if crash and (stop_on_loss or crash == CODE_NONFINITE):
            stopped = True
            break
        plant.advance(app, cmd, wind)
        cmd_prev = cmd
        if progress is not None and (k % step_progress == 0):
            progress(k, N)
    if progress is not None:
        progress(N if not stopped else n_done, N)
    if sink is not None:
        sink.close()

    def arr(key, width):
        v = L[key]
        return np.array(v, dtype=float).reshape(len(v), width) if v else np.zeros((0, width))

    return SimResult.from_vectors(
        t=np.array(Lt, dtype=float), state=arr('state', 17), y=arr('y', 13),
        d_true=arr('d_true', 6), d_hat=None if obs.observer is None else arr('d_hat', 6),
        pos_ref=arr('p_ref', 3), yaw_ref=np.array(Lyaw, dtype=float), q_d=arr('q_d', 4),
        thrust_sp=np.array(Lthrust, dtype=float), position_tick=np.array(Lptick, dtype=bool),
        motor_cmd=arr('omega_cmd', 4), motor_applied=arr('omega_applied', 4),
        wind=arr('wind', 3), fault_events=events,
        info=run_info(scenario, controller, observer), source='offline',
        effectiveness=(None if obs.observer is None
                       else np.array(Leff, dtype=float).reshape(-1, 4)),
        isolation_events=iso_events, mode_events=list(att.mode_events),
        loss_of_control=monitor.summary(), stopped_early=stopped,
        wall_time_s=time.perf_counter() - wall0)
