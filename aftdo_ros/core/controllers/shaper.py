"""Reference shaper: a rate- and acceleration-limited position reference.

The position stage shapes every reference before the position law sees it
(the scenario's, a step, a goal from ROS), the same for every controller
family, one step per position tick ``Tp`` (``stages.position_stage_step``, so
the compiled offline loop, the stage loop and the lockstep graph run the same
arithmetic). The shaped reference ``(p_s, v_s, a_s)`` (world ENU; m, m/s,
m/s^2) is a double integrator with the acceleration held over the tick::

    p_s(k+1) = p_s(k) + Tp v_s(k) + Tp^2 a_s(k) / 2,   v_s(k+1) = v_s(k) + Tp a_s(k)

Locked: while the raw reference ``(p_r, v_r, a_r)`` continues that prediction
(``|p_r - p_pred| <= TOL_P``, ``|v_r - v_pred| <= TOL_V``) and stays within
the limits, the shaped reference is the raw one, bit for bit (a hover point, a
ramped circle). A jump (a step, a new goal) unlocks it: the shaper then
tracks the raw reference with the error ``e = p_s - p_r``, ``e' = v_s - v_r``
in the horizontal plane and on the vertical axis separately; along ``-e`` the
speed toward the target follows the discrete braking curve (the speed ``w``
after the tick whose stop at the limit ``A`` ends exactly at the target)::

    w = -A Tp / 2 + sqrt(A^2 Tp^2 / 4 + 2 A (d - u Tp / 2)),   w <= V

(``d = |e|``, ``u`` the speed toward the target), the speed across ``e`` is
removed, and the acceleration ``a_s = a_r + (w - u) / Tp ...`` is clipped to
``A``. A step from rest is so the time-optimal trapezoid (or triangle) of
speed ``V`` and acceleration ``A`` up to one tick: the target is reached at
``D / V + V / A`` (``D >= V^2 / A``) or ``2 sqrt(D / A)``. Within
``TOL_LOCK`` of the raw reference it locks again.

Limits (:func:`shaper_limits`) follow from the vehicle the controllers know
(the nominal model) and the tilt limit, a fraction ``SHARE`` of each margin
left to the loop for disturbances and tracking errors:

- horizontal acceleration ``A_xy = SHARE g tan(tilt_max)`` (the tilt limit at
  the hover thrust);
- vertical acceleration ``A_z = SHARE min((4 F_max / (m g) - 1) g, 0.8 g)`` (the
  thrust margin up, the loop's free-fall floor ``0.2 g`` down);
- speeds ``V_xy = m A_xy / D_xy``, ``V_z = m A_z / D_z`` (``D`` the air drag,
  ``drag_wind``): the speed whose drag in still air asks as much as the acceleration
  limit (none without drag).

Yaw (:func:`yaw_limits`, ``yaw_step``): the yaw reference is shaped the same
way on its own, a time-optimal profile of yaw rate ``W`` and yaw acceleration
``B`` toward the raw yaw along the shorter way round (the error wrapped to
``[-pi, pi)``). Locked while the raw yaw moves within the limits (a constant
yaw passes bit for bit); a jump (a goal's new heading) unlocks it. An unshaped
step of the heading asks for the largest yaw torque the rotors have at once,
and the clip allocation then takes the roll and pitch torque with it: with a
position step at the same time (a goal 1 m away with a 20 deg turn) the
attitude loop lost control. The limits come from the yaw torque the rotors
have at the hover thrust, ``tau_z = 4 c min(F_max - F_h, F_h - F_min)`` (``c =
k_m / k_f``, ``F_h = m g / 4``):

- ``B = SHARE tau_z / I_z``;
- ``W = I_z B / K_r,z`` (``drag_rotational``): the rate whose rotational drag asks
  as much torque as the acceleration limit (none without drag).
"""
import math
from typing import NamedTuple

import numpy as np
from numba import njit

