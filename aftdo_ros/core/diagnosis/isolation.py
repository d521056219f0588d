"""Per-motor effectiveness from the observer's ``d_hat``, and complete-loss isolation.

Effectiveness (docs/motor_loss.md). The lumped disturbance the observer
estimates contains the rotors' thrust deficit ``(Lambda - I) F`` mapped through
the allocation matrix ``B`` ('+' or 'x', 4 x 4, invertible)::

    w_d = [m (R e3) . d_p,  I (W d_eta)]        (N along body z; N m body)
    dF  = B^-1 w_d                              (N per rotor, body)
    lambda_i = 1 + dF_i / F_i,  F_i = k_f u_i^2

``u`` are the rotor speeds the observer's nominal model used over the step
(the commands through the known motor lag, ``ObserverStage``), so ``lambda``
is the *thrust* fraction (``efficiency`` = speed fraction = ``sqrt(lambda)``,
docs/faults.md#actuator-faults). ``R e3 . d_p`` is the body-z component of the
translational disturbance (exact for any tilt, unlike ``d_z``); ``W`` the
Euler-rate matrix (``d_eta = W^-1 I^-1 tau_d``, so ``tau_d = I W d_eta``).
Everything else in ``d`` (drag, rotor gyroscopic torque, wind along body z, model
mismatch) is attributed to the rotors too: the estimate is low-pass filtered. A
rotor whose nominal thrust is below ``f_floor`` gives no information: its estimate
is held. A model error common to all rotors (the benchmark's +10 % mass and -5 %
``k_f`` read ``lambda = 1.16`` on every healthy rotor) cannot be told from a uniform
thrust change, so the published estimate is relative to the best rotor,
``lambda_i / max_j lambda_j`` (``value``: against the nominal model).

Isolation uses the same observer inputs, but not the slow ``d_hat`` (its slew bound
``1.1 L_max`` takes ~22 ms to reach a lost rotor's deficit, and every 10 ms of
delay leaves ~0.5 rad/s of rate no remaining rotor can stop; docs/motor_loss.md):
the one-step residual ``rho_k = (x2_k - x2_{k-1}) / dt - a_nom,k`` (no smoothing),
mapped to a body wrench ``w_rho`` as above, is fitted with a *single* rotor
deficit by weighted least squares over the four wrench rows (weights ``1 / sigma^2``
of the wrench noise the measurement noise puts into ``rho``)::

    dF_i = sum_j B_ji w_rho,j / s_j^2 / sum_j B_ji^2 / s_j^2,   mu_i = 1 + dF_i / F_i

Motor ``i`` is declared completely lost when ``mu_i`` is the lowest of the
four and below ``threshold`` for ``persistence_s`` (a further motor only within
``window_s`` of the first). Two *opposing* rotors lost together cancel each
other's roll and pitch torque: the pair hypotheses (1, 3) and (2, 4), fitted with
the column ``B_i + B_o`` (equal deficits), isolate both at once after
``pair_persistence_s`` as the lowest of all hypotheses (a noisy pair fit below a
single rotor's does not restart that rotor's count). A one-tick spike (a gyro-bias
step) does not pass the persistence. The decision rules, the onset rule and the
tests that tell a sensor fault, a fast motor and a partial loss
(``LossIsolator.partial``) from a complete loss: :mod:`~.decisions`. The decision is
a dict ``{"motor": i (1..4), "effectiveness": lambda_i (thrust, d_hat), "efficiency":
sqrt(lambda_i) (speed), "fit": mu_i, "fit_measured": mu_m, "lag_allowance" (thrust
fraction), "t_detect": s, "motors": [all isolated so far]}``.
"""
import math
from typing import NamedTuple

from numba import njit
import numpy as np

from aftdo_ros.core.diagnosis import decisions
from aftdo_ros.core.diagnosis.decisions import (count_step, lag_allowance,  # noqa: F401
                                                lag_explains, measured_agrees,
                                                onset_band_step, onset_step, onset_track,
                                                plausible, quiet_before, quiet_track)
