"""The plant's true lumped disturbance and the nominal model it is measured against.

numba kernels of exactly the equations of
``aftdo_ros.core.plant.quadrotor.nominal_accel`` and ``disturbance`` (the numpy
references, which ``test_observers.py`` compares against), written as scalar
code on the plant's packed parameter vector (``quadrotor.pack_params``) so that
a control tick stays cheap. The observers use the same nominal model
(``observers.model``), so ``d_hat`` estimates exactly this ``d``:

- ``nominal_kernel(y, u, P, out)``: ``[p''_nom (world m/s^2), eta''_nom (rad/s^2)]``
  with commanded rotor speeds ``u`` (post-saturation, pre-fault; ``nominal_at`` the
  same with the Euler angles of ``y`` given):
  ``p''_nom = R e3 k_f sum(u^2)/m - g e3``,
  ``eta''_nom = d(W^-1)/dt w + W^-1 I^-1 (tau(u) - w x I w)``.
- ``disturbance_kernel(x, u, wind, P, out)``: ``true_accel(x) - nominal(x, u)``.
- ``lumped_disturbance_kernel(x, u, wind, P_true, P_nom, out)``: the same with the
  plant's parameters for the truth and the controllers' nominal ones for the model
  (the benchmark's true lumped disturbance, see ``observers.model.MotorModel``);
  ``lumped_disturbance_into`` the same with a scratch array given (no allocation).
"""
import math

from numba import njit
import numpy as np

from aftdo_ros.core.plant._kernel import (P_G, P_IX, P_IY, P_IZ, P_KF, P_KM, P_M, P_RX,
                                          P_RY, P_S, _deriv)
from aftdo_ros.core.rotation import euler_xyzw


@njit(cache=True, inline='always')
def _euler_terms(f, t, w):
    """The terms of ``eta'' = d(W^-1)/dt w + W^-1 w'`` that depend only on the roll ``f``
    and pitch ``t`` (rad) and the body rates ``w`` (rad/s): ``(d(W^-1)/dt w (3,) rad/s^2,
    sf tt, cf tt, cf, sf, ct)`` (``tt = tan t``), for :func:`_euler_accel`."""
    cf, sf, ct, st = math.cos(f), math.sin(f), math.cos(t), math.sin(t)
    tt = st / ct
    # Euler rates
    fd = w[0] + sf * tt * w[1] + cf * tt * w[2]
    td = cf * w[1] - sf * w[2]
    sec2 = 1.0 / (ct * ct)
    m01 = cf * tt * fd + sf * sec2 * td
    m02 = -sf * tt * fd + cf * sec2 * td
    m11 = -sf * fd
    m12 = -cf * fd
    m21 = (cf * fd * ct + sf * st * td) * sec2
    m22 = (-sf * fd * ct + cf * st * td) * sec2
    return (m01 * w[1] + m02 * w[2], m11 * w[1] + m12 * w[2], m21 * w[1] + m22 * w[2],
            sf * tt, cf * tt, cf, sf, ct)


@njit(cache=True, inline='always')
def _euler_accel(e, wd0, wd1, wd2):
    """``eta''`` (3 floats, rad/s^2) from the terms ``e`` of :func:`_euler_terms` and the
    body angular acceleration ``w' = (wd0, wd1, wd2)`` (rad/s^2)."""
    return (e[0] + wd0 + e[3] * wd1 + e[4] * wd2, e[1] + e[5] * wd1 - e[6] * wd2,
            e[2] + (e[6] * wd1 + e[5] * wd2) / e[7])


@njit(cache=True, inline='always')
def _nominal_parts(y, u, P):
    """The nominal world acceleration (3 floats, m/s^2, gravity included) and body
    angular acceleration ``w'`` (3 floats, rad/s^2) of state ``y`` and speeds ``u``."""
    kf = P[P_KF]
    fT = 0.0
    tx = 0.0
    ty = 0.0
    tz = 0.0
    for i in range(4):
        f = kf * u[i] * u[i]
        fT += f
        tx += P[P_RY + i] * f
        ty -= P[P_RX + i] * f
        tz -= P[P_S + i] * P[P_KM] * u[i] * u[i]
    qx, qy, qz, qw = y[6], y[7], y[8], y[9]
    m = P[P_M]
    p, q, r = y[10], y[11], y[12]
    ix, iy, iz = P[P_IX], P[P_IY], P[P_IZ]
    return (2.0 * (qx * qz + qy * qw) * fT / m, 2.0 * (qy * qz - qx * qw) * fT / m,
            (1.0 - 2.0 * (qx * qx + qy * qy)) * fT / m - P[P_G],
            (tx - (q * iz * r - r * iy * q)) / ix, (ty - (r * ix * p - p * iz * r)) / iy,
            (tz - (p * iy * q - q * ix * p)) / iz)


@njit(cache=True)
def nominal_kernel(y, u, P, out):
    """Nominal accelerations (6,) into ``out`` for state ``y`` and command ``u``."""
    f, t, _ = euler_xyzw(y[6], y[7], y[8], y[9])
    nominal_at(y, u, P, f, t, out)


@njit(cache=True, inline='always')
def nominal_at(y, u, P, f, t, out):
    """:func:`nominal_kernel` with the roll ``f`` and pitch ``t`` (rad) of ``y``'s
    quaternion given (``rotation.euler_xyzw``)."""
    out[0], out[1], out[2], wd0, wd1, wd2 = _nominal_parts(y, u, P)
    out[3], out[4], out[5] = _euler_accel(_euler_terms(f, t, y[10:13]), wd0, wd1, wd2)


@njit(cache=True, inline='always')
def lumped_disturbance_kernel(x, u, wind, P_true, P_nom, out):
    """True lumped disturbance (6,) into ``out``: the true acceleration of ``x``
    (plant ``P_true``, actual rotor speeds ``x[13:17]``, ``wind``) minus the nominal
    model (``P_nom``) on the true state with rotor speeds ``u``."""
    lumped_disturbance_into(x, u, wind, P_true, P_nom, out, np.empty(17))


@njit(cache=True, inline='always')
def lumped_disturbance_into(x, u, wind, P_true, P_nom, out, xd):
    """:func:`lumped_disturbance_kernel` with a scratch ``xd`` (17,) given (overwritten
    with the true state derivative)."""
    _deriv(x, x[13:17], wind, P_true, xd)
    n0, n1, n2, wd0, wd1, wd2 = _nominal_parts(x, u, P_nom)
    f, t, _ = euler_xyzw(x[6], x[7], x[8], x[9])
    e = _euler_terms(f, t, x[10:13])
    t0, t1, t2 = _euler_accel(e, xd[10], xd[11], xd[12])
    m0, m1, m2 = _euler_accel(e, wd0, wd1, wd2)
    out[0] = xd[3] - n0
    out[1] = xd[4] - n1
    out[2] = xd[5] - n2
    out[3] = t0 - m0
    out[4] = t1 - m1
    out[5] = t2 - m2


@njit(cache=True)
def disturbance_kernel(x, u, wind, P, out):
    """True lumped disturbance (6,) into ``out``: true accel of ``x`` minus nominal(u),
    one parameter set ``P`` for both (:func:`lumped_disturbance_kernel` with
    ``P_true = P_nom = P``)."""
    lumped_disturbance_kernel(x, u, wind, P, P, out)