#: Share of the tilt and thrust margins the reference may use.
SHARE = 0.2
#: Moving-average window of the time-optimal profile, s: spreads each acceleration
#: step (a tilt step of the attitude command) over this time.
SMOOTH_S = 0.5
#: Lock tolerances: position (m) and velocity (m/s) of the raw reference against the
#: shaped prediction; TOL_LOCK: error (m and m/s) under which the shaper locks again.
TOL_P = 1e-3
TOL_V = 1e-2
TOL_LOCK = 1e-6


class ShaperState(NamedTuple):
    """The shaper's record: ``lim`` (6,) ``[V_xy (m/s), V_z (m/s), A_xy (m/s^2),
    A_z (m/s^2), W (rad/s), B (rad/s^2)]`` (inf or <= 0: no limit on that axis
    group); ``x`` (9,) the time-optimal ``[p (3) m, v (3) m/s, a (3) m/s^2]``;
    ``buf`` (N, 9) its last N ticks (the moving average); ``flag`` (3,) int
    ``[started, locked, next row of buf]``; ``yaw`` (5,) the yaw profile ``[yaw
    (rad), rate (rad/s), acceleration (rad/s^2), the last raw yaw (rad), locked
    (0/1)]``; ``work`` (4, 9) scratch of a tick."""

    lim: np.ndarray
    x: np.ndarray
    buf: np.ndarray
    flag: np.ndarray
    yaw: np.ndarray
    work: np.ndarray


def shaper_limits(params, tilt_max_deg: float, share: float = SHARE) -> np.ndarray:
    """The limits ``[V_xy, V_z, A_xy, A_z]`` (m/s, m/s^2) of the vehicle ``params``.

    Parameters
    ----------
    params : VehicleParams
        The controllers' (nominal) vehicle: mass (kg), gravity (m/s^2), ``f_max`` (N
        per rotor), ``drag_wind`` (N s/m, world x y z).
    tilt_max_deg : float
        The position loop's tilt limit (deg).
    share : float
        Share of the tilt and thrust margins given to the reference.
    """
    g = float(params.gravity)
    m = float(params.mass)
    a_xy = share * g * math.tan(math.radians(tilt_max_deg))
    tw = 4.0 * float(params.f_max) / (m * g)
    a_z = share * min(max(tw - 1.0, 0.0) * g, 0.8 * g)
    drag = [float(v) for v in params.drag_wind]
    v_xy = m * a_xy / drag[0] if drag[0] > 0.0 else math.inf
    v_z = m * a_z / drag[2] if drag[2] > 0.0 else math.inf
    return np.array([v_xy, v_z, a_xy, a_z])


def yaw_limits(params, share: float = SHARE) -> np.ndarray:
    """The yaw limits ``[W (rad/s), B (rad/s^2)]`` of the vehicle ``params``.

    Parameters
    ----------
    params : VehicleParams
        The controllers' (nominal) vehicle: mass (kg), gravity (m/s^2), ``f_min``
        and ``f_max`` (N per rotor), ``c = k_m / k_f`` (m), inertia (kg m^2, body),
        ``drag_rotational`` (N m s, body).
    share : float
        Share of the yaw torque at the hover thrust given to the reference.
    """
    f_h = 0.25 * float(params.mass) * float(params.gravity)
    margin = max(min(float(params.f_max) - f_h, f_h - float(params.f_min)), 0.0)
    i_z = float(params.inertia[2])
    b = share * 4.0 * float(params.c) * margin / i_z
    k_rz = float(params.drag_rotational[2])
    w = i_z * b / k_rz if k_rz > 0.0 else math.inf
    return np.array([w, b])


def average_ticks(position_dt: float, smooth_s: float = SMOOTH_S) -> int:
    """Ticks of the moving average: ``smooth_s / position_dt``, at least 1."""
    return max(1, int(round(float(smooth_s) / float(position_dt))))


