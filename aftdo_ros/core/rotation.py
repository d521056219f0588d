"""Quaternion, rotation-matrix and ZYX-Euler helpers: the one home of rotation math.

Conventions: quaternions ``[x, y, z, w]`` (scalar last, as geometry_msgs and
scipy), rotation matrices map body-frame vectors to the world frame
(``v_world = R @ v_body``), Euler angles are ZYX ``[roll phi, pitch theta,
yaw psi]`` in rad, so that ``R = Rz(psi) @ Ry(theta) @ Rx(phi)``.
Angular velocity ``w`` is the body-frame rate ``[p, q, r]`` in rad/s and the
Euler rates are ``eta' = W^-1(eta) @ w``.

Two forms, the same formulas:

- numpy functions (``quat_to_euler``, ``quat_to_rot``, ...) vectorised over
  leading axes: ``q`` of shape ``(..., 4)`` gives ``(..., 3)`` angles or
  ``(..., 3, 3)`` matrices. A single vector (1-D input) is evaluated with
  :mod:`math` scalars (the same bits as the numba kernels and fast per tick);
  stacks use numpy's ufuncs, which may differ from :mod:`math` in the last
  bit for ``arctan2``/``arcsin``/``tan``.
- numba kernels for the per-tick laws (``quat_to_euler3``, ``euler_to_quat4``,
  ``euler_rates``, ``euler_xyzw``, ``euler_rates_xyz``, ``to_body_xyz``,
  ``to_world_xyz``, ``wrap``), scalar code
  that writes into preallocated arrays or returns tuples, so a control tick
  costs a few microseconds.

None keeps state.
"""
import math

from numba import njit
import numpy as np

# ---------------------------------------------------------------------------
# scalar kernels (plain Python with math; compiled by numba below)


def _euler_xyzw(x, y, z, w):
    """ZYX Euler angles ``(roll, pitch, yaw)`` (rad) of the quaternion ``(x, y, z, w)``."""
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    s = 2.0 * (w * y - z * x)
    pitch = math.asin(max(-1.0, min(1.0, s)))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def _euler_rates_xyz(f, t, p, q, r):
    """Euler rates ``W^-1(eta) w`` (rad/s) for roll ``f``, pitch ``t`` and body rates."""
    cf, sf = math.cos(f), math.sin(f)
    ct, tt = math.cos(t), math.tan(t)
    return (p + sf * tt * q + cf * tt * r, cf * q - sf * r, (sf * q + cf * r) / ct)


def _euler_torque(f, t, ix, iy, iz, a0, a1, a2):
    """Body torque ``tau = I W(eta) eta''`` (N m) of the Euler acceleration
    ``(a0, a1, a2)`` (rad/s^2) at roll ``f``, pitch ``t`` (rad), principal inertia
    ``(ix, iy, iz)`` (kg m^2): the torque that an Euler-acceleration disturbance is."""
    cf, sf, ct, st = math.cos(f), math.sin(f), math.cos(t), math.sin(t)
    return (ix * (a0 - st * a2), iy * (cf * a1 + sf * ct * a2), iz * (-sf * a1 + cf * ct * a2))


def _to_body_xyz(x, y, z, w, a, b, c):
    """``R(q)^T (a, b, c)``: a world-frame vector in the body frame of the unit
    quaternion ``(x, y, z, w)`` (the entries of :func:`quat_to_rot`, summed in index
    order)."""
    r00, r01, r02 = 1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - z * w), 2.0 * (x * z + y * w)
    r10, r11, r12 = 2.0 * (x * y + z * w), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - x * w)
    r20, r21, r22 = 2.0 * (x * z - y * w), 2.0 * (y * z + x * w), 1.0 - 2.0 * (x * x + y * y)
    return (r00 * a + r10 * b + r20 * c, r01 * a + r11 * b + r21 * c,
            r02 * a + r12 * b + r22 * c)


def _to_world_xyz(x, y, z, w, a, b, c):
    """``R(q) (a, b, c)``: a body-frame vector in the world frame (as
    :func:`_to_body_xyz`)."""
    r00, r01, r02 = 1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - z * w), 2.0 * (x * z + y * w)
    r10, r11, r12 = 2.0 * (x * y + z * w), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - x * w)
    r20, r21, r22 = 2.0 * (x * z - y * w), 2.0 * (y * z + x * w), 1.0 - 2.0 * (x * x + y * y)
    return (r00 * a + r01 * b + r02 * c, r10 * a + r11 * b + r12 * c,
            r20 * a + r21 * b + r22 * c)


