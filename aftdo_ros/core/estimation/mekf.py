"""Multiplicative EKF of the attitude with a gyro-bias state (body frame).

State: the attitude estimate ``q`` (unit quaternion, xyzw, body to world)
and the gyro bias ``b_g`` (rad/s, body); the filter's error state
``[dtheta (rad), db_g (rad/s)]`` with the true attitude
``q_true = q (x) [dtheta / 2, 1]`` (a small body-frame rotation, the form of
the benchmark's attitude noise, ``core.faults.noise``). Over one period ``T``
with the two gyro samples of its ends ``w0``, ``w1`` (rad/s, body)::

    wbar = (w0 + w1) / 2 - b_g
    q+   = q (x) exp(wbar T)                 (exact rotation by wbar T)
    Phi  = [[I - [wbar x] T, -T I], [0, I]]
    Q    = diag(sigma_g^2 T^2 / 2 + sigma_th^2, sigma_bg^2 T)

``sigma_g`` the gyro noise (rad/s, 1 sigma per sample; the mean of two samples
has variance ``sigma_g^2 / 2``), ``sigma_th`` (rad) what the trapezoidal
integration misses, ``sigma_bg`` the bias walk (rad/s / sqrt(s)). The measured
attitude ``q_m`` gives the residual ``z = 2 vec(q* (x) q_m)`` (sign chosen
with a positive scalar part), ``H = [I, 0]``, ``R = sigma_q^2 I``; the update
applies ``dtheta`` multiplicatively and resets it to zero.
"""
import math

import numpy as np
from numba import njit

__all__ = ['quat_mul', 'quat_exp', 'mekf_step']


@njit(cache=True)
def quat_mul(a, b, out):
    """Hamilton product ``a (x) b`` of xyzw quaternions into ``out`` (4,)."""
    ax, ay, az, aw = a[0], a[1], a[2], a[3]
    bx, by, bz, bw = b[0], b[1], b[2], b[3]
    out[0] = aw * bx + ax * bw + ay * bz - az * by
    out[1] = aw * by - ax * bz + ay * bw + az * bx
    out[2] = aw * bz + ax * by - ay * bx + az * bw
    out[3] = aw * bw - ax * bx - ay * by - az * bz


@njit(cache=True)
def quat_exp(rx, ry, rz, out):
    """Unit quaternion (4,) of the rotation vector ``[rx, ry, rz]`` (rad) into ``out``."""
    th = math.sqrt(rx * rx + ry * ry + rz * rz)
    if th < 1e-12:
        out[0], out[1], out[2], out[3] = 0.5 * rx, 0.5 * ry, 0.5 * rz, 1.0
    else:
        k = math.sin(0.5 * th) / th
        out[0], out[1], out[2], out[3] = k * rx, k * ry, k * rz, math.cos(0.5 * th)
    n = math.sqrt(out[0] ** 2 + out[1] ** 2 + out[2] ** 2 + out[3] ** 2)
    for i in range(4):
        out[i] /= n