from aftdo_ros.core.diagnosis.iso_params import IsolationParams, isolation_params  # noqa: F401
from aftdo_ros.core.observers.model import motor_lag_step
from aftdo_ros.core.plant.rotors import allocation_matrix, allocation_matrix_inv
from aftdo_ros.core.rotation import euler_torque, euler_xyzw


@njit(cache=True, inline='always')
def wrench(y, d, mass, inertia, phi, th):
    """Body wrench ``(f (N, body z), tau (3) N m body)`` of a lumped disturbance ``d`` (6,).

    ``f = m (R e3) . d_p``, ``tau = I W d_eta`` (module docstring) at the attitude of ``y``
    (quaternion xyzw at 6:10), roll ``phi`` and pitch ``th`` (rad, ``rotation.euler_xyzw``)."""
    qx, qy, qz, qw = y[6], y[7], y[8], y[9]
    b0, b1 = 2.0 * (qx * qz + qy * qw), 2.0 * (qy * qz - qx * qw)
    b2 = 1.0 - 2.0 * (qx * qx + qy * qy)
    t0, t1, t2 = euler_torque(phi, th, inertia[0], inertia[1], inertia[2], d[3], d[4], d[5])
    return mass * (b0 * d[0] + b1 * d[1] + b2 * d[2]), t0, t1, t2


@njit(cache=True, inline='always')
def effectiveness_kernel(y, d, u, Binv, mass, inertia, k_f, f_floor, a, raw, value, norm,
                         phi, th):
    """One tick of :class:`EffectivenessEstimator`, in place on ``raw``, ``value``
    (filtered, against the nominal model) and ``norm`` (``value`` over its largest
    entry when that is above 0.5, else ``value``); ``phi``, ``th`` as :func:`wrench`'s."""
    w = wrench(y, d, mass, inertia, phi, th)
    for i in range(4):
        dF = Binv[i, 0] * w[0] + Binv[i, 1] * w[1] + Binv[i, 2] * w[2] + Binv[i, 3] * w[3]
        F = k_f * (u[i] * u[i])
        if F > f_floor:
            raw[i] = 1.0 + dF / F
            value[i] += a * (raw[i] - value[i])
    top = max(max(value[0], value[1]), max(value[2], value[3]))
    for i in range(4):
        norm[i] = value[i] / top if top > 0.5 else value[i]


@njit(cache=True, inline='always')
def isolation_fit_kernel(y, x2, a_nom, u, cmd, x2_prev, flag, G, GB, hyp, mass, inertia,
                         k_f, f_floor, dt, lag, om_fast, fit, fitm, w, allow, work, phi, th):
    """One tick of the isolator's fits (module docstring), in place.

    ``x2_prev`` (6,) and ``flag`` (1,) int (1 once ``x2_prev`` holds a sample)
    are the residual's memory; ``G`` (H, 4) the weighted single-hypothesis
    fits, ``GB`` (H, 4) their response to each rotor's thrust (``G B``); ``hyp``
    (H, 2) int the motors (0..3) of each hypothesis, ``-1`` unused; ``cmd`` (4,) the
    command applied over the step (rad/s); ``lag`` (4,) ``[decay, avg, omega_min,
    omega_max]`` of the fastest motor lag (``decay < 0``: the lag test off) and
    ``om_fast`` (4,) its speeds (rad/s;
    :func:`~aftdo_ros.core.observers.model.motor_lag_step`, started at ``u``);
    ``fit`` (H,) <- ``mu`` (1.0 where undefined); ``fitm`` (H,) <- the fit of the
    measured rate change alone, ``(x2_k - x2_{k-1}) / dt`` without ``a_nom``; ``w`` (4,)
    <- the residual wrench ``w_rho`` (N body z, N m body); ``allow`` (H,) <- the deficit
    a faster motor lag could fake (:func:`lag_allowance`), as a fraction of the
    hypothesis' nominal thrust per rotor (0.0 where undefined); ``work`` (3, >= 6) scratch;
    ``phi``, ``th`` the roll and pitch of ``y`` (rad, as :func:`wrench`'s).
    Returns False on the first call.
    """
    if flag[0] == 0:
        for i in range(6):
            x2_prev[i] = x2[i]
        for i in range(4):
            om_fast[i] = u[i]
        flag[0] = 1
        for j in range(fit.shape[0]):
            fit[j] = 1.0
            fitm[j] = 1.0
            allow[j] = 0.0
        return False
    meas, rho, u_fast = work[0], work[1], work[2]
    for i in range(6):
        meas[i] = (x2[i] - x2_prev[i]) / dt
        rho[i] = meas[i] - a_nom[i]
        x2_prev[i] = x2[i]
    wm = wrench(y, meas, mass, inertia, phi, th)
    w[0], w[1], w[2], w[3] = wrench(y, rho, mass, inertia, phi, th)
    if lag[0] < 0.0:
        for j in range(allow.shape[0]):
            allow[j] = 0.0
    else:
        motor_lag_step(cmd, om_fast, True, lag[0], lag[1], lag[2], lag[3], u_fast)
        lag_allowance(u_fast, u, GB, k_f, allow)
    for j in range(fit.shape[0]):
        dF = G[j, 0] * w[0] + G[j, 1] * w[1] + G[j, 2] * w[2] + G[j, 3] * w[3]
        dFm = G[j, 0] * wm[0] + G[j, 1] * wm[1] + G[j, 2] * wm[2] + G[j, 3] * wm[3]
        F = 0.0
        n = 0
        ok = True
        for m in range(hyp.shape[1]):
            i = hyp[j, m]
            if i >= 0:
                Fi = k_f * u[i] * u[i]
                if Fi <= f_floor:
                    ok = False
                F += Fi
                n += 1
        fit[j] = 1.0 + dF / (F / n) if ok else 1.0
        fitm[j] = 1.0 + dFm / (F / n) if ok else 1.0
        allow[j] = allow[j] / (F / n) if ok else 0.0
    return True


class EffState(NamedTuple):
    """The effectiveness estimator's record: ``c`` (4,) ``[mass (kg), k_f (N s^2),
    f_floor (N), a (filter gain)]``, ``inertia`` (3,) kg m^2, ``Binv`` (4, 4), and the
    estimates ``raw``, ``value``, ``norm`` (4,) (thrust fractions)."""

    c: np.ndarray
    inertia: np.ndarray
    Binv: np.ndarray
    raw: np.ndarray
    value: np.ndarray
    norm: np.ndarray


@njit(cache=True, inline='always')
def effectiveness_step(s, y, d, u, phi, th):
    """One tick of :class:`EffectivenessEstimator` on its record ``s`` (``phi``, ``th``
    the roll and pitch of ``y``, rad, ``rotation.euler_xyzw``)."""
    effectiveness_kernel(y, d, u, s.Binv, s.c[0], s.inertia, s.c[1], s.c[2], s.c[3], s.raw,
                         s.value, s.norm, phi, th)


class IsoState(NamedTuple):
    """The loss isolator's record.

    ``c`` (16,) ``[dt (s), mass (kg), k_f (N s^2), f_floor (N), threshold, window_s (s),
    t_first (s, time of the first decision; nan before), measured_fraction,
    mu_floor, lag_fraction, onset, onset_healthy, onset mean gain, onset_floor,
    onset_early, onset_quiet]``; ``n``
    (3,) int the persistence counts of a single rotor and of a pair, and the onset
    rule's longest fall (ticks);
    ``inertia`` (3,); ``G`` (H, 4) and ``hyp`` (H, 2) the hypotheses' fits and motors;
    ``x2_prev`` (6,) and ``flag`` (1,) the residual's memory; ``fits`` (H,) the last
    fits ``mu``; ``fit`` (4,) the single-rotor ones; ``count`` (H,) int the
    persistence counts; ``free`` (H,) int 1 while no motor of the hypothesis is
    isolated; ``fitm`` (H,) the last fits of the measured rate change alone; ``w``
    (4,) the last residual wrench; ``GB`` (H, 4) the fits' response to each rotor's
    thrust, ``lag`` (4,) the fastest motor lag ``[decay, avg, omega_min (rad/s),
    omega_max (rad/s)]``, ``om_fast`` (4,) its rotor speeds (rad/s) and ``allow`` (H,)
    the last lag allowances (thrust fraction; :func:`lag_allowance`); ``onset`` (3, 4)
    the onset rule's memory (mean, ticks below, mean before; :func:`onset_track`); ``work``
    (3, 6) scratch of the fits; ``quiet`` (5,) the quiet test's memory (:func:`quiet_track`).
    """

    c: np.ndarray
    n: np.ndarray
    inertia: np.ndarray
    G: np.ndarray
    hyp: np.ndarray
    x2_prev: np.ndarray
    flag: np.ndarray
    fits: np.ndarray
    fit: np.ndarray
    count: np.ndarray
    free: np.ndarray
    fitm: np.ndarray
    w: np.ndarray
    GB: np.ndarray
    lag: np.ndarray
    om_fast: np.ndarray
    allow: np.ndarray
    onset: np.ndarray
    work: np.ndarray
    quiet: np.ndarray