#: numba forms of the scalar kernels (same source).
euler_xyzw = njit(cache=True, inline='always')(_euler_xyzw)
euler_rates_xyz = njit(cache=True, inline='always')(_euler_rates_xyz)
euler_torque = njit(cache=True, inline='always')(_euler_torque)
#: The scalar kernels as plain Python (numpy-side callers; no compile).
euler_xyzw_py = _euler_xyzw
euler_torque_py = _euler_torque
#: The world <-> body rotation of a vector: numba forms and plain Python (the
#: odometry messages, ``messages.py``); the same bits (IEEE products and sums in
#: the same order, no fused multiply-add).
to_body_xyz = njit(cache=True, inline='always')(_to_body_xyz)
to_world_xyz = njit(cache=True, inline='always')(_to_world_xyz)
to_body_xyz_py = _to_body_xyz
to_world_xyz_py = _to_world_xyz


@njit(cache=True)
def quat_to_euler3(q, out):
    """ZYX Euler angles (rad) of quaternion ``q`` [x, y, z, w] into ``out`` (3,)."""
    out[0], out[1], out[2] = euler_xyzw(q[0], q[1], q[2], q[3])


@njit(cache=True, inline='always')
def euler_to_quat4(f, t, p, out):
    """Quaternion [x, y, z, w] (with ``w >= 0``) of ZYX Euler angles (rad) into ``out`` (4,)."""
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
    out[0], out[1], out[2] = euler_rates_xyz(eta[0], eta[1], w[0], w[1], w[2])


@njit(cache=True, inline='always')
def wrap(a):
    """Wrap an angle (rad) to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


# ---------------------------------------------------------------------------
# numpy functions, vectorised over leading axes


def _split(a: np.ndarray, n: int):
    return tuple(a[..., i] for i in range(n))


def quat_normalize(q: np.ndarray) -> np.ndarray:
    """Return ``q / |q|`` (no sign flip).

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Quaternions ``[x, y, z, w]`` (any non-zero finite norm).

    Raises
    ------
    ValueError
        If some quaternion has zero or non-finite norm.
    """
    q = np.asarray(q, dtype=float)
    if q.ndim == 1:
        n = math.sqrt(float(q @ q))
        if n == 0.0 or not math.isfinite(n):
            raise ValueError(f'cannot normalize quaternion {q!r}')
        return q / n
    n = np.sqrt(np.sum(q * q, axis=-1, keepdims=True))
    if np.any((n == 0.0) | ~np.isfinite(n)):
        raise ValueError('cannot normalize a quaternion of zero or non-finite norm')
    return q / n


def quat_unit(q: np.ndarray) -> np.ndarray:
    """Unit quaternions ``(..., 4)``; an all-zero quaternion (unset field) becomes the identity."""
    q = np.array(q, dtype=float)
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    zero = norm[..., 0] == 0.0
    if np.any(zero):
        q[zero] = [0.0, 0.0, 0.0, 1.0]
        norm[zero] = 1.0
    return q / norm


def quat_to_rot(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (body -> world) of unit quaternions.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        ``[x, y, z, w]``; assumed of unit norm (not re-normalized).

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    q = np.asarray(q, dtype=float)
    if q.ndim == 1:
        x, y, z, w = (float(v) for v in q)
    else:
        x, y, z, w = _split(q, 4)
    r = np.empty(q.shape[:-1] + (3, 3))
    r[..., 0, 0] = 1.0 - 2.0 * (y * y + z * z)
    r[..., 0, 1] = 2.0 * (x * y - z * w)
    r[..., 0, 2] = 2.0 * (x * z + y * w)
    r[..., 1, 0] = 2.0 * (x * y + z * w)
    r[..., 1, 1] = 1.0 - 2.0 * (x * x + z * z)
    r[..., 1, 2] = 2.0 * (y * z - x * w)
    r[..., 2, 0] = 2.0 * (x * z - y * w)
    r[..., 2, 1] = 2.0 * (y * z + x * w)
    r[..., 2, 2] = 1.0 - 2.0 * (x * x + y * y)
    return r


def tilt_cos(q: np.ndarray) -> np.ndarray:
    """Cosine of the tilt (angle between body z and world z) of quaternions ``(..., 4)``.

    ``R[2, 2] = 1 - 2 (x^2 + y^2)``: negative when the vehicle is upside down
    (tilt above 90 deg).
    """
    q = np.asarray(q, dtype=float)
    return 1.0 - 2.0 * (q[..., 0] * q[..., 0] + q[..., 1] * q[..., 1])


def _rot_to_quat1(R: np.ndarray) -> np.ndarray:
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


def rot_to_quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternions ``[x, y, z, w]`` (with ``w >= 0``) of rotation matrices ``(..., 3, 3)``.

    Uses Shepperd's method (numerically safe for every rotation).
    """
    R = np.asarray(R, dtype=float)
    if R.ndim == 2:
        return _rot_to_quat1(R)
    flat = R.reshape(-1, 3, 3)
    return np.array([_rot_to_quat1(r) for r in flat]).reshape(R.shape[:-2] + (4,))


