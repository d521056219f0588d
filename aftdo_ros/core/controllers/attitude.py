"""Attitude loop: desired attitude -> Euler-acceleration law -> torque -> rotor speeds.

- Command filter: the desired Euler angles (from ``q_d``) go through a
  critically damped second-order filter ``x'' = w_f^2 (eta_d - x) - 2 w_f x'``
  (sub-stepped at <= 1 ms), whose ``x, x', x''`` are the reference and its
  derivatives: no finite differences of noisy data (docs/controllers.md#attitude-loop).
  Yaw is unwrapped against the filter state.
- Channel law (``laws.py``) on ``e = wrap(eta - x)``, ``e' = eta' - x'`` gives
  ``eta''_cmd``; the measured ``eta`` comes from the quaternion and
  ``eta' = W^-1 w``.
- AFTDO-FTC prefilter (``aftdo`` family only, gains ``pf_p``, ``pf_v`` in 1/s and
  ``pf_b`` in 1/s^2 per Euler channel; ``pf_p = 0`` or ``pf_v = 0`` turns it off):
  the law runs on a model-based estimate of ``eta``, ``eta'`` instead of the raw
  measurement, one step per control tick ``Tc``, with a rate-bias estimate ``b``::

      a        = eta''_cmd(k-1) + d_hat          (eta'' = u + d: the law's model)
      eta_hat += Tc eta'_hat + Tc^2 a / 2;  eta'_hat += Tc a
      r        = wrap(eta_meas - eta_hat)
      eta_hat += pf_p Tc r;  eta'_hat += pf_v Tc (eta'_meas - b - eta'_hat);  b -= pf_b Tc r

  Why: under the benchmark noise the measured attitude (2 mrad) through the
  attitude gains (~270 rad/s^2 per rad) made Euler-acceleration command noise of
  ~0.5 rad/s^2, which the LOE and the model mismatch turn into a high-frequency
  part of the true lumped disturbance that no observer of this bandwidth follows
  (docs/controllers.md#tuning-and-presets). ``b`` removes the steady angle offset a
  rate-gyro bias would leave (``b / pf_p``) and is only the prefilter's own state.
- Torque: ``tau = w x I w + I (W eta''_cmd + W' eta')``, the exact inverse of
  ``eta'' = W^-1 (w' - W' eta')``. (An earlier form of the design, ``I W [eta''_cmd - W'
  eta']``, drops a ``W`` factor on the second term; this is the
  consistent form, and the one the observers' nominal model inverts.)
- Allocation: ``F = clip(B^-1 [f_T; tau], F_min, F_max)`` with P's matrix
  (``plant.rotors.Allocator``), speeds ``sqrt(F / k_f)``. The allocator does
  not use ``d_hat`` or an effectiveness estimate: fault compensation comes
  only through ``d_hat`` in the laws (documented choice).
"""
import math
from typing import NamedTuple

import numpy as np
from numba import njit

from aftdo_ros.core.rotation import euler_rates, quat_to_euler3, wrap
from aftdo_ros.core.plant.rotors import Allocator
from .laws import FAM_CODE, channel_law, gain_array


@njit(cache=True)
def prefilter_step(dt, eta_m, etad_m, dhat, pf_p, pf_v, pf_b, p):
    """One step of the AFTDO-FTC attitude prefilter of one Euler channel, in place on
    ``p`` (5,) ``[eta_hat (rad), eta'_hat (rad/s), initialised, u_prev (rad/s^2),
    b (rad/s)]``, from the measured ``eta_m``, ``eta'_m`` and the estimate ``dhat``
    (rad/s^2); ``u_prev`` is the law's last Euler-acceleration command (the caller
    writes it after the law). The first call starts from the measurement."""
    if p[2] == 0.0:
        p[0] = eta_m
        p[1] = etad_m
        p[2] = 1.0
        p[4] = 0.0
        return
    # predict with the last commanded Euler acceleration plus d_hat (eta'' = u + d)
    acc = p[3] + dhat
    p[0] += dt * p[1] + 0.5 * dt * dt * acc
    p[1] += dt * acc
    # correct toward the measurement; the angle innovation also drives the rate bias
    r = wrap(eta_m - p[0])
    p[0] = wrap(p[0] + min(pf_p * dt, 1.0) * r)
    p[1] += min(pf_v * dt, 1.0) * (etad_m - p[4] - p[1])
    p[4] -= pf_b * dt * r