@njit(cache=True, inline='always')
def isolation_step(s, t, y, x2, a_nom, u, cmd, paired, phi, th):
    """One tick of the isolator's fits, persistence counts and measured test on ``s``
    (``u`` (4,) the modelled and ``cmd`` (4,) the commanded rotor speeds over the step,
    rad/s; ``phi``, ``th`` the roll and pitch of ``y``, rad, ``rotation.euler_xyzw``).

    Returns the hypothesis (row of ``s.hyp``) whose fit has been the lowest of the
    free ones (a single rotor: of the free single rotors) and below ``threshold``
    for its persistence (:func:`count_step`) and whose measured rate change agrees
    (:func:`measured_agrees`) and that a faster motor lag does not explain
    (:func:`lag_explains`; one that fails either keeps its count and is tested again
    at the next tick), else -1. A counting hypothesis with an implausible fit
    (:func:`plausible`) restarts its count. A tick that is not ``paired``
    (``LossIsolator.update``) resets the residual pair and the counts; after
    ``window_s`` from the first decision no further hypothesis is returned.
    """
    c, count, fits, free = s.c, s.count, s.fits, s.free
    if not paired:
        s.flag[0] = 0
        for j in range(count.shape[0]):
            count[j] = 0
        s.onset[1, :] = 0.0
        s.onset[2, :] = 0.0
    if not isolation_fit_kernel(y, x2, a_nom, u, cmd, s.x2_prev, s.flag, s.G, s.GB, s.hyp,
                                c[1], s.inertia, c[2], c[3], c[0], s.lag, s.om_fast, fits,
                                s.fitm, s.w, s.allow, s.work, phi, th):
        return -1
    if not math.isnan(c[6]) and t > c[6] + c[5]:
        return -1
    fit = s.fit
    for i in range(4):
        fit[i] = fits[i]
    j = count_step(fits, free, count, s.n[0], s.n[1], c[4])
    quiet_track(fits, s.onset[0], s.onset[1], s.quiet, c[10], c[12])
    onset_track(fits, s.onset[0], s.onset[1], s.onset[2], c[10], c[12])
    if j < 0 and c[10] > 0.0:
        j = onset_step(count, free, s.onset[1], s.onset[2], c[11], s.n[2])
    if j < 0 and c[10] > 0.0 and c[14] > c[13]:
        j = onset_band_step(fits, free, s.onset[1], s.onset[2], c[11], c[13], c[14])
    for h in range(count.shape[0]):
        if count[h] > 0 and not plausible(h, fits, s.fitm, c[8]):
            count[h] = 0
            if h == j:
                j = -1
    if j >= 0 and (not measured_agrees(j, fits, s.fitm, c[7])
                   or lag_explains(j, fits, s.allow, c[9])):
        return -1
    return j


