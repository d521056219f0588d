"""Quaternion, rotation-matrix and ZYX-Euler helpers (pure numpy).

Conventions: quaternions ``[x, y, z, w]`` (scalar last, as geometry_msgs and
scipy), rotation matrices map body-frame vectors to the world frame
(``v_world = R @ v_body``), Euler angles are ZYX ``[roll phi, pitch theta,
yaw psi]`` in rad, so that ``R = Rz(psi) @ Ry(theta) @ Rx(phi)``.
Angular velocity ``w`` is the body-frame rate ``[p, q, r]`` in rad/s and the
Euler rates are ``eta' = W^-1(eta) @ w``.

All functions take and return plain float arrays; none keeps state.
"""
import math

import numpy as np


def quat_normalize(q: np.ndarray) -> np.ndarray:
    """Return ``q / |q|`` with ``w >= 0`` kept as given (no sign flip).

    Parameters
    ----------
    q : array_like, shape (4,)
        Quaternion ``[x, y, z, w]`` (any non-zero norm).
    """
    q = np.asarray(q, dtype=float)
    n = math.sqrt(float(q @ q))
    if n == 0.0 or not math.isfinite(n):
        raise ValueError(f'cannot normalize quaternion {q!r}')
    return q / n


def quat_to_rot(q: np.ndarray) -> np.ndarray:
    """Rotation matrix (body -> world) of a unit quaternion.

    Parameters
    ----------
    q : array_like, shape (4,)
        ``[x, y, z, w]``; assumed of unit norm (not re-normalized).

    Returns
    -------
    ndarray, shape (3, 3)
    """
    x, y, z, w = (float(v) for v in q)
    return np.array([
        [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - z * w), 2.0 * (x * z + y * w)],
        [2.0 * (x * y + z * w), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - x * w)],
        [2.0 * (x * z - y * w), 2.0 * (y * z + x * w), 1.0 - 2.0 * (x * x + y * y)],
    ])