@njit(cache=True)
def mekf_step(q, bg, P, w0, w1, qm, T, qth, qbg, rq):
    """One period of the MEKF, in place on ``q`` (4,), ``bg`` (3,), ``P`` (6, 6).

    Parameters
    ----------
    w0, w1 : (3,) gyro samples at the start and the end of the period, rad/s.
    qm : (4,) measured attitude at the end of the period (xyzw).
    T : period, s.
    qth : per-period attitude process variance, rad^2.
    qbg : per-period bias process variance, rad^2/s^2.
    rq : attitude measurement variance, rad^2.

    Returns
    -------
    float
        The squared Mahalanobis norm of the attitude residual.
    """
    wx = 0.5 * (w0[0] + w1[0]) - bg[0]
    wy = 0.5 * (w0[1] + w1[1]) - bg[1]
    wz = 0.5 * (w0[2] + w1[2]) - bg[2]
    dq = np.empty(4)
    quat_exp(wx * T, wy * T, wz * T, dq)
    qp = np.empty(4)
    quat_mul(q, dq, qp)
    # Pp = Phi P Phi' + Q with Phi = [[W, -T I], [0, I]], W = I - [wbar x] T
    W = np.eye(3)
    W[0, 1], W[0, 2] = wz * T, -wy * T
    W[1, 0], W[1, 2] = -wz * T, wx * T
    W[2, 0], W[2, 1] = wy * T, -wx * T
    Phi = np.zeros((6, 6))
    for i in range(3):
        for j in range(3):
            Phi[i, j] = W[i, j]
        Phi[i, 3 + i] = -T
        Phi[3 + i, 3 + i] = 1.0
    PhiP = np.zeros((6, 6))
    for i in range(6):
        for j in range(6):
            acc = 0.0
            for m in range(6):
                acc += Phi[i, m] * P[m, j]
            PhiP[i, j] = acc
    Pp = np.zeros((6, 6))
    for i in range(6):
        for j in range(6):
            acc = 0.0
            for m in range(6):
                acc += PhiP[i, m] * Phi[j, m]
            Pp[i, j] = acc
    for i in range(3):
        Pp[i, i] += qth
        Pp[3 + i, 3 + i] += qbg
    # residual 2 vec(qp* (x) qm)
    qc = np.empty(4)
    qc[0], qc[1], qc[2], qc[3] = -qp[0], -qp[1], -qp[2], qp[3]
    r = np.empty(4)
    quat_mul(qc, qm, r)
    sgn = 1.0 if r[3] >= 0.0 else -1.0
    z = np.empty(3)
    for i in range(3):
        z[i] = 2.0 * sgn * r[i]
    # S^-1 of the symmetric 3x3 S = Pp[:3, :3] + rq I (adjugate)
    a00, a11, a22 = Pp[0, 0] + rq, Pp[1, 1] + rq, Pp[2, 2] + rq
    a01 = 0.5 * (Pp[0, 1] + Pp[1, 0])
    a02 = 0.5 * (Pp[0, 2] + Pp[2, 0])
    a12 = 0.5 * (Pp[1, 2] + Pp[2, 1])
    c00 = a11 * a22 - a12 * a12
    c01 = a02 * a12 - a01 * a22
    c02 = a01 * a12 - a02 * a11
    det = a00 * c00 + a01 * c01 + a02 * c02
    Si = np.empty((3, 3))
    Si[0, 0] = c00 / det
    Si[0, 1] = Si[1, 0] = c01 / det
    Si[0, 2] = Si[2, 0] = c02 / det
    Si[1, 1] = (a00 * a22 - a02 * a02) / det
    Si[1, 2] = Si[2, 1] = (a01 * a02 - a00 * a12) / det
    Si[2, 2] = (a00 * a11 - a01 * a01) / det
    K = np.zeros((6, 3))
    for i in range(6):
        for j in range(3):
            K[i, j] = Pp[i, 0] * Si[0, j] + Pp[i, 1] * Si[1, j] + Pp[i, 2] * Si[2, j]
    dx = np.zeros(6)
    for i in range(6):
        dx[i] = K[i, 0] * z[0] + K[i, 1] * z[1] + K[i, 2] * z[2]
    quat_exp(dx[0], dx[1], dx[2], dq)
    quat_mul(qp, dq, q)
    n = math.sqrt(q[0] ** 2 + q[1] ** 2 + q[2] ** 2 + q[3] ** 2)
    for i in range(4):
        q[i] /= n
    for i in range(3):
        bg[i] += dx[3 + i]
    # P = A Pp A' + rq K K',  A = I - K [I, 0]
    AP = np.zeros((6, 6))
    for i in range(6):
        for j in range(6):
            AP[i, j] = Pp[i, j] - K[i, 0] * Pp[0, j] - K[i, 1] * Pp[1, j] - K[i, 2] * Pp[2, j]
    for i in range(6):
        for j in range(6):
            v = AP[i, j] - AP[i, 0] * K[j, 0] - AP[i, 1] * K[j, 1] - AP[i, 2] * K[j, 2]
            P[i, j] = v + rq * (K[i, 0] * K[j, 0] + K[i, 1] * K[j, 1] + K[i, 2] * K[j, 2])
    nis = 0.0
    for i in range(3):
        for j in range(3):
            nis += z[i] * Si[i, j] * z[j]
    return nis