class _NominalVehicle:
    """The nominal vehicle terms both estimators below use.

    Parameters
    ----------
    params : VehicleParams
    dt : float
        Control period (s).
    cfg : IsolationParams, optional
        Defaults: ``IsolationParams()``.

    Attributes
    ----------
    cfg : IsolationParams
    dt : float
        s.
    mass : float
        kg.
    inertia : ndarray (3,)
        Principal inertia, kg m^2.
    k_f : float
        Thrust coefficient, N s^2.
    f_floor : float
        Rotor thrust (N) below which a rotor's fit is not trusted
        (``cfg.f_floor`` x hover thrust per rotor).
    """

    def __init__(self, params, dt: float, cfg: IsolationParams | None = None) -> None:
        self.cfg = cfg or IsolationParams()
        self.dt = float(dt)
        self.mass = float(params.mass)
        self.inertia = np.asarray(params.inertia, dtype=float)
        self.k_f = float(params.k_f)
        self.f_floor = self.cfg.f_floor * float(params.weight) / 4.0


class EffectivenessEstimator(_NominalVehicle):
    """Per-motor thrust effectiveness (4,) from ``d_hat`` at the control rate.

    Parameters as :class:`_NominalVehicle` (``params``, ``dt`` s, ``cfg``).
    ``state`` is its record (:class:`EffState`), stepped by :func:`effectiveness_step`.
    """

    def __init__(self, params, dt: float, cfg: IsolationParams | None = None) -> None:
        super().__init__(params, dt, cfg)
        self.a = 1.0 - math.exp(-float(dt) / self.cfg.tau_filter)
        self.record = EffState(
            np.array([self.mass, self.k_f, self.f_floor, self.a]), self.inertia,
            np.ascontiguousarray(allocation_matrix_inv(params), dtype=float), np.ones(4),
            np.ones(4), np.ones(4))
        self.Binv, self.raw = self.record.Binv, self.record.raw
        self.value, self.norm = self.record.value, self.record.norm

    def update(self, y13, d_hat6, u4) -> np.ndarray:
        """Thrust effectiveness (4,) after one tick, relative to the best motor (``norm``;
        ``value``: the filtered estimate against the nominal model).

        Parameters
        ----------
        y13 : (13,) measured state (quaternion body->world xyzw at 6:10).
        d_hat6 : (6,) observer estimate (world m/s^2, Euler rad/s^2).
        u4 : (4,) rotor speeds (rad/s) of the observer's nominal model.
        """
        y = np.asarray(y13, dtype=float)
        phi, th, _ = euler_xyzw(y[6], y[7], y[8], y[9])
        effectiveness_step(self.record, y, np.asarray(d_hat6, dtype=float),
                           np.asarray(u4, dtype=float), phi, th)
        return self.norm.copy()