@njit(cache=True, inline='always')
def attitude_kernel(fam, dt, y, qd, thrust, dhat, gains, eta_state, integ, filt, pre, w_f,
                    inertia, Binv, f_min, f_max, k_f, out):
    """One attitude step; ``filt`` (3, 2) command-filter state; ``pre`` (3, 5) the
    AFTDO-FTC prefilter state ``[eta_hat, eta'_hat, initialised, u_prev, b]`` per Euler
    channel (``pre[:, 4]`` the rate-bias estimate, rad/s); ``out`` (4,) rotor speeds."""
    eta = np.empty(3)
    quat_to_euler3(y[6:10], eta)
    w = y[10:13]
    etad = np.empty(3)
    euler_rates(eta, w, etad)
    # the law's Euler angles and rates: measured, or (AFTDO-FTC, pf_p, pf_v > 0) the
    # prefilter's model-based estimate (eta'' = u + d_hat, corrected toward the
    # measurement, with a rate-bias estimate pre[i, 4])
    eta_l = np.empty(3)
    etad_l = np.empty(3)
    for i in range(3):
        eta_l[i] = eta[i]
        etad_l[i] = etad[i]
        lp = gains[i, 17]
        lv = gains[i, 18]
        if fam == 0 and lp > 0.0 and lv > 0.0:
            prefilter_step(dt, eta[i], etad[i], dhat[i], lp, lv, gains[i, 19], pre[i])
            eta_l[i] = pre[i, 0]
            etad_l[i] = pre[i, 1]
    tgt = np.empty(3)
    quat_to_euler3(qd, tgt)
    nsub = int(math.ceil(dt / 0.001 - 1e-9))
    if nsub < 1:
        nsub = 1
    h = dt / nsub
    rdd = np.empty(3)
    for i in range(3):
        t_i = filt[i, 0] + wrap(tgt[i] - filt[i, 0])
        for _ in range(nsub):
            xdd = w_f * w_f * (t_i - filt[i, 0]) - 2.0 * w_f * filt[i, 1]
            filt[i, 1] += h * xdd
            filt[i, 0] += h * filt[i, 1]
        rdd[i] = w_f * w_f * (t_i - filt[i, 0]) - 2.0 * w_f * filt[i, 1]
    e = np.empty(3)
    ed = np.empty(3)
    for i in range(3):
        e[i] = wrap(eta_l[i] - filt[i, 0])
        ed[i] = etad_l[i] - filt[i, 1]
    u = np.empty(3)
    channel_law(fam, dt, e, ed, rdd, dhat, gains, eta_state, integ, u)
    for i in range(3):
        pre[i, 3] = u[i]
    cf, sf = math.cos(eta[0]), math.sin(eta[0])
    ct, st = math.cos(eta[1]), math.sin(eta[1])
    fd, td = etad[0], etad[1]
    # W eta''_cmd
    a0 = u[0] - st * u[2]
    a1 = cf * u[1] + sf * ct * u[2]
    a2 = -sf * u[1] + cf * ct * u[2]
    # W' eta'
    a0 += -ct * td * etad[2]
    a1 += -sf * fd * etad[1] + (cf * ct * fd - sf * st * td) * etad[2]
    a2 += -cf * fd * etad[1] + (-sf * ct * fd - cf * st * td) * etad[2]
    Ix, Iy, Iz = inertia[0], inertia[1], inertia[2]
    # w x I w
    g0 = w[1] * Iz * w[2] - w[2] * Iy * w[1]
    g1 = w[2] * Ix * w[0] - w[0] * Iz * w[2]
    g2 = w[0] * Iy * w[1] - w[1] * Ix * w[0]
    wr0, wr1, wr2, wr3 = thrust, g0 + Ix * a0, g1 + Iy * a1, g2 + Iz * a2
    for j in range(4):
        F = Binv[j, 0] * wr0 + Binv[j, 1] * wr1 + Binv[j, 2] * wr2 + Binv[j, 3] * wr3
        if F < f_min:
            F = f_min
        elif F > f_max:
            F = f_max
        out[j] = math.sqrt(F / k_f)


