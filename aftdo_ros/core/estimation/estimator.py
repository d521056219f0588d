"""The shared state estimator: three axis Kalman filters and the attitude MEKF.

The role an autopilot's EKF plays (docs/estimation.md): one estimate of the
state for every controller family. In: the raw measurement ``y`` (13,)
``[p (m, world), v (m/s, world), q (xyzw), w (rad/s, body)]`` at the control
rate and the commanded rotor speeds ``u`` (4,) rad/s applied over the period
that ends at ``y``. Out: filtered position, velocity, attitude, body rates,
the gyro bias, the acceleration bias and an (18, 18) covariance.

Per period ``T``:

1. Nominal motor model (``observers.model.motor_lag_step``, the nominal
   ``tau_m``): the step-mean rotor speeds ``u_eff`` of the clipped command.
2. Nominal thrust acceleration with the attitude estimate at the start of the
   period: ``a = R(q) e3 k_f sum(u_eff^2) / m - g e3`` (world, m/s^2; the
   nominal ``k_f``, ``m``, ``g``).
3. Per world axis: :func:`~aftdo_ros.core.estimation.translation.kf_axis_step`
   on ``[p, v, b_a]`` with ``a``.
4. Attitude: :func:`~aftdo_ros.core.estimation.mekf.mekf_step` with the
   gyro samples of the two ends of the period and the measured attitude.
5. Body rates: ``w_hat = w_meas - b_g`` (the gyro at the tick, bias removed).

Stale gyro (docs/estimation.md#stale-gyro): a live gyro carries noise, so when
the gyro noise sigma is > 0, ``stale_gyro_samples`` (N) consecutive
bit-identical samples of one axis mark that axis stale until its sample
changes. A rate tracker runs on the measured attitude every period: per body
axis a steady-state observer of ``[angle, rate, unmodelled angular
acceleration]`` driven by the nominal torque of ``u_eff`` (``J_nom^-1 tau``)
and corrected by the body-frame attitude increments
``2 vec(q_m,prev* (x) q_m)``, its three poles at ``exp(-w_n T)``,
``w_n = stale_rate_bandwidth``. While an axis is stale its ``w_hat`` is the tracker's rate, the
MEKF propagates that axis with it (the gyro sample replaced by
``w_trk + b_g``) and its gyro bias is held.

State record: :class:`EstimatorState`, one named tuple of arrays; the
compiled :func:`estimator_step` advances it. A call at a time not after the
last tick returns the last output (the stage rule of core.pipeline).
"""
import math
from typing import NamedTuple, Optional

import numpy as np
from numba import njit

from aftdo_ros.core.estimation.mekf import mekf_step, quat_mul
from aftdo_ros.core.estimation.translation import axis_model, kf_axis_step
from aftdo_ros.core.observers.model import motor_lag_step
from aftdo_ros.core.plant._kernel import P_IX, P_IY, P_IZ, P_KF, P_KM, P_RX, P_RY, P_S
from aftdo_ros.core.plant.quadrotor import pack_params

__all__ = ['EstimatorState', 'estimator_step', 'StateEstimator', 'DEFAULTS', 'OUTPUT_SIZE',
           'COV_INDEX']

#: Tuning of the filter (docs/estimation.md): measurement sigmas of the noise spec
#: (``core.faults.noise.DEFAULT_SIGMA``), process sigmas from the model mismatch.
DEFAULTS = {
    'sigma_position': 0.005,        # m
    'sigma_velocity': 0.010,        # m/s
    'sigma_attitude': 0.002,        # rad
    'sigma_body_rate': 0.003,       # rad/s
    'sigma_accel': 0.5,             # m/s^2 per period (scalar or x y z)
    'sigma_accel_bias': 0.003,      # m/s^2 / sqrt(s)
    'sigma_accel_bias0': 2.0,       # m/s^2, initial
    'sigma_attitude_model': 1e-5,   # rad per period
    'sigma_gyro_bias': 2e-3,        # rad/s / sqrt(s)
    'sigma_gyro_bias0': 0.02,       # rad/s, initial
    'stale_gyro_samples': 3,        # identical samples that mark a gyro axis stale (0: off)
    'stale_rate_bandwidth': 40.0,   # rad/s, natural frequency of the attitude rate tracker
}

#: Layout of the output vector (19,): p (3), v (3), q xyzw (4), w (3), b_g (3), b_a (3).
OUTPUT_SIZE = 19
#: Slices of the (18, 18) covariance: p, v, b_a (world), dtheta (body), w, b_g (body).
COV_INDEX = {'position': slice(0, 3), 'velocity': slice(3, 6), 'accel_bias': slice(6, 9),
             'attitude': slice(9, 12), 'body_rate': slice(12, 15),
             'gyro_bias': slice(15, 18)}


class EstimatorState(NamedTuple):
    """The estimator's numeric state (every field an array, updated in place).

    ``clock`` (2,) ``[t_last (s), started (0/1)]``; ``s`` (3, 3) ``[p, v, b_a]``
    per world axis (rows x, y, z); ``Ps`` (3, 3, 3) their covariances; ``q`` (4,)
    attitude xyzw; ``bg`` (3,) gyro bias rad/s; ``Pa`` (6, 6) covariance of
    ``[dtheta, db_g]``; ``w_prev`` (3,) the last gyro sample; ``omega_m`` (4,),
    ``u_eff`` (4,) the nominal motor model; ``out`` (19,) the last output;
    ``nis`` (2,) the last innovation norms (translation summed over axes,
    attitude); ``F`` (3, 3), ``B`` (3,), ``Q`` (3, 3, 3) the axis models;
    ``par`` (17,) the scalar constants (see :class:`StateEstimator`); ``P0`` (5,)
    the initial variances ``[p, v, b_a, dtheta, b_g]`` of a (re)start;
    ``g_cnt`` (3,) per gyro axis the count of samples equal to the one before;
    ``g_raw`` (3,) the last raw gyro sample (rad/s); ``trk`` (3, 3) the attitude
    rate tracker ``[residual (rad), rate (rad/s), unmodelled acceleration
    (rad/s^2)]`` per body axis; ``qm_prev`` (4,) the last measured attitude (xyzw);
    ``Pn`` the packed nominal vehicle (``plant.quadrotor.pack_params``).
    """

    clock: np.ndarray
    s: np.ndarray
    Ps: np.ndarray
    q: np.ndarray
    bg: np.ndarray
    Pa: np.ndarray
    w_prev: np.ndarray
    omega_m: np.ndarray
    u_eff: np.ndarray
    out: np.ndarray
    nis: np.ndarray
    F: np.ndarray
    B: np.ndarray
    Q: np.ndarray
    par: np.ndarray
    P0: np.ndarray
    g_cnt: np.ndarray
    g_raw: np.ndarray
    trk: np.ndarray
    qm_prev: np.ndarray
    Pn: np.ndarray


# indices of EstimatorState.par
(_T, _KF, _M, _G, _DECAY, _AVG, _WLO, _WHI, _USE, _RP, _RV, _RQ, _QTH, _QBG, _NST, _TA,
 _TB, _TC) = range(18)


@njit(cache=True)
def _write_out(st, y):
    o = st.out
    for i in range(3):
        o[i] = st.s[i, 0]
        o[3 + i] = st.s[i, 1]
        if st.par[_NST] > 0.0 and st.g_cnt[i] >= st.par[_NST]:
            o[10 + i] = st.trk[1, i]
        else:
            o[10 + i] = y[10 + i] - st.bg[i]
        o[13 + i] = st.bg[i]
        o[16 + i] = st.s[i, 2]
    for i in range(4):
        o[6 + i] = st.q[i]


@njit(cache=True)
def _start(st, y):
    P0 = st.P0
    for i in range(3):
        st.s[i, 0] = y[i]
        st.s[i, 1] = y[3 + i]
        st.s[i, 2] = 0.0
        st.Ps[i, :, :] = 0.0
        st.Ps[i, 0, 0] = P0[0]
        st.Ps[i, 1, 1] = P0[1]
        st.Ps[i, 2, 2] = P0[2]
        st.bg[i] = 0.0
        st.w_prev[i] = y[10 + i]
        st.g_cnt[i] = 0.0
        st.g_raw[i] = y[10 + i]
        st.trk[0, i] = 0.0
        st.trk[1, i] = y[10 + i]
        st.trk[2, i] = 0.0
    n = math.sqrt(y[6] ** 2 + y[7] ** 2 + y[8] ** 2 + y[9] ** 2)
    for i in range(4):
        st.q[i] = y[6 + i] / n
        st.qm_prev[i] = st.q[i]
    st.Pa[:, :] = 0.0
    for i in range(3):
        st.Pa[i, i] = P0[3]
        st.Pa[3 + i, 3 + i] = P0[4]


@njit(cache=True)
def _gyro_watch(st, y):
    """Count repeated gyro samples per axis and advance the attitude rate tracker.

    ``g_cnt[i]`` <- ``g_cnt[i] + 1`` when ``y[10 + i]`` equals the last raw sample
    bit for bit, else 0 (always 0 with the detector off). Tracker per body axis,
    from the measured attitude increment ``d = 2 vec(q_m,prev* (x) q_m)`` (rad) and
    the nominal angular acceleration ``al = tau(u_eff) / J_nom`` (rad/s^2):
    ``e = m + d - T w - T^2 / 2 (al + c)``, ``m <- (1 - l1) e``,
    ``w <- w + T (al + c) + l2 e``, ``c <- c + l3 e`` with ``m`` the measured minus
    the tracked angle after the update and ``c`` the unmodelled acceleration.
    """
    par = st.par
    on = par[_NST] > 0.0
    for i in range(3):
        if on and y[10 + i] == st.g_raw[i]:
            st.g_cnt[i] += 1.0
        else:
            st.g_cnt[i] = 0.0
        st.g_raw[i] = y[10 + i]
    qc = np.empty(4)
    qc[0], qc[1], qc[2], qc[3] = -st.qm_prev[0], -st.qm_prev[1], -st.qm_prev[2], st.qm_prev[3]
    qm = y[6:10].copy()
    r = np.empty(4)
    quat_mul(qc, qm, r)
    sgn = 2.0 if r[3] >= 0.0 else -2.0
    T = par[_T]
    Pn = st.Pn
    al = np.zeros(3)
    for j in range(4):
        f = Pn[P_KF] * st.u_eff[j] * st.u_eff[j]
        al[0] += Pn[P_RY + j] * f
        al[1] -= Pn[P_RX + j] * f
        al[2] -= Pn[P_S + j] * Pn[P_KM] * st.u_eff[j] * st.u_eff[j]
    al[0] /= Pn[P_IX]
    al[1] /= Pn[P_IY]
    al[2] /= Pn[P_IZ]
    trk = st.trk
    for i in range(3):
        acc = al[i] + trk[2, i]
        e = trk[0, i] + sgn * r[i] - T * trk[1, i] - 0.5 * T * T * acc
        trk[0, i] = (1.0 - par[_TA]) * e
        trk[1, i] += T * acc + par[_TB] * e
        trk[2, i] += par[_TC] * e
    for i in range(4):
        st.qm_prev[i] = qm[i]


@njit(cache=True)
def estimator_step(st, y, u, t):
    """Advance the estimator record ``st`` to the tick at ``t`` (s); returns ``st.out``.

    ``y`` (13,) the raw measurement at ``t``, ``u`` (4,) the rotor speed commands
    (rad/s) applied over the period ending at ``t``. The first call starts the
    filter from ``y`` (zero biases, covariance ``st.P0``). A call at
    ``t <= t_last`` changes nothing.
    """
    if st.clock[1] != 0.0 and t <= st.clock[0]:
        return st.out
    par = st.par
    if st.clock[1] == 0.0:
        _start(st, y)
        st.nis[0] = 0.0
        st.nis[1] = 0.0
    else:
        motor_lag_step(u, st.omega_m, par[_USE] != 0.0, par[_DECAY], par[_AVG], par[_WLO],
                       par[_WHI], st.u_eff)
        f = 0.0
        for i in range(4):
            f += st.u_eff[i] * st.u_eff[i]
        f *= par[_KF] / par[_M]
        qx, qy, qz, qw = st.q[0], st.q[1], st.q[2], st.q[3]
        acc = np.empty(3)
        acc[0] = 2.0 * (qx * qz + qy * qw) * f
        acc[1] = 2.0 * (qy * qz - qx * qw) * f
        acc[2] = (1.0 - 2.0 * (qx * qx + qy * qy)) * f - par[_G]
        nt = 0.0
        for i in range(3):
            nt += kf_axis_step(st.s[i], st.Ps[i], acc[i], y[i], y[3 + i], st.F, st.B,
                               st.Q[i], par[_RP], par[_RV])
        st.nis[0] = nt
        _gyro_watch(st, y)
        w1 = y[10:13].copy()
        bg0 = st.bg.copy()
        stale = False
        for i in range(3):
            if par[_NST] > 0.0 and st.g_cnt[i] >= par[_NST]:
                w1[i] = st.trk[1, i] + bg0[i]
                stale = True
        st.nis[1] = mekf_step(st.q, st.bg, st.Pa, st.w_prev, w1, y[6:10].copy(),
                              par[_T], par[_QTH], par[_QBG], par[_RQ])
        if stale:
            for i in range(3):
                if st.g_cnt[i] >= par[_NST]:
                    st.bg[i] = bg0[i]
        for i in range(3):
            st.w_prev[i] = w1[i]
    st.clock[0] = t
    st.clock[1] = 1.0
    _write_out(st, y)
    return st.out


