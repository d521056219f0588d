"""The plant's true lumped disturbance and the nominal model it is measured against.

numba kernels of exactly the equations of
``aftdo_ros.core.plant.quadrotor.nominal_accel`` and ``disturbance`` (the numpy
references, which ``test_observers.py`` compares against), written as scalar
code on the plant's packed parameter vector (``quadrotor.pack_params``) so that
a control tick stays cheap. The observers use the same nominal model
(``observers.model``), so ``d_hat`` estimates exactly this ``d``:

- ``nominal_kernel(y, u, P, out)``: ``[p''_nom (world m/s^2), eta''_nom (rad/s^2)]``
  with commanded rotor speeds ``u`` (post-saturation, pre-fault):
  ``p''_nom = R e3 k_f sum(u^2)/m - g e3``,
  ``eta''_nom = d(W^-1)/dt w + W^-1 I^-1 (tau(u) - w x I w)``.
- ``disturbance_kernel(x, u, wind, P, out)``: ``true_accel(x) - nominal(x, u)``.
- ``lumped_disturbance_kernel(x, u, wind, P_true, P_nom, out)``: the same with the
  plant's parameters for the truth and the controllers' nominal ones for the model
  (the benchmark's true lumped disturbance, see ``observers.model.MotorModel``).
"""
import math

from numba import njit
import numpy as np

from aftdo_ros.core.plant._kernel import (P_G, P_IX, P_IY, P_IZ, P_KF, P_KM, P_M, P_RX,
                                          P_RY, P_S, _deriv)
from aftdo_ros.core.rotation import euler_xyzw


@njit(cache=True)
def _euler_accel(q, w, wdot, out, off):
    """``eta'' = d(W^-1)/dt w + W^-1 w'`` from quaternion q, body rates w and w'."""
    f, t, _ = euler_xyzw(q[0], q[1], q[2], q[3])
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
    out[off + 0] = m01 * w[1] + m02 * w[2] + wdot[0] + sf * tt * wdot[1] + cf * tt * wdot[2]
    out[off + 1] = m11 * w[1] + m12 * w[2] + cf * wdot[1] - sf * wdot[2]
    out[off + 2] = m21 * w[1] + m22 * w[2] + (sf * wdot[1] + cf * wdot[2]) / ct


@njit(cache=True)
def nominal_kernel(y, u, P, out):
    """Nominal accelerations (6,) into ``out`` for state ``y`` and command ``u``."""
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
    out[0] = 2.0 * (qx * qz + qy * qw) * fT / m
    out[1] = 2.0 * (qy * qz - qx * qw) * fT / m
    out[2] = (1.0 - 2.0 * (qx * qx + qy * qy)) * fT / m - P[P_G]
    p, q, r = y[10], y[11], y[12]
    ix, iy, iz = P[P_IX], P[P_IY], P[P_IZ]
    wdot = np.empty(3)
    wdot[0] = (tx - (q * iz * r - r * iy * q)) / ix
    wdot[1] = (ty - (r * ix * p - p * iz * r)) / iy
    wdot[2] = (tz - (p * iy * q - q * ix * p)) / iz
    _euler_accel(y[6:10], y[10:13], wdot, out, 3)


@njit(cache=True, inline='always')
def lumped_disturbance_kernel(x, u, wind, P_true, P_nom, out):
    """True lumped disturbance (6,) into ``out``: the true acceleration of ``x``
    (plant ``P_true``, actual rotor speeds ``x[13:17]``, ``wind``) minus the nominal
    model (``P_nom``) on the true state with rotor speeds ``u``."""
    xd = np.empty(17)
    _deriv(x, x[13:17], wind, P_true, xd)
    nom = np.empty(6)
    nominal_kernel(x, u, P_nom, nom)
    out[0] = xd[3] - nom[0]
    out[1] = xd[4] - nom[1]
    out[2] = xd[5] - nom[2]
    _euler_accel(x[6:10], x[10:13], xd[10:13], out, 3)
    for i in range(3):
        out[3 + i] -= nom[3 + i]


@njit(cache=True)
def disturbance_kernel(x, u, wind, P, out):
    """True lumped disturbance (6,) into ``out``: true accel of ``x`` minus nominal(u),
    one parameter set ``P`` for both (:func:`lumped_disturbance_kernel` with
    ``P_true = P_nom = P``)."""
    lumped_disturbance_kernel(x, u, wind, P, P, out)