def rot_to_quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternion ``[x, y, z, w]`` (with ``w >= 0``) of a rotation matrix.

    Uses Shepperd's method (numerically safe for every rotation).
    """
    R = np.asarray(R, dtype=float)
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = np.array([(R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s,
                      (R[1, 0] - R[0, 1]) / s, 0.25 * s])
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = np.array([0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s,
                      (R[2, 1] - R[1, 2]) / s])
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q = np.array([(R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s,
                      (R[0, 2] - R[2, 0]) / s])
    else:
        s = 2.0 * math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q = np.array([(R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s,
                      (R[1, 0] - R[0, 1]) / s])
    if q[3] < 0.0:
        q = -q
    return q / math.sqrt(float(q @ q))


def euler_to_rot(eta: np.ndarray) -> np.ndarray:
    """ZYX rotation matrix ``Rz(psi) Ry(theta) Rx(phi)`` (body -> world).

    Parameters
    ----------
    eta : array_like, shape (3,)
        ``[roll, pitch, yaw]`` rad.
    """
    f, t, p = (float(v) for v in eta)
    cf, sf, ct, st, cp, sp = (math.cos(f), math.sin(f), math.cos(t), math.sin(t),
                              math.cos(p), math.sin(p))
    return np.array([
        [ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp],
        [ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp],
        [-st, sf * ct, cf * ct],
    ])


def euler_to_quat(eta: np.ndarray) -> np.ndarray:
    """Quaternion ``[x, y, z, w]`` of ZYX Euler angles ``[roll, pitch, yaw]`` (rad)."""
    f, t, p = (0.5 * float(v) for v in eta)
    cf, sf, ct, st, cp, sp = (math.cos(f), math.sin(f), math.cos(t), math.sin(t),
                              math.cos(p), math.sin(p))
    return np.array([
        sf * ct * cp - cf * st * sp,
        cf * st * cp + sf * ct * sp,
        cf * ct * sp - sf * st * cp,
        cf * ct * cp + sf * st * sp,
    ])


def quat_to_euler(q: np.ndarray) -> np.ndarray:
    """ZYX Euler angles ``[roll, pitch, yaw]`` (rad) of a unit quaternion ``[x, y, z, w]``.

    Roll and yaw are in ``(-pi, pi]``, pitch in ``[-pi/2, pi/2]`` (the sine is
    clipped to [-1, 1] so round-off at gimbal lock gives no NaN).
    """
    x, y, z, w = (float(v) for v in q)
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    s = 2.0 * (w * y - z * x)
    pitch = math.asin(max(-1.0, min(1.0, s)))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return np.array([roll, pitch, yaw])


def rot_to_euler(R: np.ndarray) -> np.ndarray:
    """ZYX Euler angles ``[roll, pitch, yaw]`` (rad) of a rotation matrix (body -> world)."""
    R = np.asarray(R, dtype=float)
    return np.array([math.atan2(R[2, 1], R[2, 2]),
                     math.asin(max(-1.0, min(1.0, -R[2, 0]))),
                     math.atan2(R[1, 0], R[0, 0])])


def euler_rate_matrix(eta: np.ndarray) -> np.ndarray:
    """``W(eta)`` with ``w = W @ eta'`` (body rates from ZYX Euler rates).

    ``W = [[1, 0, -st], [0, cf, sf ct], [0, -sf, cf ct]]``.
    """
    f, t = float(eta[0]), float(eta[1])
    cf, sf, ct, st = math.cos(f), math.sin(f), math.cos(t), math.sin(t)
    return np.array([[1.0, 0.0, -st], [0.0, cf, sf * ct], [0.0, -sf, cf * ct]])


def euler_rate_matrix_inv(eta: np.ndarray) -> np.ndarray:
    """``W^-1(eta)`` with ``eta' = W^-1 @ w`` (singular at pitch = +-pi/2).

    ``W^-1 = [[1, sf tt, cf tt], [0, cf, -sf], [0, sf/ct, cf/ct]]``.
    """
    f, t = float(eta[0]), float(eta[1])
    cf, sf, ct, tt = math.cos(f), math.sin(f), math.cos(t), math.tan(t)
    return np.array([[1.0, sf * tt, cf * tt], [0.0, cf, -sf], [0.0, sf / ct, cf / ct]])


def euler_rate_matrix_dot(eta: np.ndarray, eta_dot: np.ndarray) -> np.ndarray:
    """Time derivative ``dW/dt`` of :func:`euler_rate_matrix` given ``eta'`` (rad/s)."""
    f, t = float(eta[0]), float(eta[1])
    fd, td = float(eta_dot[0]), float(eta_dot[1])
    cf, sf, ct, st = math.cos(f), math.sin(f), math.cos(t), math.sin(t)
    return np.array([
        [0.0, 0.0, -ct * td],
        [0.0, -sf * fd, cf * ct * fd - sf * st * td],
        [0.0, -cf * fd, -sf * ct * fd - cf * st * td],
    ])


def euler_rate_matrix_inv_dot(eta: np.ndarray, eta_dot: np.ndarray) -> np.ndarray:
    """Time derivative ``d(W^-1)/dt`` given ``eta`` (rad) and ``eta'`` (rad/s).

    So that ``eta'' = d(W^-1)/dt @ w + W^-1 @ w'``.
    """
    f, t = float(eta[0]), float(eta[1])
    fd, td = float(eta_dot[0]), float(eta_dot[1])
    cf, sf, ct, st = math.cos(f), math.sin(f), math.cos(t), math.sin(t)
    tt = st / ct
    sec2 = 1.0 / (ct * ct)
    return np.array([
        [0.0, cf * tt * fd + sf * sec2 * td, -sf * tt * fd + cf * sec2 * td],
        [0.0, -sf * fd, -cf * fd],
        [0.0, (cf * fd * ct + sf * st * td) * sec2, (-sf * fd * ct + cf * st * td) * sec2],
    ])


def quat_derivative(q: np.ndarray, w: np.ndarray) -> np.ndarray:
    """``q' = 0.5 q (x) [w, 0]`` for body rates ``w`` (rad/s), quaternion ``[x, y, z, w]``."""
    x, y, z, s = (float(v) for v in q)
    p, qq, r = (float(v) for v in w)
    return 0.5 * np.array([
        s * p + y * r - z * qq,
        s * qq + z * p - x * r,
        s * r + x * qq - y * p,
        -x * p - y * qq - z * r,
    ])


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a (x) b`` of quaternions ``[x, y, z, w]``."""
    ax, ay, az, aw = (float(v) for v in a)
    bx, by, bz, bw = (float(v) for v in b)
    return np.array([
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ])