def _tracker_gains(wn: float, T: float) -> tuple:
    """Gains ``(l1, l2, l3)`` of the rate tracker of :func:`_gyro_watch`: the state
    ``[angle, rate, acceleration]`` with ``A = [[1, T, T^2/2], [0, 1, T], [0, 0, 1]]``
    measured after the prediction (``C A``, ``C = [1, 0, 0]``); Ackermann's formula
    puts the three poles of ``A - L C A`` at ``exp(-wn T)`` (``wn`` rad/s, ``T`` s)."""
    if wn <= 0.0:
        raise ValueError('estimator: stale_rate_bandwidth must be > 0')
    A = np.array([[1.0, T, 0.5 * T * T], [0.0, 1.0, T], [0.0, 0.0, 1.0]])
    Cf = np.array([1.0, 0.0, 0.0]) @ A
    Ob = np.array([Cf, Cf @ A, Cf @ A @ A])
    z = math.exp(-wn * T)
    M = A - z * np.eye(3)
    L = M @ M @ M @ np.linalg.solve(Ob, np.array([0.0, 0.0, 1.0]))
    return float(L[0]), float(L[1]), float(L[2])


class StateEstimator:
    """The shared state estimator of one vehicle (pure core, no ROS).

    Parameters
    ----------
    nominal : VehicleParams
        The controllers' nominal parameters (``k_f``, ``mass``, ``gravity``,
        ``motor_time_constant``, ``omega_min``, ``omega_max``, ``hover_speed``).
    dt : float
        Control period, s.
    params : dict, optional
        Overrides of :data:`DEFAULTS` (same keys and units).
    noise : dict, optional
        The scenario's sensor noise ``{position, velocity, attitude, body_rate,
        scale}`` (``core.faults.noise.parse_noise``): when given, the measurement
        sigmas are the scaled spec (a zero sigma keeps the default, the filter
        needs R > 0) unless ``params`` sets them.
    """

    def __init__(self, nominal, dt: float, params: Optional[dict] = None,
                 noise: Optional[dict] = None) -> None:
        p = dict(DEFAULTS)
        user = dict(params or {})
        unknown = set(user) - set(DEFAULTS)
        if unknown:
            raise ValueError(f'estimator: unknown parameter(s) {", ".join(sorted(unknown))}')
        if noise:
            k = float(noise.get('scale', 1.0))
            for g in ('position', 'velocity', 'attitude', 'body_rate'):
                if float(noise.get(g, 0.0)) * k > 0.0:
                    p['sigma_' + g] = float(noise[g]) * k
        p.update(user)
        self.params = p
        self.dt = T = float(dt)
        sa = np.broadcast_to(np.asarray(p['sigma_accel'], dtype=float), (3,))
        models = [axis_model(T, float(sa[i]), float(p['sigma_accel_bias'])) for i in range(3)]
        F, B = models[0][0], models[0][1]
        Q = np.array([m[2] for m in models])
        tau = float(nominal.motor_time_constant)
        use = tau > 0.0
        decay = math.exp(-T / tau) if use else 0.0
        avg = (1.0 - decay) / (T / tau) if use else 0.0
        sg = float(p['sigma_body_rate'])
        # detector on only for a noisy gyro: the scenario's gyro noise when given
        gn = sg
        if noise and 'sigma_body_rate' not in user:
            gn = float(noise.get('body_rate', 0.0)) * float(noise.get('scale', 1.0))
        nst = int(p['stale_gyro_samples'])
        if nst < 0:
            raise ValueError('estimator: stale_gyro_samples must be >= 0')
        # N identical samples = N - 1 repeats
        reps = float(nst - 1) if nst > 1 and gn > 0.0 else 0.0
        if nst == 1 and gn > 0.0:
            raise ValueError('estimator: stale_gyro_samples must be 0 or >= 2')
        ta, tb, tc = _tracker_gains(float(p['stale_rate_bandwidth']), T)
        par = np.array([T, nominal.k_f, nominal.mass, nominal.gravity, decay, avg,
                        nominal.omega_min, nominal.omega_max, 1.0 if use else 0.0,
                        p['sigma_position'] ** 2, p['sigma_velocity'] ** 2,
                        p['sigma_attitude'] ** 2,
                        0.5 * sg * sg * T * T + p['sigma_attitude_model'] ** 2,
                        p['sigma_gyro_bias'] ** 2 * T, reps, ta, tb, tc], dtype=float)
        P0 = np.array([p['sigma_position'] ** 2, p['sigma_velocity'] ** 2,
                       p['sigma_accel_bias0'] ** 2, p['sigma_attitude'] ** 2,
                       p['sigma_gyro_bias0'] ** 2])
        self._omega0 = float(nominal.hover_speed)
        self.state = EstimatorState(
            clock=np.zeros(2), s=np.zeros((3, 3)), Ps=np.zeros((3, 3, 3)),
            q=np.array([0.0, 0.0, 0.0, 1.0]), bg=np.zeros(3), Pa=np.zeros((6, 6)),
            w_prev=np.zeros(3), omega_m=np.full(4, self._omega0),
            u_eff=np.full(4, self._omega0), out=np.zeros(OUTPUT_SIZE), nis=np.zeros(2),
            F=F, B=B, Q=Q, par=par, P0=P0, g_cnt=np.zeros(3), g_raw=np.zeros(3),
            trk=np.zeros((3, 3)), qm_prev=np.array([0.0, 0.0, 0.0, 1.0]),
            Pn=pack_params(nominal))

    def reset(self) -> None:
        """Forget the estimate; the next :meth:`step` starts from its measurement."""
        self.state.clock[:] = 0.0
        self.state.omega_m[:] = self._omega0
        self.state.u_eff[:] = self._omega0

    def step(self, y, u, t: float) -> np.ndarray:
        """Estimate at ``t`` (s) from ``y`` (13,) and the command ``u`` (4,) rad/s applied
        over the period ending at ``t``; returns a copy of the output (19,)
        ``[p, v, q (xyzw), w, b_g, b_a]``."""
        out = estimator_step(self.state, np.asarray(y, dtype=float),
                             np.asarray(u, dtype=float), float(t))
        return out.copy()

    @property
    def started(self) -> bool:
        """True once a measurement has been taken."""
        return bool(self.state.clock[1])

    @property
    def position(self) -> np.ndarray:
        """Filtered position (3,), m, world."""
        return self.state.out[0:3].copy()

    @property
    def velocity(self) -> np.ndarray:
        """Filtered velocity (3,), m/s, world."""
        return self.state.out[3:6].copy()

    @property
    def attitude(self) -> np.ndarray:
        """Filtered attitude (4,), xyzw, body to world."""
        return self.state.out[6:10].copy()

    @property
    def body_rates(self) -> np.ndarray:
        """Body rates with the gyro bias removed (3,), rad/s."""
        return self.state.out[10:13].copy()

    @property
    def gyro_bias(self) -> np.ndarray:
        """Gyro bias estimate (3,), rad/s, body."""
        return self.state.out[13:16].copy()

    @property
    def accel_bias(self) -> np.ndarray:
        """Acceleration bias estimate (3,), m/s^2, world."""
        return self.state.out[16:19].copy()

    def measurement(self) -> np.ndarray:
        """The estimate in the measurement layout (13,) ``[p, v, q, w]`` (what a
        controller reads in place of ``y``)."""
        return self.state.out[:13].copy()

    def covariance(self) -> np.ndarray:
        """Covariance (18, 18) of ``[p, v, b_a (world), dtheta, w, b_g (body)]``
        (:data:`COV_INDEX`); translation axes are independent, ``dtheta`` is the
        body-frame attitude error, ``w_hat = w_meas - b_g`` has
        ``cov = sigma_w^2 I + P_bg`` and ``cov(w_hat, b_g) = -P_bg`` (the live-gyro
        figure also on a stale axis, whose rate is noisier: docs/estimation.md)."""
        st = self.state
        C = np.zeros((18, 18))
        for i in range(3):
            idx = [i, 3 + i, 6 + i]
            C[np.ix_(idx, idx)] = st.Ps[i]
        Pa = st.Pa
        a, w, b = slice(9, 12), slice(12, 15), slice(15, 18)
        C[a, a] = Pa[:3, :3]
        C[b, b] = Pa[3:, 3:]
        C[a, b] = Pa[:3, 3:]
        C[b, a] = Pa[3:, :3]
        C[w, w] = Pa[3:, 3:] + self.params['sigma_body_rate'] ** 2 * np.eye(3)
        C[w, b] = -Pa[3:, 3:]
        C[b, w] = -Pa[3:, 3:]
        C[a, w] = -Pa[:3, 3:]
        C[w, a] = -Pa[3:, :3]
        return C

    def odometry_covariance(self) -> tuple:
        """The two 6 x 6 covariances of a ``nav_msgs/Odometry`` of the estimate.

        Returns
        -------
        tuple
            ``(pose, twist)``: ``pose`` of ``[x, y, z (world), rotation about the world
            x, y, z]`` (m^2, rad^2; the body-frame attitude error rotated into the
            world frame, ``R P R'``); ``twist`` of ``[v (body), w (body)]`` as the
            message's twist is expressed in the child (body) frame (m^2/s^2,
            rad^2/s^2; ``v_body = R' v``). Position and attitude come from separate
            filters: their cross terms are zero.
        """
        pose, twist = np.zeros((6, 6)), np.zeros((6, 6))
        st = self.state
        odometry_covariance_into(st.Ps, st.Pa, st.q, self.params['sigma_body_rate'] ** 2,
                                 pose, twist)
        return pose, twist

    @property
    def innovation_norms(self) -> tuple:
        """Last squared innovation norms ``(translation, sum of the 3 axes with 2 dof
        each; attitude, 3 dof)``."""
        return float(self.state.nis[0]), float(self.state.nis[1])


