"""Closed forms of the spin with a lost rotor: trim rates, the opposite rotor, the sink bound.

Pure functions of the vehicle parameters (``VehicleParams``: SI units, body
frame FLU with z along the thrust) behind the reduced-attitude mode
(:mod:`aftdo_ros.core.controllers.reduced_attitude`): the body rates at which
a spin balances a tilting torque, the opposite rotor's trim thrust and its
thrust-optimal value with the pair at its limit, and an optimistic bound of
how soon a sink can be stopped after the loss (docs/motor_loss.md).
"""
import math

import numpy as np

from aftdo_ros.core.plant.rotors import allocation_matrix


def opposite(motor: int) -> int:
    """The rotor (1..4) diametrically opposite ``motor`` (same for '+' and 'x')."""
    return (int(motor) - 1 + 2) % 4 + 1


def relaxed_trim(params, r: float, tau_xy, h_rotor: float) -> np.ndarray:
    """Body rates ``(p, q)`` (rad/s) at which the spin ``r`` balances ``tau_xy``.

    Steady rotation (``w' = 0`` in the body) with body torque ``tau_xy`` (N m)
    from the rotors, rotational drag ``K_r`` and the rotor gyroscopic torque
    ``Gamma = -w x (0, 0, h_rotor)`` (``h_rotor = I_r Omega_r``, N m s)::

        0 = tau_x - K_x p - q (r (Iz - Iy) + h_rotor)
        0 = tau_y - K_y q + p (h_rotor + r (Iz - Ix))
    """
    Ix, Iy, Iz = (float(v) for v in params.inertia)
    Kx, Ky = float(params.drag_rotational[0]), float(params.drag_rotational[1])
    M = np.array([[-Kx, -(r * (Iz - Iy) + h_rotor)], [h_rotor + r * (Iz - Ix), -Ky]])
    if abs(np.linalg.det(M)) < 1e-12:
        return np.zeros(2)
    return np.linalg.solve(M, -np.asarray(tau_xy, dtype=float))


def margin_thrust(f_full: float, a: float) -> tuple:
    """Opposite-rotor thrust (N) that maximises the thrust along the primary axis.

    With the other remaining rotors at their limit (``f_full``, N, along body
    z) and the opposite rotor at ``F``, the trim tilts the primary axis by
    ``eps`` with ``tan eps = a F`` (``a``, 1/N: :func:`relaxed_trim`'s rates per
    newton over the spin), so the thrust along it is
    ``T(F) = (f_full + F) / sqrt(1 + a^2 F^2)``. ``dT/dF = 0`` gives the closed form::

        F* = 1 / (f_full a^2),   tan eps* = 1 / (f_full a),   T* = sqrt(f_full^2 + 1 / a^2)

    (``T`` rises up to ``F*`` and falls beyond it). Returns ``(F*, T*)``; ``a`` = 0
    (no tilt per newton): ``(inf, inf)``.
    """
    if a <= 0.0 or f_full <= 0.0:
        return math.inf, math.inf
    return 1.0 / (f_full * a * a), math.sqrt(f_full * f_full + 1.0 / (a * a))


def sink_arrest_time(params, failed: int, v_sink: float, t_start: float,
                     dt: float = 1e-3, t_end: float = 10.0) -> float:
    """Earliest time (s after the loss) a sink can be stopped with the pair at its limit.

    An optimistic bound of the spin-up after motor ``failed`` (1..4) is lost: the
    vehicle sinks at ``v_sink`` (m/s, > 0 down) at ``t_start`` (s after the loss,
    the end of the swing the mode cannot stop); from then on the thrust along the
    primary axis is the best one the trim allows, :func:`margin_thrust`'s
    ``T* = sqrt((2 F_max)^2 + 1 / a(r)^2)`` with the pair at ``F_max`` and the spin
    at its fastest rise (the opposite rotor off, ``Iz r' = +-2 c F_max - K_r,z r``
    from the loss), pointing perfect and no torque demanded. Integrates
    ``m v' = -(T*(r) - m g)`` (explicit Euler, ``dt`` s) until ``v`` = 0. Until
    then the pair is at its limit: a value above the loss rule's 2 s means no
    controller that stops the sink at full thrust avoids the rule. Returns
    ``inf`` when the sink is not stopped by ``t_end``.
    """
    fm = float(params.k_f) * float(params.omega_max) ** 2
    f_full, w_hi = 2.0 * fm, float(params.omega_max)
    opp = opposite(failed)
    pair = [i for i in range(4) if i + 1 not in (failed, opp)]
    h_r = float(params.rotor_inertia) * float(np.asarray(params.spin_array)[pair].sum()) * w_hi
    B = allocation_matrix(params)
    b = B[1:3, opp - 1]
    Iz, kz = float(params.inertia[2]), float(params.drag_rotational[2])
    r_inf = float(B[3, pair].sum()) * fm / kz       # signed: the pair's yaw torque
    t, v = 0.0, float(v_sink)
    while t < t_end:
        if t >= t_start:
            r = r_inf * (1.0 - math.exp(-kz * t / Iz))
            pq = relaxed_trim(params, r, b, h_r) if abs(r) > 1e-3 else np.zeros(2)
            nv = math.sqrt(float(pq @ pq))
            T = margin_thrust(f_full, nv / abs(r))[1] if nv > 1e-12 else f_full
            v -= (min(T, 4.0 * fm) - float(params.weight)) / float(params.mass) * dt
            if v <= 0.0:
                return t
        t += dt
    return math.inf


def opposite_thrust(params, r: float, opp: int, h_rotor: float, eps_max: float,
                    f_cap: float, f_full: float = 0.0) -> tuple:
    """Trim thrust (N) of the opposite rotor and the primary axis ``n_B`` at spin ``r``.

    The largest thrust up to ``f_cap`` whose torque, balanced by the spin
    (:func:`relaxed_trim`), tilts the rotation axis by at most ``eps_max``
    (rad) from body z, and, with ``f_full`` > 0 (N: the other remaining rotors
    at ``F_max``), at most the thrust :func:`margin_thrust` beyond which the
    tilt costs more thrust along the axis than the rotor adds (at low spin the
    gyroscopic stiffness is small and ``eps_max`` alone would tilt the axis for
    almost no thrust). Returns ``(F_opp, n_B (3,) unit, body)``.
    """
    if abs(r) < 1e-3:
        return 0.0, np.array([0.0, 0.0, 1.0])
    v = relaxed_trim(params, r, allocation_matrix(params)[1:3, opp - 1], h_rotor)
    nv = math.sqrt(float(v @ v))
    f_opp = f_cap if nv < 1e-9 else min(f_cap, eps_max * abs(r) / nv)
    if f_full > 0.0 and nv >= 1e-9:
        f_opp = min(f_opp, margin_thrust(f_full, nv / abs(r))[0])
    n = np.array([v[0] * f_opp, v[1] * f_opp, r])
    n /= math.sqrt(float(n @ n))
    return f_opp, (n if n[2] > 0.0 else -n)