def _angles(eta: np.ndarray, n: int):
    """The first ``n`` angle components: floats for one vector, arrays for a stack."""
    eta = np.asarray(eta, dtype=float)
    if eta.ndim == 1:
        return eta.shape[:-1], tuple(float(v) for v in eta[:n])
    return eta.shape[:-1], _split(eta, n)


def euler_to_rot(eta: np.ndarray) -> np.ndarray:
    """ZYX rotation matrices ``Rz(psi) Ry(theta) Rx(phi)`` (body -> world).

    Parameters
    ----------
    eta : array_like, shape (..., 3)
        ``[roll, pitch, yaw]`` rad.

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    lead, (f, t, p) = _angles(eta, 3)
    cf, sf, ct, st, cp, sp = np.cos(f), np.sin(f), np.cos(t), np.sin(t), np.cos(p), np.sin(p)
    r = np.empty(lead + (3, 3))
    r[..., 0, 0] = ct * cp
    r[..., 0, 1] = sf * st * cp - cf * sp
    r[..., 0, 2] = cf * st * cp + sf * sp
    r[..., 1, 0] = ct * sp
    r[..., 1, 1] = sf * st * sp + cf * cp
    r[..., 1, 2] = cf * st * sp - sf * cp
    r[..., 2, 0] = -st
    r[..., 2, 1] = sf * ct
    r[..., 2, 2] = cf * ct
    return r


def euler_to_quat(eta: np.ndarray) -> np.ndarray:
    """Quaternions ``[x, y, z, w]`` (..., 4) of ZYX Euler angles ``[roll, pitch, yaw]`` (rad).

    No sign normalisation (``w`` may be negative for large angles; the kernel
    :func:`euler_to_quat4` returns the ``w >= 0`` twin).
    """
    lead, (f, t, p) = _angles(eta, 3)
    f, t, p = 0.5 * f, 0.5 * t, 0.5 * p
    cf, sf, ct, st, cp, sp = np.cos(f), np.sin(f), np.cos(t), np.sin(t), np.cos(p), np.sin(p)
    q = np.empty(lead + (4,))
    q[..., 0] = sf * ct * cp - cf * st * sp
    q[..., 1] = cf * st * cp + sf * ct * sp
    q[..., 2] = cf * ct * sp - sf * st * cp
    q[..., 3] = cf * ct * cp + sf * st * sp
    return q


def quat_to_euler(q: np.ndarray) -> np.ndarray:
    """ZYX Euler angles ``[roll, pitch, yaw]`` (rad) of quaternions ``[x, y, z, w]``.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Unit quaternions (a stack need not be exactly normalized: it is
        normalized first, an all-zero row counting as the identity).

    Returns
    -------
    ndarray, shape (..., 3)
        Roll and yaw in ``(-pi, pi]``, pitch in ``[-pi/2, pi/2]`` (the sine is
        clipped to [-1, 1] so round-off at gimbal lock gives no NaN).
    """
    q = np.asarray(q, dtype=float)
    if q.ndim == 1:
        return np.array(_euler_xyzw(*(float(v) for v in q)))
    x, y, z, w = _split(quat_unit(q), 4)
    roll = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return np.stack([roll, pitch, yaw], axis=-1)


def quat_yaw(q: np.ndarray) -> np.ndarray:
    """Yaw (rad, in ``(-pi, pi]``) of quaternions ``(..., 4)`` (the third ZYX angle)."""
    return quat_to_euler(q)[..., 2]


def rot_to_euler(R: np.ndarray) -> np.ndarray:
    """ZYX Euler angles ``[roll, pitch, yaw]`` (rad) of rotation matrices ``(..., 3, 3)``."""
    R = np.asarray(R, dtype=float)
    if R.ndim == 2:
        return np.array([math.atan2(R[2, 1], R[2, 2]),
                         math.asin(max(-1.0, min(1.0, -R[2, 0]))),
                         math.atan2(R[1, 0], R[0, 0])])
    return np.stack([np.arctan2(R[..., 2, 1], R[..., 2, 2]),
                     np.arcsin(np.clip(-R[..., 2, 0], -1.0, 1.0)),
                     np.arctan2(R[..., 1, 0], R[..., 0, 0])], axis=-1)


def euler_rate_matrix(eta: np.ndarray) -> np.ndarray:
    """``W(eta)`` (..., 3, 3) with ``w = W @ eta'`` (body rates from ZYX Euler rates).

    ``W = [[1, 0, -st], [0, cf, sf ct], [0, -sf, cf ct]]``.
    """
    lead, (f, t) = _angles(eta, 2)
    cf, sf, ct, st = np.cos(f), np.sin(f), np.cos(t), np.sin(t)
    m = np.zeros(lead + (3, 3))
    m[..., 0, 0] = 1.0
    m[..., 0, 2] = -st
    m[..., 1, 1] = cf
    m[..., 1, 2] = sf * ct
    m[..., 2, 1] = -sf
    m[..., 2, 2] = cf * ct
    return m


def euler_rate_matrix_inv(eta: np.ndarray) -> np.ndarray:
    """``W^-1(eta)`` (..., 3, 3) with ``eta' = W^-1 @ w`` (singular at pitch = +-pi/2).

    ``W^-1 = [[1, sf tt, cf tt], [0, cf, -sf], [0, sf/ct, cf/ct]]``.
    """
    lead, (f, t) = _angles(eta, 2)
    if not lead and np.ndim(f) == 0:
        cf, sf, ct, tt = math.cos(f), math.sin(f), math.cos(t), math.tan(t)
    else:
        cf, sf, ct, tt = np.cos(f), np.sin(f), np.cos(t), np.tan(t)
    m = np.zeros(lead + (3, 3))
    m[..., 0, 0] = 1.0
    m[..., 0, 1] = sf * tt
    m[..., 0, 2] = cf * tt
    m[..., 1, 1] = cf
    m[..., 1, 2] = -sf
    m[..., 2, 1] = sf / ct
    m[..., 2, 2] = cf / ct
    return m


def euler_rate_matrix_dot(eta: np.ndarray, eta_dot: np.ndarray) -> np.ndarray:
    """``dW/dt`` (..., 3, 3) of :func:`euler_rate_matrix` given ``eta'`` (rad/s)."""
    lead, (f, t) = _angles(eta, 2)
    _, (fd, td) = _angles(eta_dot, 2)
    cf, sf, ct, st = np.cos(f), np.sin(f), np.cos(t), np.sin(t)
    m = np.zeros(lead + (3, 3))
    m[..., 0, 2] = -ct * td
    m[..., 1, 1] = -sf * fd
    m[..., 1, 2] = cf * ct * fd - sf * st * td
    m[..., 2, 1] = -cf * fd
    m[..., 2, 2] = -sf * ct * fd - cf * st * td
    return m