class AttitudeState(NamedTuple):
    """The attitude controller's record: ``fam`` (1,) int family code; ``c`` (4,)
    ``[w_f (rad/s), f_min (N), f_max (N), k_f (N s^2)]``; ``init`` (1,) int (1 once the
    command filter started); ``gains`` (3, G); ``eta_state``, ``integ`` (3,) law state;
    ``filt`` (3, 2) command filter; ``pre`` (3, 5) prefilter; ``inertia`` (3,) kg m^2;
    ``Binv`` (4, 4); ``out`` (4,) rotor speeds (rad/s)."""

    fam: np.ndarray
    c: np.ndarray
    init: np.ndarray
    gains: np.ndarray
    eta_state: np.ndarray
    integ: np.ndarray
    filt: np.ndarray
    pre: np.ndarray
    inertia: np.ndarray
    Binv: np.ndarray
    out: np.ndarray


@njit(cache=True, inline='always')
def attitude_step(s, dt, y, qd, thrust, dhat):
    """One attitude step on the record ``s`` (rotor speeds into ``s.out``). The first
    step after a reset starts the command filter at the Euler angles of ``qd`` at rest;
    ``dhat`` (3,) Euler rad/s^2."""
    if s.init[0] == 0:
        tgt = np.empty(3)
        quat_to_euler3(qd, tgt)
        filt = s.filt
        for i in range(3):
            filt[i, 0] = tgt[i]
            filt[i, 1] = 0.0
        s.init[0] = 1
    attitude_kernel(s.fam[0], dt, y, qd, thrust, dhat, s.gains, s.eta_state, s.integ, s.filt,
                    s.pre, s.c[0], s.inertia, s.Binv, s.c[1], s.c[2], s.c[3], s.out)


class AttitudeController:
    """Attitude controller + allocation of one family.

    Parameters
    ----------
    family : str
        ``aftdo``, ``smc``, ``smc_robust``, ``adrc`` or ``pid``.
    params : VehicleParams
    gains : dict, optional
        Overrides of ``laws.DEFAULT_GAINS['attitude']``.
    filter_bandwidth : float
        Command-filter natural frequency ``w_f`` (rad/s).
    """

    def __init__(self, family: str, params, gains: dict | None = None,
                 filter_bandwidth: float = 40.0) -> None:
        self.family = family
        self.fam = FAM_CODE.get(family, -1)
        self.gains = gain_array('attitude', family, gains, where='gains.attitude',
                                preset=getattr(params, 'name', None))
        alloc = Allocator(params)
        self.Binv = np.ascontiguousarray(alloc.B_inv, dtype=float)
        self.f_min, self.f_max = float(alloc.f_min), float(alloc.f_max)
        self.k_f = float(params.k_f)
        self.inertia = np.asarray(params.inertia, dtype=float)
        self.w_f = float(filter_bandwidth)
        self.eta_state = np.empty(3)
        self.integ = np.zeros(3)
        self.filt = np.zeros((3, 2))
        self.pre = np.zeros((3, 5))
        self.out = np.zeros(4)
        self._zero = np.zeros(3)
        self.record = AttitudeState(
            np.array([self.fam], dtype=np.int64),
            np.array([self.w_f, self.f_min, self.f_max, self.k_f]),
            np.zeros(1, dtype=np.int64), self.gains, self.eta_state, self.integ, self.filt,
            self.pre, self.inertia, self.Binv, self.out)
        self.reset()

    def reset(self) -> None:
        """Reset gains, integrator, command filter and prefilter (re-initialised on next
        update)."""
        self.eta_state[:] = self.gains[:, 8]
        self.integ[:] = 0.0
        self.pre[:] = 0.0
        self.record.init[0] = 0

    def update(self, dt: float, y: np.ndarray, d_hat: np.ndarray | None,
               q_d: np.ndarray, thrust: float) -> np.ndarray:
        """One step: rotor speed commands (4,) rad/s.

        ``d_hat``: (6,) (Euler-acceleration entries 3..5 used, rad/s^2) or (3,) or None.
        """
        if d_hat is None:
            dh = self._zero
        else:
            d_hat = np.asarray(d_hat, float)
            dh = d_hat[3:6] if d_hat.shape[0] == 6 else d_hat
        attitude_step(self.record, float(dt), y, np.asarray(q_d, float), float(thrust),
                      np.ascontiguousarray(dh))
        return self.out.copy()