def new_shaper(limits, n_avg: int = 1, yaw=(math.inf, math.inf)) -> ShaperState:
    """A shaper record with ``limits`` ``[V_xy, V_z, A_xy, A_z]``, the yaw limits
    ``yaw`` ``[W, B]`` (default: none, the raw yaw) and a moving average over
    ``n_avg`` ticks, not started."""
    lim = np.concatenate([np.asarray(limits, dtype=float)[:4], np.asarray(yaw, dtype=float)])
    return ShaperState(lim, np.zeros(9), np.zeros((max(1, int(n_avg)), 9)),
                       np.zeros(3, dtype=np.int64), np.zeros(5), np.zeros((4, 9)))


@njit(cache=True, inline='always')
def _group(x, raw, i0, n, V, A, T, work):
    """Shape the axes ``i0 .. i0 + n - 1`` (the horizontal pair or z) of one tick.

    ``x`` (9,) the shaped state predicted to this tick (``[p, v]`` in 0:6), ``raw``
    (9,) ``[p, v, a]``; writes the shaped acceleration into ``x[6 + i0 + j]``; an
    axis group without a limit (``A`` not finite or <= 0) takes the raw reference;
    ``work`` (2, >= 3) scratch."""
    if not (A > 0.0 and A < math.inf):
        for j in range(n):
            for m in (0, 3, 6):
                x[m + i0 + j] = raw[m + i0 + j]
        return
    d = 0.0
    for j in range(n):
        e = x[i0 + j] - raw[i0 + j]
        d += e * e
    d = math.sqrt(d)
    # unit vector toward the target, speed toward it u, velocity across it
    u = 0.0
    dirn, acc = work[0], work[1]
    for j in range(n):
        dirn[j] = 0.0
    if d > 0.0:
        for j in range(n):
            dirn[j] = (raw[i0 + j] - x[i0 + j]) / d
            u += (x[3 + i0 + j] - raw[3 + i0 + j]) * dirn[j]
    # the two-tick stop at the target (a1 then a2), where both are within A; else
    # the speed after this tick on the braking curve
    a1 = (d - 1.5 * u * T) / (T * T)
    a2 = -u / T - a1
    if abs(a1) <= A and abs(a2) <= A:
        w = u + a1 * T
    else:
        arg = A * A * T * T / 4.0 + 2.0 * A * (d - u * T / 2.0)
        if arg >= 0.0:
            w = -A * T / 2.0 + math.sqrt(arg)
        else:
            w = -A * T / 2.0 - math.sqrt(-arg)
    if V > 0.0 and w > V:
        w = V
    norm = 0.0
    for j in range(n):
        ev = x[3 + i0 + j] - raw[3 + i0 + j]
        across = ev - u * dirn[j]
        acc[j] = raw[6 + i0 + j] + ((w - u) * dirn[j] - across) / T
        norm += acc[j] * acc[j]
    norm = math.sqrt(norm)
    k = A / norm if norm > A else 1.0
    for j in range(n):
        x[6 + i0 + j] = k * acc[j]


@njit(cache=True, inline='always')
def _feasible(raw, lim):
    """True when the raw reference's speeds and accelerations are within ``lim``."""
    vxy = math.sqrt(raw[3] * raw[3] + raw[4] * raw[4])
    axy = math.sqrt(raw[6] * raw[6] + raw[7] * raw[7])
    for val, L in ((vxy, lim[0]), (abs(raw[5]), lim[1]), (axy, lim[2]), (abs(raw[8]), lim[3])):
        if L > 0.0 and val > L * (1.0 + 1e-9):
            return False
    return True


@njit(cache=True, inline='always')
def _hold(s, raw, out):
    """Locked: the shaped reference is the raw one (state, average window, output)."""
    for i in range(9):
        s.x[i] = raw[i]
        out[i] = raw[i]
        for r in range(s.buf.shape[0]):
            s.buf[r, i] = raw[i]


