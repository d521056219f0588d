"""Numba RK4 kernel of the quadrotor plant (scalar code, compiled lazily, cached).

Imported only by :mod:`aftdo_ros.core.plant.quadrotor` on first use so that
importing the plant does not import numba. The equations are exactly those of
``quadrotor.derivative`` (the numpy reference, which is the tested oracle);
the packed parameter vector is built by ``quadrotor.pack_params``.

Stable API (used by ``core/plant/lumped.py``): the ``P_*`` indices,
``_deriv(x, cmd, wind, P, out)`` (state derivative into ``out``) and
``rk4_n(x, cmd, wind, P, dt, n)`` (in place) and ``rk4_n_into`` (the same with a
scratch array given: no allocation per call).
"""
import math

import numba
import numpy as np

# Indices into the packed parameter vector (see quadrotor.pack_params).
P_M, P_G, P_IX, P_IY, P_IZ, P_KF, P_KM, P_TAU, P_WMIN, P_WMAX, P_IR = range(11)
P_KT, P_KR, P_KW, P_RX, P_RY, P_S = 11, 14, 17, 20, 24, 28
P_LEN = 32


@numba.njit(cache=True, fastmath=False, inline='always')
def _deriv(x, cmd, wind, P, out):
    m = P[P_M]
    vx, vy, vz = x[3], x[4], x[5]
    qx, qy, qz, qw = x[6], x[7], x[8], x[9]
    p, q, r = x[10], x[11], x[12]
    kf = P[P_KF]
    fT = 0.0
    tx = 0.0
    ty = 0.0
    tz = 0.0
    om_r = 0.0
    for i in range(4):
        o = x[13 + i]
        f = kf * o * o
        fT += f
        tx += P[P_RY + i] * f
        ty -= P[P_RX + i] * f
        tz -= P[P_S + i] * P[P_KM] * o * o
        om_r += P[P_S + i] * o
    # body z axis in world: third column of R(q)
    bx = 2.0 * (qx * qz + qy * qw)
    by = 2.0 * (qy * qz - qx * qw)
    bz = 1.0 - 2.0 * (qx * qx + qy * qy)
    out[0] = vx
    out[1] = vy
    out[2] = vz
    out[3] = (bx * fT - P[P_KT] * vx + P[P_KW] * (wind[0] - vx)) / m
    out[4] = (by * fT - P[P_KT + 1] * vy + P[P_KW + 1] * (wind[1] - vy)) / m
    out[5] = (bz * fT - P[P_KT + 2] * vz + P[P_KW + 2] * (wind[2] - vz)) / m - P[P_G]
    out[6] = 0.5 * (qw * p + qy * r - qz * q)
    out[7] = 0.5 * (qw * q + qz * p - qx * r)
    out[8] = 0.5 * (qw * r + qx * q - qy * p)
    out[9] = 0.5 * (-qx * p - qy * q - qz * r)
    ix, iy, iz = P[P_IX], P[P_IY], P[P_IZ]
    h = P[P_IR] * om_r
    # tau + Gamma - K_r w - w x (I w), Gamma = -w x (0, 0, h) = (-q h, p h, 0)
    out[10] = (tx - q * h - P[P_KR] * p - (q * iz * r - r * iy * q)) / ix
    out[11] = (ty + p * h - P[P_KR + 1] * q - (r * ix * p - p * iz * r)) / iy
    out[12] = (tz - P[P_KR + 2] * r - (p * iy * q - q * ix * p)) / iz
    tau = P[P_TAU]
    for i in range(4):
        if tau > 0.0:
            c = min(max(cmd[i], P[P_WMIN]), P[P_WMAX])
            out[13 + i] = (c - x[13 + i]) / tau
        else:
            out[13 + i] = 0.0


@numba.njit(cache=True, fastmath=False)
def rk4_n(x, cmd, wind, P, dt, n):
    """Advance ``x`` (17,) in place by ``n`` RK4 steps of ``dt`` seconds."""
    rk4_n_into(x, cmd, wind, P, dt, n, np.empty((5, 17)))


@numba.njit(cache=True, fastmath=False, inline='always')
def rk4_n_into(x, cmd, wind, P, dt, n, work):
    """:func:`rk4_n` with a scratch ``work`` (>= 5, 17) given (overwritten)."""
    k1 = work[0]
    k2 = work[1]
    k3 = work[2]
    k4 = work[3]
    xt = work[4]
    if P[P_TAU] <= 0.0:
        for i in range(4):
            x[13 + i] = min(max(cmd[i], P[P_WMIN]), P[P_WMAX])
    for _ in range(n):
        _deriv(x, cmd, wind, P, k1)
        for j in range(17):
            xt[j] = x[j] + 0.5 * dt * k1[j]
        _deriv(xt, cmd, wind, P, k2)
        for j in range(17):
            xt[j] = x[j] + 0.5 * dt * k2[j]
        _deriv(xt, cmd, wind, P, k3)
        for j in range(17):
            xt[j] = x[j] + dt * k3[j]
        _deriv(xt, cmd, wind, P, k4)
        for j in range(17):
            x[j] = x[j] + dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
        nq = math.sqrt(x[6] * x[6] + x[7] * x[7] + x[8] * x[8] + x[9] * x[9])
        for j in range(6, 10):
            x[j] = x[j] / nq