def euler_rate_matrix_inv_dot(eta: np.ndarray, eta_dot: np.ndarray) -> np.ndarray:
    """Time derivative ``d(W^-1)/dt`` (..., 3, 3) given ``eta`` (rad) and ``eta'`` (rad/s).

    So that ``eta'' = d(W^-1)/dt @ w + W^-1 @ w'``.
    """
    lead, (f, t) = _angles(eta, 2)
    _, (fd, td) = _angles(eta_dot, 2)
    cf, sf, ct, st = np.cos(f), np.sin(f), np.cos(t), np.sin(t)
    tt = st / ct
    sec2 = 1.0 / (ct * ct)
    m = np.zeros(lead + (3, 3))
    m[..., 0, 1] = cf * tt * fd + sf * sec2 * td
    m[..., 0, 2] = -sf * tt * fd + cf * sec2 * td
    m[..., 1, 1] = -sf * fd
    m[..., 1, 2] = -cf * fd
    m[..., 2, 1] = (cf * fd * ct + sf * st * td) * sec2
    m[..., 2, 2] = (-sf * fd * ct + cf * st * td) * sec2
    return m


def quat_derivative(q: np.ndarray, w: np.ndarray) -> np.ndarray:
    """``q' = 0.5 q (x) [w, 0]`` (..., 4): body rates ``w`` (rad/s), ``q`` = ``[x, y, z, w]``."""
    q = np.asarray(q, dtype=float)
    lead, (x, y, z, s) = _angles(q, 4)
    _, (p, qq, r) = _angles(w, 3)
    out = np.empty(np.broadcast_shapes(lead, np.shape(w)[:-1]) + (4,))
    out[..., 0] = 0.5 * (s * p + y * r - z * qq)
    out[..., 1] = 0.5 * (s * qq + z * p - x * r)
    out[..., 2] = 0.5 * (s * r + x * qq - y * p)
    out[..., 3] = 0.5 * (-x * p - y * qq - z * r)
    return out


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton products ``a (x) b`` (..., 4) of quaternions ``[x, y, z, w]``."""
    la, (ax, ay, az, aw) = _angles(a, 4)
    lb, (bx, by, bz, bw) = _angles(b, 4)
    out = np.empty(np.broadcast_shapes(la, lb) + (4,))
    out[..., 0] = aw * bx + ax * bw + ay * bz - az * by
    out[..., 1] = aw * by - ax * bz + ay * bw + az * bx
    out[..., 2] = aw * bz + ax * by - ay * bx + az * bw
    out[..., 3] = aw * bw - ax * bx - ay * by - az * bz
    return out