@njit(cache=True, inline='always')
def _wrap(a):
    """An angle (rad) wrapped to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@njit(cache=True, inline='always')
def yaw_step(s, T, raw_yaw):
    """One tick of period ``T`` (s) of the yaw profile ``s.yaw`` toward ``raw_yaw``
    (rad); returns the shaped yaw (rad): the raw one while locked (module docstring)."""
    y = s.yaw
    W, B = s.lim[4], s.lim[5]
    if not (B > 0.0 and B < math.inf):
        return raw_yaw
    if s.flag[0] == 0:
        y[0], y[1], y[2], y[3], y[4] = raw_yaw, 0.0, 0.0, raw_yaw, 1.0
        return raw_yaw
    # the raw yaw's rate over the tick and the change of that rate
    r_raw = _wrap(raw_yaw - y[3]) / T
    y[3] = raw_yaw
    if y[4] != 0.0:
        if abs(r_raw) <= W * (1.0 + 1e-9) and abs(r_raw - y[1]) <= B * T * (1.0 + 1e-9):
            y[0], y[1], y[2] = raw_yaw, r_raw, 0.0
            return raw_yaw
        y[4] = 0.0
    # the profile predicted to this tick, then the braking-curve step toward the raw yaw
    yaw = y[0] + T * y[1] + 0.5 * T * T * y[2]
    rate = y[1] + T * y[2]
    tmp, ref = s.work[2], s.work[3]
    for i in range(9):
        tmp[i] = 0.0
        ref[i] = 0.0
    tmp[0], tmp[3] = 0.0, rate
    ref[0], ref[3] = _wrap(raw_yaw - yaw), r_raw
    _group(tmp, ref, 0, 1, W, B, T, s.work)
    y[0], y[1], y[2] = _wrap(yaw), rate, tmp[6]
    if abs(ref[0]) <= TOL_LOCK and abs(rate - r_raw) <= TOL_LOCK:
        y[0], y[1], y[2], y[4] = raw_yaw, r_raw, 0.0, 1.0
        return raw_yaw
    return y[0]


@njit(cache=True, inline='always')
def shape_step(s, T, raw, out):
    """One tick of period ``T`` (s): ``raw`` (>= 9,) ``[p, v, a]`` world (m, m/s,
    m/s^2) into the shaped ``out`` (>= 9,) (module docstring); ``s`` a
    :class:`ShaperState`, updated. Entry 9 of ``raw`` (the yaw, rad) goes through
    :func:`yaw_step` when both have it; entries past it are copied."""
    x, buf = s.x, s.buf
    n = buf.shape[0]
    for i in range(9, min(raw.shape[0], out.shape[0])):
        out[i] = raw[i]
    if raw.shape[0] > 9 and out.shape[0] > 9:
        out[9] = yaw_step(s, T, raw[9])
    if s.flag[0] == 0:
        s.flag[0] = 1
        s.flag[1] = 1
        _hold(s, raw, out)
        return
    # the shaped state predicted to this tick
    for i in range(3):
        x[i] += T * x[3 + i] + 0.5 * T * T * x[6 + i]
        x[3 + i] += T * x[6 + i]
    dp = 0.0
    dv = 0.0
    for i in range(3):
        dp = max(dp, abs(raw[i] - x[i]))
        dv = max(dv, abs(raw[3 + i] - x[3 + i]))
    feasible = _feasible(raw, s.lim)
    if s.flag[1] != 0:
        if dp <= TOL_P and dv <= TOL_V and feasible:
            _hold(s, raw, out)
            return
        s.flag[1] = 0
    _group(x, raw, 0, 2, s.lim[0], s.lim[2], T, s.work)
    _group(x, raw, 2, 1, s.lim[1], s.lim[3], T, s.work)
    # the moving average of the last n ticks
    j = s.flag[2]
    for i in range(9):
        buf[j, i] = x[i]
    s.flag[2] = (j + 1) % n
    err = 0.0
    for i in range(9):
        acc = 0.0
        for r in range(n):
            acc += buf[r, i]
        out[i] = acc / n
        if i < 6:
            err = max(err, abs(out[i] - raw[i]), abs(x[i] - raw[i]))
    if err <= TOL_LOCK and feasible:
        s.flag[1] = 1
        _hold(s, raw, out)
