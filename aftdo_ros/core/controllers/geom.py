"""numba scalar versions of the ZYX-Euler helpers used in the per-tick laws.

Same conventions and formulas as ``aftdo_ros.core.rotation`` (quaternions
``[x, y, z, w]``, ``R = Rz(psi) Ry(theta) Rx(phi)`` body -> world,
``w = W(eta) eta'``); written as scalar code so that a control tick costs a
few microseconds. ``test_controllers.py`` checks them against that module.
"""
import math

from numba import njit


@njit(cache=True)
def quat_to_euler3(q, out):
    """ZYX Euler angles (rad) of quaternion ``q`` [x, y, z, w] into ``out`` (3,)."""
    x, y, z, w = q[0], q[1], q[2], q[3]
    out[0] = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    s = 2.0 * (w * y - z * x)
    if s > 1.0:
        s = 1.0
    elif s < -1.0:
        s = -1.0
    out[1] = math.asin(s)
    out[2] = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


@njit(cache=True)
def euler_to_quat4(f, t, p, out):
    """Quaternion [x, y, z, w] of ZYX Euler angles (rad) into ``out`` (4,)."""
    cf, sf = math.cos(0.5 * f), math.sin(0.5 * f)
    ct, st = math.cos(0.5 * t), math.sin(0.5 * t)
    cp, sp = math.cos(0.5 * p), math.sin(0.5 * p)
    out[0] = sf * ct * cp - cf * st * sp
    out[1] = cf * st * cp + sf * ct * sp
    out[2] = cf * ct * sp - sf * st * cp
    out[3] = cf * ct * cp + sf * st * sp
    if out[3] < 0.0:
        for i in range(4):
            out[i] = -out[i]


@njit(cache=True)
def euler_rates(eta, w, out):
    """``eta' = W^-1(eta) w`` (rad/s) into ``out`` (3,)."""
    cf, sf = math.cos(eta[0]), math.sin(eta[0])
    ct, tt = math.cos(eta[1]), math.tan(eta[1])
    out[0] = w[0] + sf * tt * w[1] + cf * tt * w[2]
    out[1] = cf * w[1] - sf * w[2]
    out[2] = (sf * w[1] + cf * w[2]) / ct


@njit(cache=True)
def wrap(a):
    """Wrap an angle (rad) to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi
