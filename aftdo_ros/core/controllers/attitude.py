"""Attitude loop: desired attitude -> Euler-acceleration law -> torque -> rotor speeds.

- Command filter: the desired Euler angles (from ``q_d``) go through a
  critically damped second-order filter ``x'' = w_f^2 (eta_d - x) - 2 w_f x'``
  (sub-stepped at <= 1 ms), whose ``x, x', x''`` are the reference and its
  derivatives: no finite differences of noisy data (docs/controllers.md#attitude-loop).
  Yaw is unwrapped against the filter state.
- Channel law (``laws.py``) on ``e = wrap(eta - x)``, ``e' = eta' - x'`` gives
  ``eta''_cmd``; the measured ``eta`` comes from the quaternion and
  ``eta' = W^-1 w``.
- No family filters the loop's input further (the shared estimate,
  docs/estimation.md, or the raw measurement with ``--estimator none``), except
  ADRC's law, which feeds back its ESO states: per Euler channel ``z1, z2``
  (``laws.eso_states_step``, state ``pre`` (3, 4) ``[z1, z2, initialised,
  u_prev]``), one step per control tick ``Tc``, predicted with the last
  Euler-acceleration command plus ``z3 = d_hat`` and corrected on the angle and
  the rate with the ESO's pole rule at ``w_o`` (docs/controllers.md#adrc).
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

from aftdo_ros.core.rotation import euler_rates_xyz, euler_xyzw, quat_to_euler3, wrap
from aftdo_ros.core.plant.rotors import Allocator
from .laws import FAM_CODE, channel_law, eso_states_step, gain_array


@njit(cache=True, inline='always')
def attitude_kernel(fam, dt, y, qd, thrust, dhat, gains, eta_state, integ, filt, pre, w_f,
                    inertia, Binv, f_min, f_max, k_f, out, work):
    """One attitude step; ``filt`` (3, 2) command-filter state; ``pre`` (3, 4) ADRC's ESO
    states ``[z1 (rad), z2 (rad/s), initialised, u_prev (rad/s^2)]`` per Euler channel
    (``u_prev`` the law's last output, every family); ``out`` (4,) rotor speeds; ``work``
    (6, 3) scratch."""
    eta = euler_xyzw(y[6], y[7], y[8], y[9])
    w = y[10:13]
    etad = euler_rates_xyz(eta[0], eta[1], w[0], w[1], w[2])
    # the law's Euler angles and rates: the loop's input, or (ADRC) its ESO states
    eta_l, etad_l, rdd, e, ed, u = work[0], work[1], work[2], work[3], work[4], work[5]
    for i in range(3):
        eta_l[i] = eta[i]
        etad_l[i] = etad[i]
        if fam == 2:
            eso_states_step(dt, eta[i], etad[i], pre[i, 3] + dhat[i], gains[i, 17], pre[i],
                            True)
            eta_l[i] = pre[i, 0]
            etad_l[i] = pre[i, 1]
    tgt = euler_xyzw(qd[0], qd[1], qd[2], qd[3])
    nsub = int(math.ceil(dt / 0.001 - 1e-9))
    if nsub < 1:
        nsub = 1
    h = dt / nsub
    for i in range(3):
        t_i = filt[i, 0] + wrap(tgt[i] - filt[i, 0])
        for _ in range(nsub):
            xdd = w_f * w_f * (t_i - filt[i, 0]) - 2.0 * w_f * filt[i, 1]
            filt[i, 1] += h * xdd
            filt[i, 0] += h * filt[i, 1]
        rdd[i] = w_f * w_f * (t_i - filt[i, 0]) - 2.0 * w_f * filt[i, 1]
    for i in range(3):
        e[i] = wrap(eta_l[i] - filt[i, 0])
        ed[i] = etad_l[i] - filt[i, 1]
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
    ``filt`` (3, 2) command filter; ``pre`` (3, 4) ADRC's ESO states; ``inertia`` (3,) kg m^2;
    ``Binv`` (4, 4); ``out`` (4,) rotor speeds (rad/s); ``work`` (6, 3) scratch of the step."""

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
    work: np.ndarray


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
                    s.pre, s.c[0], s.inertia, s.Binv, s.c[1], s.c[2], s.c[3], s.out, s.work)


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
        self.pre = np.zeros((3, 4))
        self.out = np.zeros(4)
        self._zero = np.zeros(3)
        self.record = AttitudeState(
            np.array([self.fam], dtype=np.int64),
            np.array([self.w_f, self.f_min, self.f_max, self.k_f]),
            np.zeros(1, dtype=np.int64), self.gains, self.eta_state, self.integ, self.filt,
            self.pre, self.inertia, self.Binv, self.out, np.zeros((6, 3)))
        self.reset()

    def reset(self) -> None:
        """Reset gains, integrator, command filter and ADRC's ESO states (re-initialised on
        the next update)."""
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