class LossIsolator(_NominalVehicle):
    """Complete-loss decision from the one-step residual (see module docstring).

    Parameters as :class:`_NominalVehicle` (``params``, ``dt`` s, ``cfg``).
    ``state`` is its record (:class:`IsoState`), stepped by :func:`isolation_step`;
    :meth:`decide` turns the hypothesis it returns into a decision.
    """

    def __init__(self, params, dt: float, cfg: IsolationParams | None = None) -> None:
        super().__init__(params, dt, cfg)
        self.n_persist = max(1, int(round(self.cfg.persistence_s / self.dt)))
        self.B = allocation_matrix(params)
        wgt = 1.0 / np.array([self.cfg.sigma_thrust, self.cfg.sigma_torque,
                              self.cfg.sigma_torque, self.cfg.sigma_torque]) ** 2
        # single-rotor weighted least squares: dF_i = G[i] @ w_rho
        # hypotheses: the four rotors, then the opposing pairs (equal deficits)
        self.hyp = [(0,), (1,), (2,), (3,), (0, 2), (1, 3)]
        cols = np.column_stack([self.B[:, list(h)].sum(axis=1) for h in self.hyp])
        G = np.ascontiguousarray((cols * wgt[:, None]).T / (wgt @ (cols * cols))[:, None])
        hyp_idx = np.array([list(h) + [-1] * (2 - len(h)) for h in self.hyp], dtype=np.int64)
        self.n_pair = max(1, int(round(self.cfg.pair_persistence_s / self.dt)))
        H = len(self.hyp)
        self.record = IsoState(
            np.array([self.dt, self.mass, self.k_f, self.f_floor, self.cfg.threshold,
                      self.cfg.window_s, math.nan, self.cfg.measured_fraction,
                      self.cfg.mu_floor, self.cfg.lag_fraction, self.cfg.onset,
                      self.cfg.onset_healthy,
                      1.0 - math.exp(-self.dt / self.cfg.onset_window_s),
                      self.cfg.onset_floor, self.cfg.onset_early, self.cfg.onset_quiet]),
            np.array([self.n_persist, self.n_pair,
                      max(2, int(round(self.cfg.onset_fall_s / self.dt)))], dtype=np.int64),
            self.inertia, G, hyp_idx,
            np.zeros(6), np.zeros(1, dtype=np.int64), np.ones(H), np.ones(4),
            np.zeros(H, dtype=np.int64), np.ones(H, dtype=np.int64), np.ones(H), np.zeros(4),
            np.ascontiguousarray(G @ self.B), self._fast_lag(params), np.zeros(4),
            np.zeros(H), np.array([np.ones(4), np.zeros(4), np.zeros(4)]), np.zeros((3, 6)),
            np.zeros(5))
        self.G, self.hyp_idx, self.count, self.GB = G, hyp_idx, self.record.count, self.record.GB
        self.x2_prev, self.flag = self.record.x2_prev, self.record.flag
        self.fits, self.fit = self.record.fits, self.record.fit
        self.isolated: list = []
        self.decisions: list = []

    def _fast_lag(self, params) -> np.ndarray:
        """``[decay, avg, omega_min, omega_max]`` of the fastest motor lag (``lag_fast`` x
        the nominal ``tau_m``; none when 0; ``decay = -1``: the test off, ``lag_fast >= 1``)."""
        tau = self.cfg.lag_fast * float(params.motor_time_constant)
        decay, avg = 0.0, 0.0
        if self.cfg.lag_fast >= 1.0:
            decay = -1.0
        elif tau > 0.0:
            r = self.dt / tau
            decay = math.exp(-r)
            avg = (1.0 - decay) / r
        return np.array([decay, avg, float(params.omega_min), float(params.omega_max)])

    def consistent(self, hyp, free, lam4, margin: float = 0.0) -> bool:
        """Whether a decision for the motors ``hyp`` (0..3) agrees with the d_hat
        effectiveness ``lam4``: no other free motor has an estimate lower than the
        lowest of ``hyp`` by more than ``margin`` (thrust fraction). True when the
        estimate is not sound: ``lam4`` None or not finite, or a motor already
        isolated (the vehicle then spins in the reduced-attitude mode, whose yaw drag
        and gyroscopic torques the nominal model lacks and ``lam4`` absorbs: a second
        rotor of an adjacent pair would wait for ticks, motor_loss_adjacent)."""
        lam = None if self.isolated else decisions.sound_effectiveness(lam4)
        if lam is None:
            return True
        others = {i for j in free for i in self.hyp[j]} - set(hyp)
        return decisions.d_hat_agrees(lam, hyp, others, margin)

    def partial(self, j: int, lam4) -> bool:
        """Whether hypothesis ``j`` is a partial loss (graded response): the d_hat
        effectiveness ``lam4`` of its motors has settled on the fit (within
        ``settled``) at or above ``complete_loss``. A complete loss is decided before d_hat
        has followed it (d_hat's slew bound: 0.93 at 20 ms for a lost rotor) or once it
        reads below the threshold. False without a sound estimate (as :meth:`consistent`)."""
        lam = None if self.isolated else decisions.sound_effectiveness(lam4)
        return lam is not None and decisions.d_hat_partial(
            lam, self.hyp[j], self.fits[j], self.cfg.complete_loss, self.cfg.settled)

    def update(self, t: float, y13, x2, a_nom, u4, lam4=None, paired: bool = True,
               cmd4=None) -> dict | None:
        """One tick; return a new decision dict, else ``None``.

        Parameters
        ----------
        t : float
            Sim time (s).
        y13 : (13,) measured state.
        x2 : (6,) measured channel rates ``[v (world m/s), eta' (rad/s)]``.
        a_nom : (6,) nominal accelerations over the last step (world m/s^2, Euler rad/s^2).
        u4 : (4,) rotor speeds of the nominal model (rad/s).
        lam4 : (4,), optional
            Filtered d_hat effectiveness, reported in the decision; the first
            decision waits while another motor has a lower estimate than the
            hypothesis' motors (``consistent``).
        paired : bool
            False when this tick is not exactly one control period after the
            previous one, or the command over the interval is not known (realtime:
            a missed tick, a stale or a newer command). The residual pair is then
            reset (``x2`` starts a new pair) and the persistence counts restart:
            such a "one-step" residual spans several periods or pairs a command
            with a measurement it did not produce. Always True offline and in
            lockstep.
        cmd4 : (4,), optional
            The rotor speed command applied over the step (rad/s; the lag test,
            :func:`lag_allowance`); default ``u4`` (no allowance).
        """
        u4, y = np.asarray(u4, dtype=float), np.asarray(y13, dtype=float)
        phi, th, _ = euler_xyzw(y[6], y[7], y[8], y[9])
        j = isolation_step(self.record, float(t), y, np.asarray(x2, dtype=float),
                           np.asarray(a_nom, dtype=float), u4,
                           u4 if cmd4 is None else np.asarray(cmd4, dtype=float), bool(paired),
                           phi, th)
        return self.decide(j, t, lam4)

    def steady(self, j: int, lam4) -> bool:
        """The quiet test of a first single-rotor decision ``j`` (:func:`quiet_before`):
        True when its fit fell from steady fits, or when the d_hat effectiveness ``lam4``
        of its motor has confirmed the loss (at most ``complete_loss``: the longer window,
        d_hat's slew bound, about 20 ms more); True for a pair and after a decision (the
        spinning vehicle's fits are not steady)."""
        if j >= 4 or self.isolated or quiet_before(j, self.record.quiet, self.cfg.onset_quiet):
            return True
        lam = decisions.sound_effectiveness(lam4)
        return lam is not None and lam[j] <= self.cfg.complete_loss

    def _in_band(self, j: int) -> bool:
        """Whether single rotor ``j`` is at the onset rule's band (:func:`onset_band_step`)."""
        c, r = self.cfg, self.record
        return (c.onset > 0.0 and c.onset_early > c.onset_floor and j == onset_band_step(
            r.fits, r.free, r.onset[1], r.onset[2], c.onset_healthy, c.onset_floor,
            c.onset_early))

    def decide(self, j: int, t: float, lam4=None) -> dict | None:
        """The decision dict for hypothesis ``j`` of :func:`isolation_step` at ``t`` (s),
        or None (``j < 0``, or not ``consistent`` with ``lam4``)."""
        if j < 0:
            return None
        free = [h for h in range(len(self.hyp)) if self.record.free[h]]
        margin = (0.0 if j >= 4 else self.cfg.consistent_margin
                  if self.record.count[j] >= self.n_persist
                  else self.cfg.onset_margin if self._in_band(j) else 0.0)
        if (not self.consistent(self.hyp[j], free, lam4, margin) or self.partial(j, lam4)
                or not self.steady(j, lam4)):
            return None
        fit = self.fits
        motors = [i + 1 for i in self.hyp[j]]
        self.isolated.extend(motors)
        for h, mot in enumerate(self.hyp):
            if any(i + 1 in self.isolated for i in mot):
                self.record.free[h] = 0
        lam = [float(lam4[i - 1]) if lam4 is not None else float(fit[j]) for i in motors]
        lam_i = min(lam)
        dec = {'motor': motors[0], 'effectiveness': lam_i,
               'efficiency': math.sqrt(max(0.0, lam_i)), 'fit': float(fit[j]),
               'fit_measured': float(self.record.fitm[j]),
               'lag_allowance': float(self.record.allow[j]),
               't_detect': float(t), 'motors': list(self.isolated)}
        if not self.decisions:
            self.record.c[6] = float(t)
        self.decisions.append(dec)
        return dict(dec)