@njit(cache=True)
def odometry_covariance_into(Ps, Pa, q, var_w, pose, twist) -> None:
    """Write the blocks of :meth:`StateEstimator.odometry_covariance` into ``pose`` and
    ``twist`` (6, 6), zero elsewhere (one compiled call: the estimator node runs it
    every tick).

    ``Ps`` (3, 3, 3) per-axis ``[p, v, b_a]`` covariances (world); ``Pa`` (6, 6)
    ``[dtheta, b_g]`` (body); ``q`` (4,) xyzw body -> world; ``var_w`` the body-rate
    measurement variance (rad^2/s^2). ``pose = diag(P_p), R P_dtheta R'``;
    ``twist = R' diag(P_v) R, P_bg + var_w I``.
    """
    x, y, z, w = q[0], q[1], q[2], q[3]
    R = np.empty((3, 3))
    R[0, 0] = 1.0 - 2.0 * (y * y + z * z)
    R[0, 1] = 2.0 * (x * y - z * w)
    R[0, 2] = 2.0 * (x * z + y * w)
    R[1, 0] = 2.0 * (x * y + z * w)
    R[1, 1] = 1.0 - 2.0 * (x * x + z * z)
    R[1, 2] = 2.0 * (y * z - x * w)
    R[2, 0] = 2.0 * (x * z - y * w)
    R[2, 1] = 2.0 * (y * z + x * w)
    R[2, 2] = 1.0 - 2.0 * (x * x + y * y)
    pose[:, :] = 0.0
    twist[:, :] = 0.0
    for i in range(3):
        pose[i, i] = Ps[i, 0, 0]
        twist[3 + i, 3 + i] = var_w
        for j in range(3):
            twist[3 + i, 3 + j] += Pa[3 + i, 3 + j]
            a = 0.0     # (R P_dtheta R')_ij
            b = 0.0     # (R' diag(P_v) R)_ij
            for k in range(3):
                b += R[k, i] * Ps[k, 1, 1] * R[k, j]
                r = 0.0
                for m in range(3):
                    r += Pa[k, m] * R[j, m]
                a += R[i, k] * r
            pose[3 + i, 3 + j] = a
            twist[i, j] = b
