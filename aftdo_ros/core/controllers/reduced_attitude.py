"""Reduced-attitude fault-tolerant mode: fly on three (or two opposing) rotors, yaw given up.

Scheme (documented choice): Mueller and D'Andrea's relaxed hover (ICRA 2014,
IJRR 2016) with an LQR of its body-frame linearisation, the AFTDO's torque
estimate in the place of Sun et al.'s (T-RO 2020) INDI increment.

- The vehicle spins about a *primary axis* ``n_B`` (fixed in the body); its yaw
  is not controlled. The controller steers the world direction of ``n_B``
  towards the desired force direction ``n_des`` of the position loop and sets
  the collective thrust so that its component along ``n_des`` is the demanded
  one (``f = f_des / ((h . n_B) n_B,z)``). Position control continues through
  ``n_des`` (``PositionStage`` tilts from the reference yaw in this mode). When
  the tilt limit below clips ``n_des`` to ``n_cmd``, ``f_des`` is replaced by
  ``f_des n_des,z / n_cmd,z``: the vertical part of the demand is kept and only
  its horizontal excess dropped (keeping the magnitude would climb and hold
  the pair at ``omega_max``).
- Rotors: the failed rotor(s) are commanded to zero. With one rotor lost, the
  *opposite* rotor is kept partly on: in the steady spin it carries
  ``F_opp`` (3.75 N of 19.62 N in the realistic preset) so that the pair
  orthogonal to the lost arm runs below its limit (87 % of ``omega_max``), it
  lowers the spin and gives a (one-sided) second torque axis. While the
  vehicle spins up it can carry almost nothing, so the pair alone holds the
  weight then: the vehicle needs ``2 F_max > m g`` (realistic preset: 21.57 N
  = 1.10 m g, docs/motor_loss.md#vehicle-parameters). Its constant torque is
  balanced by the gyroscopic torque of the spinning body, which tilts ``n_B``
  away from body z (trim, :func:`relaxed_trim`); ``F_opp`` is the largest thrust (up to
  ``opp_max_frac m g``) whose trim tilt is at most ``eps_max``
  (:func:`opposite_thrust`): at low spin (just after the fault) almost none.
- Law: discrete LQR (zero-order hold at the control period) on the
  linearisation at the measured spin ``r``: state body rates minus ``r n_B``
  (3), the error of ``h = R^T n_des`` in the plane orthogonal to ``n_B`` (2),
  the roll and pitch torques through the first-order motor lag (2); inputs the
  commanded roll and pitch torques (``gain_step`` bins of ``r``, cached). The
  model has the body and rotor gyroscopic terms and the drag; the trim torque
  is ``(r n_B) x I (r n_B) - tau_d`` with ``tau_d = I W d_eta`` the body torque
  disturbance from the observer's ``d_hat`` (drag, rotor gyroscopic torque,
  mismatch; ``use_dhat=False`` or no observer: the modelled ``Gamma - K_r w``).
  While the vehicle spins up, the torque along the opposite rotor's axis (one-sided,
  about none then) costs ``opp_torque_weight`` times more in the design, so the swing
  about it is braked by the pair's torque through the rotor momentum.
- Scheduling on the spin (``r_spun``, 4 to 8 rad/s, reached about 0.7 and
  1.5 s after the fault): while the vehicle spins up (little gyroscopic
  stiffness) the pointing weight is ``q_s`` and the commanded tilt at most
  ``tilt_max_deg`` (20 deg: enough to hold the position against the wind);
  once it spins, ``q_s_spun`` and ``tilt_max_spun_deg``.
- Vertical priority (``vertical_priority``): the tilt limit is also at most the
  tilt at which the thrust the rotors can give (:meth:`thrust_available`: the
  rotors other than the opposite one at ``F_max`` plus the opposite rotor's trim
  thrust, along ``n_B``) still holds the vertical demand, capped at the hover
  demand ``f_hover`` (the position loop's vertical demand at the switch) raised by
  the sink reserve of the climb-back cap below while the vehicle sinks
  (``tilt_sink``: a sink faster than ``tilt_sink_deadband_m_s`` is stopped before
  the position loop may tilt the thrust away from the vertical, and any sink once
  some rotor has been at ``F_max`` for ``tilt_sink_sat_s`` in a row), and at least
  ``tilt_min_deg``; the limit moves by at most ``tilt_rate_deg_s``. While the pair
  is thrust-limited (spin-up) the horizontal part of the demand is dropped first.
  Climb-back reserve
  (``climb_reserve``): the vertical demand is at most
  ``(1 + climb_frac + sink_gain_s_m max(0, -v_z)) f_hover``: a sink is stopped at
  full thrust, the altitude is then regained at ``climb_frac g`` with the pair
  below its limit (docs/motor_loss.md#every-rotor-issue-21).
- Allocation: ``F_S = A^+ [f; tau_x; tau_y]`` over the remaining rotors ``S``
  (``A`` = rows 0..2 of ``B``, pseudo-inverse for two rotors, whose LQR is
  designed for the torque ``A_xy A^+`` they can realise, the roll torque
  alone for the '+' pair (2, 4), with ``PAIR_GAINS``); the collective
  ``f`` is moved inside the interval where every rotor stays in
  ``[0, F_max]`` (torque before thrust), then clipped.

Steady spin rate (one rotor lost, motor 1 in the '+' layout, the realistic
preset): the yaw torque of the remaining rotors is balanced by the rotational
drag, ``K_r,z r = c (F2 + F4 - F3)`` (the spins' signs: motors 2, 4 CW push
+z, motor 3 CCW -z), with ``F2 + F4 + F3 = m g / n_z``. ``c = 0.016 m``,
``m g = 19.62 N``, ``K_r,z = 0.014 N m s``: with the opposite rotor off
``r = c m g / K_r,z = 22.4 rad/s`` (upper bound, also the two-opposing case);
with the trim policy (``eps_max = 0.25 rad``) :func:`relaxed_hover` solves
the balance: ``r = 14.54 rad/s``, ``F_opp = 3.75 N``, the pair at 8.24 N each,
and the primary axis tilted from body z by
``eps = atan(|(p, q)| / r) ~ l F_opp / (r (r (Iz - Ix) + I_r Omega_r))
= 0.245 rad`` (14.0 deg; body rates ``(-3.64, 0.03, 14.54)`` rad/s). At that
point the plant's ODE has ``w' = 0`` and ``z'' = 0``
(``test_relaxed_hover_is_an_equilibrium_of_the_plant``); the closed loop of
scenario A spins at 14.4 rad/s with the tilt within 10 %
(``test_steady_spin_rate_is_the_closed_loop_one``).
"""
import math

import numpy as np

from aftdo_ros.core.controllers.spin_trim import opposite, opposite_thrust, relaxed_trim
from aftdo_ros.core.plant.rotors import allocation_matrix
from aftdo_ros.core.rotation import euler_torque_py, euler_xyzw_py

DEFAULT_GAINS = {'q_w': 30.0, 'q_s': 100.0, 'q_s_spun': 1000.0, 'r_u': 10.0,
                 'gain_step': 0.25, 'r_spun': (4.0, 8.0), 'eps_max': 0.25,
                 'opp_max_frac': 0.25, 'thrust_dir_min': 0.5, 'tilt_max_deg': 20.0,
                 'tilt_max_spun_deg': 25.0, 'n_filter_s': 0.0, 'use_dhat': True,
                 'tau_d_filter_s': 0.0, 'vertical_priority': True, 'tilt_min_deg': 5.0,
                 'thrust_avail_frac': 1.0, 'climb_frac': 0.02, 'tilt_climb_frac': 0.0,
                 'tilt_sink': True, 'tilt_rate_deg_s': 40.0, 'climb_reserve': True,
                 'sink_gain_s_m': 1.0, 'margin_trim': False, 'thrust_priority': False,
                 'tilt_sink_deadband_m_s': 0.2, 'tilt_sink_sat_s': 1.0,
                 'opp_torque_weight': 100.0}

#: Overrides of ``DEFAULT_GAINS`` when two rotors remain (two opposing lost): one torque
#: axis only, so a stiffer pointing loop and cheaper torque; the pair runs at 95 % of
#: ``omega_max`` in hover (realistic preset), so the tilt stays within 10 deg.
#: Measured, motor_loss_opposing seed 1 with noise: horizontal error from t_f + 3 s
#: 0.03 m (7.7 m with the one-rotor gains, 1.2 m with only the tilt limit).
PAIR_GAINS = {'q_s': 1000.0, 'q_s_spun': 10000.0, 'r_u': 3.0, 'tilt_max_deg': 10.0,
              'tilt_max_spun_deg': 10.0}


def _skew(v) -> np.ndarray:
    """Cross-product matrix: ``_skew(a) @ b = a x b``."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _perp_basis(n) -> np.ndarray:
    """Two unit vectors (3, 2) orthogonal to the unit vector ``n`` (and to each other)."""
    e1 = np.array([1.0, 0.0, 0.0]) - n[0] * np.asarray(n, dtype=float)
    e1 /= math.sqrt(float(e1 @ e1))
    return np.column_stack([e1, np.cross(n, e1)])


def recoverable(failed) -> tuple:
    """``(ok, reason)``: can the reduced-attitude mode hold a relaxed hover without ``failed``?

    One rotor or two opposing rotors: yes in principle (the remaining rotors'
    yaw torque spins the vehicle and the spin's gyroscopic stiffness balances
    the tilting torques). Two adjacent rotors: no. The two rotors left spin in
    opposite directions, so their yaw torque is the *difference* of their
    drags (at most ``c F_max``, 0.16 N m in the realistic preset: a spin of at
    most ``c F_max / K_r,z``), while their thrust acts off the centre of mass
    (``l / sqrt2`` from it, ~3.4 N m at ``m g``) and would need a gyroscopic
    stiffness ``r^2 |Iz - Ix|`` two orders of magnitude above what that spin
    gives. Three rotors lost: no thrust to hover.
    """
    failed = sorted({int(m) for m in failed})
    if len(failed) == 1:
        return True, 'one rotor lost: relaxed hover, yaw given up'
    if len(failed) == 2 and failed[1] - failed[0] == 2:
        return True, 'two opposing rotors lost: relaxed hover, yaw given up'
    if len(failed) == 2:
        return False, ('two adjacent rotors lost: no relaxed hover (the two rotors left '
                       'spin opposite ways and their thrust torque cannot be balanced)')
    return False, f'{len(failed)} rotors lost: not enough thrust'


def relaxed_hover(params, failed=(1,), eps_max: float | None = None,
                  opp_max_frac: float | None = None) -> dict:
    """Steady relaxed hover of the mode (closed form): spin, primary axis, rotor thrusts.

    Fixed point of the yaw balance ``K_r,z r = -sum s_i c F_i`` with the trim
    policy of :func:`opposite_thrust` (the controller's), the remaining pair
    sharing ``m g / n_z - F_opp`` equally (no roll torque from the pair) and
    the rotor momentum of those speeds; ``failed`` are the lost motors (1..4).
    At the fixed point the body rates ``w = (p, q, r)`` of :func:`relaxed_trim`
    make every body torque balance (``w x I w = tau + Gamma - K_r w``, so
    ``w' = 0``) and the thrust along the primary axis ``n_B = w / |w|``
    carries the weight (``f n_B,z = m g``); the test checks both on the
    plant's own ODE.

    Returns a dict: ``spin`` (rad/s, body z rate ``r``, signed: positive for
    motor 1 or 3 lost, negative for 2 or 4), ``rates`` (3,) body rad/s,
    ``n_B`` (3,) body unit (``+-w / |w|``, the one with ``n_B,z > 0``: the
    thrust side), ``tilt`` (rad, angle of ``n_B`` from body z:
    the primary axis tilt), ``f_opp`` (N, opposite rotor; 0 with two opposing
    rotors lost, then ``r = c m g / K_r,z``), ``thrusts`` (4,) N and
    ``speeds`` (4,) rad/s.
    """
    eps_max = DEFAULT_GAINS['eps_max'] if eps_max is None else eps_max
    opp_max_frac = DEFAULT_GAINS['opp_max_frac'] if opp_max_frac is None else opp_max_frac
    from scipy.optimize import brentq    # lazy: slow import, only after a motor loss
    B = allocation_matrix(params)
    kz = float(params.drag_rotational[2])
    W = float(params.weight)
    failed = [int(m) for m in failed]
    opp = opposite(failed[0]) if len(failed) == 1 else None
    rest = [i for i in range(4) if i + 1 not in failed and (opp is None or i + 1 != opp)]

    def thrusts(r):
        F = np.zeros(4)
        F[rest] = W / len(rest)
        f_opp, n_B = 0.0, np.array([0.0, 0.0, 1.0])
        for _ in range(50):     # rotor momentum of the trim speeds (a small correction)
            if opp is None:
                break
            h_rot = float(params.rotor_inertia) * float(
                params.spin_array @ np.sqrt(F / float(params.k_f)))
            f_opp, n_B = opposite_thrust(params, r, opp, h_rot, eps_max, opp_max_frac * W)
            F_new = F.copy()
            F_new[rest] = (W / float(n_B[2]) - f_opp) / len(rest)
            F_new[opp - 1] = f_opp
            done = float(np.abs(F_new - F).max()) < 1e-13
            F = F_new
            if done:
                break
        return F, f_opp, n_B

    r_hi = 2.0 * float(params.c) * W / kz
    sgn = 1.0 if float(B[3] @ thrusts(1e-3)[0]) >= 0.0 else -1.0    # spin direction
    r = sgn * float(brentq(lambda a: a - sgn * float(B[3] @ thrusts(sgn * a)[0]) / kz,
                           1e-3, r_hi))
    F, f_opp, n_B = thrusts(r)
    speeds = np.sqrt(F / float(params.k_f))
    h_rot = float(params.rotor_inertia) * float(params.spin_array @ speeds)
    pq = relaxed_trim(params, r, (B[1:3] @ F), h_rot) if opp is not None else np.zeros(2)
    rates = np.array([pq[0], pq[1], r])
    return {'spin': r, 'rates': rates, 'n_B': n_B,
            'tilt': float(math.acos(min(1.0, float(n_B[2])))), 'f_opp': float(f_opp),
            'thrusts': F, 'speeds': speeds}


def steady_spin_rate(params, failed=(1,), eps_max: float | None = None,
                     opp_max_frac: float | None = None) -> tuple:
    """Expected steady spin rate (rad/s) and opposite-rotor thrust (N) in hover.

    ``(r, F_opp)`` of :func:`relaxed_hover` (the closed-form fixed point).
    """
    h = relaxed_hover(params, failed, eps_max, opp_max_frac)
    return h['spin'], h['f_opp']


class ReducedAttitudeController:
    """Reduced-attitude controller over the rotors that remain (module docstring).

    Parameters
    ----------
    params : VehicleParams
    failed : sequence of int
        Lost motors (1..4).
    gains : dict, optional
        Overrides of ``DEFAULT_GAINS`` (and of ``PAIR_GAINS`` with two rotors lost):
        LQR weights ``q_w`` (rates), ``q_s`` and ``q_s_spun`` (pointing error,
        spinning up / spun), ``r_u`` (torques);
        ``gain_step`` (rad/s), ``r_spun`` (rad/s, the two spins of the schedule),
        ``eps_max`` (rad), ``opp_max_frac`` (fraction of ``m g``),
        ``thrust_dir_min`` (lowest ``(h . n_B) n_B,z`` used to scale the thrust),
        ``tilt_max_deg`` and ``tilt_max_spun_deg`` (deg), ``n_filter_s`` (s,
        low-pass on ``n_des``, 0 off), ``use_dhat`` (bool), ``tau_d_filter_s``
        (s, low-pass on the torque estimate, 0 off); vertical priority:
        ``vertical_priority`` (bool), ``tilt_min_deg`` (deg), ``thrust_avail_frac``
        (fraction of :meth:`thrust_available`), ``tilt_climb_frac`` (fraction of
        ``f_hover`` above it reserved by the tilt limit), ``tilt_sink`` (bool: the
        reserve raised while sinking, as the climb cap), ``tilt_sink_deadband_m_s``
        (m/s of sink the tilt limit does not count), ``tilt_sink_sat_s`` (s at
        ``F_max`` after which it counts the whole sink), ``tilt_rate_deg_s``
        (deg/s, 0 off); climb-back reserve: ``climb_reserve`` (bool),
        ``climb_frac`` (fraction of ``f_hover``), ``sink_gain_s_m`` (fraction of
        ``f_hover`` per m/s of sink); ``opp_torque_weight`` (factor on ``r_u`` along
        the opposite rotor's torque axis while spinning up, 1: off;
        docs/motor_loss.md#which-runs-920-rads-loses-and-what-decides-them).
    """

    def __init__(self, params, failed, gains: dict | None = None) -> None:
        self.failed = sorted({int(m) for m in failed})
        g = dict(DEFAULT_GAINS)
        if len(self.failed) == 2:
            g.update(PAIR_GAINS)
        g.update(gains or {})
        self.gains = g
        self.params = params
        self.B = allocation_matrix(params)
        self.keep = [i for i in range(4) if i + 1 not in self.failed]
        self.A = self.B[0:3, self.keep]
        self.P = np.linalg.pinv(self.A)
        self.T_real = (np.eye(2) if len(self.keep) >= 3
                       else self.A[1:3] @ self.P[:, 1:3])
        self.opp = opposite(self.failed[0]) if len(self.failed) == 1 else None
        self.I = np.asarray(params.inertia, dtype=float)  # noqa: E741 (inertia)
        self.Kr = np.asarray(params.drag_rotational, dtype=float)
        self.k_f = float(params.k_f)
        self.f_max = float(params.k_f) * float(params.omega_max) ** 2
        self.Ir = float(params.rotor_inertia)
        self.spin = np.asarray(params.spin_array, dtype=float)
        self.l_arm = float(params.arm_length)
        self.dI = abs(self.I[2] - self.I[0])
        self.W = float(params.weight)
        self.omega_prev = np.full(4, float(params.hover_speed))
        self.n_B = np.array([0.0, 0.0, 1.0])
        self.out = np.zeros(4)
        self.last = {}
        self.tau_m = float(params.motor_time_constant)
        self.tau_a = np.zeros(2)
        self._gains = {}
        self.f_opp = 0.0
        self.n_filt = None
        self.tau_d_f = None
        self.f_hover = None
        self.tilt_lim = None
        self.t_sat = 0.0

    def _primary_axis(self, r: float) -> np.ndarray:
        """Primary axis ``n_B`` (body, unit) at spin ``r`` (:func:`opposite_thrust`)."""
        self.f_opp = 0.0
        if self.opp is None:
            return np.array([0.0, 0.0, 1.0])
        h_rot = self.Ir * float(self.spin @ self.omega_prev)
        n_full = len(self.keep) - 1
        f_full = n_full * self.f_max if self.gains['margin_trim'] else 0.0
        self.f_opp, n_B = opposite_thrust(self.params, r, self.opp, h_rot,
                                          self.gains['eps_max'],
                                          self.gains['opp_max_frac'] * self.W, f_full)
        return n_B

    def _spun(self, r: float) -> float:
        """0 below ``r_spun[0]``, 1 above ``r_spun[1]`` (rad/s), linear between."""
        r0, r1 = self.gains['r_spun']
        return min(1.0, max(0.0, (abs(r) - r0) / (r1 - r0)))

    def thrust_available(self, n_B: np.ndarray) -> float:
        """Thrust (N, nominal model) the remaining rotors can put along ``n_B`` (body unit).

        The rotors other than the opposite one at ``F_max`` plus the opposite
        rotor's trim thrust ``f_opp``, times ``n_B,z`` (the part of the body-z
        thrust along the primary axis) and ``thrust_avail_frac``.
        """
        n_full = len(self.keep) - (0 if self.opp is None else 1)
        return (n_full * self.f_max + self.f_opp) * float(n_B[2]) * self.gains['thrust_avail_frac']

    def _vertical_cap(self, vz: float, frac: float) -> float:
        """Vertical force (N) the mode asks for at most: ``(1 + frac) f_hover``, raised by
        ``sink_gain_s_m`` per m/s of sink while ``vz`` (m/s, world) is negative (only
        while ``tilt_sink`` for the tilt limit)."""
        g = self.gains
        return (1.0 + frac + g['sink_gain_s_m'] * max(0.0, -vz)) * self.f_hover

    def sink_deadband(self) -> float:
        """Sink (m/s) the tilt limit does not count: ``tilt_sink_deadband_m_s``, 0 once
        some rotor has been commanded to ``F_max`` for ``tilt_sink_sat_s`` (s) in a row
        (``t_sat``: then the pair is at its limit and the 2 s loss rule leaves no time
        for the position loop's tilt; the whole sink is stopped first)."""
        g = self.gains
        return 0.0 if self.t_sat >= g['tilt_sink_sat_s'] else g['tilt_sink_deadband_m_s']

    def _shape_direction(self, dt: float, n_des: np.ndarray, r: float,
                         f_des: float = 0.0, f_avail: float = 0.0,
                         vz: float = 0.0) -> np.ndarray:
        """Tilt-limit and low-pass (``n_filter_s``) the desired direction.

        The tilt limit is ``tilt_max_deg`` while the vehicle spins up (little
        gyroscopic stiffness) and ``tilt_max_spun_deg`` once it spins (``r_spun``).
        With ``vertical_priority`` it is also at most the tilt at which the thrust
        ``f_avail`` (N, :meth:`thrust_available`) still gives the demanded vertical
        force ``f_des n_des,z`` (N), and at least ``tilt_min_deg``: when the rotors
        cannot give both, the vertical part wins and the horizontal part is dropped.
        """
        g = self.gains
        tilt = g['tilt_max_deg'] + (g['tilt_max_spun_deg'] - g['tilt_max_deg']) * self._spun(r)
        nz_des = float(n_des[2]) / math.sqrt(float(n_des @ n_des))
        if self.f_hover is None:
            self.f_hover = min(max(f_des * nz_des, 0.8 * self.W), 1.2 * self.W)
        if g['vertical_priority'] and f_avail > 0.0 and f_des > 0.0 and nz_des > 0.0:
            f_z = min(f_des * nz_des, self._vertical_cap(vz, g['tilt_climb_frac']))
            ratio = min(1.0, f_z / f_avail)
            tilt = min(tilt, max(g['tilt_min_deg'], math.degrees(math.acos(ratio))))
        if self.tilt_lim is not None and g['tilt_rate_deg_s'] > 0.0:
            step = g['tilt_rate_deg_s'] * dt
            tilt = min(max(tilt, self.tilt_lim - step), self.tilt_lim + step)
        self.tilt_lim = tilt
        c = math.cos(math.radians(tilt))
        n = n_des / math.sqrt(float(n_des @ n_des))
        if n[2] < c:
            hxy = math.hypot(n[0], n[1])
            s_ = math.sqrt(1.0 - c * c)
            n = np.array([n[0] / hxy * s_, n[1] / hxy * s_, c]) if hxy > 1e-9 else n
        if self.n_filt is None or g['n_filter_s'] <= 0.0:
            self.n_filt = n
        else:
            a = 1.0 - math.exp(-dt / g['n_filter_s'])
            self.n_filt = self.n_filt + a * (n - self.n_filt)
            self.n_filt /= math.sqrt(float(self.n_filt @ self.n_filt))
        return self.n_filt

    def _gain(self, dt: float, r: float, n_B: np.ndarray, h_rot: float) -> np.ndarray:
        """Discrete LQR gain (2, 7) at spin ``r`` (cached per ``gain_step`` of ``r``)."""
        key = int(round(r / self.gains['gain_step']))
        K = self._gains.get(key)
        if K is not None:
            return K
        from scipy.linalg import expm, solve_discrete_are    # lazy: slow, mode only
        rq = key * self.gains['gain_step']
        I = self.I  # noqa: E741 (inertia)
        wb = rq * n_B
        A = np.zeros((7, 7))
        Bm = np.zeros((7, 2))
        A[0:3, 0:3] = (_skew(I * wb) - _skew(wb) @ np.diag(I)
                       + _skew(np.array([0.0, 0.0, h_rot])) - np.diag(self.Kr)) / I[:, None]
        # the spin rate is not controlled (no yaw torque input): keep its mode strictly
        # stable in the design model, else the Riccati equation has no solution when
        # the yaw drag is zero (paper preset)
        A[2, 2] = min(A[2, 2], -1e-2)
        A[0, 5] = 1.0 / I[0]
        A[1, 6] = 1.0 / I[1]
        E = _perp_basis(n_B)
        A[3:5, 0:3] = E.T @ _skew(n_B)
        A[3:5, 3:5] = -E.T @ _skew(wb) @ E
        tm = max(self.tau_m, 1e-3)
        A[5:7, 5:7] = -np.eye(2) / tm
        # the torque the allocation can realise from a commanded (tau_x, tau_y): the
        # identity with three rotors, a projector with two (the pair (2, 4) of the '+'
        # layout has no pitch torque); designing for a torque the rotors cannot give
        # made the two-rotor loop spiral out in position
        Bm[5:7, :] = self.T_real / tm
        M = np.zeros((9, 9))
        M[0:7, 0:7] = A * dt
        M[0:7, 7:9] = Bm * dt
        Md = expm(M)
        Ad, Bd = Md[0:7, 0:7], Md[0:7, 7:9]
        g = self.gains
        q_s = g['q_s'] + (g['q_s_spun'] - g['q_s']) * self._spun(rq)
        Q = np.diag([g['q_w'], g['q_w'], 1e-4, q_s, q_s, 0.0, 0.0])
        Rm = np.eye(2) * g['r_u']
        if self.opp is not None and g['opp_torque_weight'] != 1.0:
            # the opposite rotor's torque axis (one-sided, almost none while spinning up):
            # a heavier weight there makes the design brake the swing about it through
            # the pair's torque and the gyroscopic coupling instead
            b = self.B[1:3, self.opp - 1] / math.hypot(*self.B[1:3, self.opp - 1])
            k = 1.0 + (g['opp_torque_weight'] - 1.0) * (1.0 - self._spun(rq))
            Rm = Rm + g['r_u'] * (k - 1.0) * np.outer(b, b)
        try:
            P = solve_discrete_are(Ad, Bd, Q, Rm)
        except (np.linalg.LinAlgError, ValueError):
            # no stabilising solution at this spin (e.g. where the gyroscopic stiffness
            # vanishes): keep the gain of the nearest spin computed so far
            near = min(self._gains, key=lambda k: abs(k - key), default=None)
            return self._gains[near] if near is not None else np.zeros((2, 7))
        K = np.linalg.solve(Rm + Bd.T @ P @ Bd, Bd.T @ P @ Ad)
        self._gains[key] = K
        return K

    def update(self, dt: float, y: np.ndarray, d_hat, n_des, f_des: float) -> np.ndarray:
        """Rotor speed commands (4,) rad/s.

        Parameters
        ----------
        dt : float
            Control period (s).
        y : (13,) measured state.
        d_hat : (6,) or None
            Observer estimate (Euler rad/s^2 in 3..5 used).
        n_des : (3,) desired force direction (world, unit).
        f_des : float
            Demanded force along ``n_des`` (N).
        """
        qx, qy, qz, qw = (float(v) for v in y[6:10])
        R = np.array([
            [1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qz * qw), 2 * (qx * qz + qy * qw)],
            [2 * (qx * qy + qz * qw), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qx * qw)],
            [2 * (qx * qz - qy * qw), 2 * (qy * qz + qx * qw), 1 - 2 * (qx * qx + qy * qy)]])
        w = np.asarray(y[10:13], dtype=float)
        r = float(w[2])
        n_B = self._primary_axis(r)
        self.n_B = n_B
        vz = float(y[5])
        n_cmd = self._shape_direction(dt, np.asarray(n_des, dtype=float), r, float(f_des),
                                      self.thrust_available(n_B),
                                      min(0.0, vz + self.sink_deadband())
                                      if self.gains['tilt_sink'] else 0.0)
        h = R.T @ n_cmd
        h_rot = self.Ir * float(self.spin @ self.omega_prev)
        if d_hat is not None and self.gains['use_dhat']:
            d = np.asarray(d_hat, dtype=float)
            phi, th, _ = euler_xyzw_py(qx, qy, qz, qw)
            tau_d = np.array(euler_torque_py(phi, th, *self.I, d[3], d[4], d[5]))
        else:
            tau_d = -np.cross(w, np.array([0.0, 0.0, h_rot])) - self.Kr * w
        ts = self.gains['tau_d_filter_s']
        if self.tau_d_f is None or ts <= 0.0:
            self.tau_d_f = tau_d
        else:
            self.tau_d_f = self.tau_d_f + (1.0 - math.exp(-dt / ts)) * (tau_d - self.tau_d_f)
        tau_d = self.tau_d_f
        wb = r * n_B
        tau_bar = (np.cross(wb, self.I * wb) - tau_d)[0:2]
        E = _perp_basis(n_B)
        x = np.concatenate([w - wb, E.T @ (h - n_B), self.tau_a - tau_bar])
        K = self._gain(dt, r, n_B, h_rot)
        u = tau_bar - K @ x
        # the tilt limit drops the horizontal excess of the demanded force, not its
        # vertical part: the force along n_cmd is the one with the demanded vertical
        # component (keeping the magnitude f_des would climb and saturate the pair)
        n_d = np.asarray(n_des, dtype=float)
        n_d_z = float(n_d[2]) / math.sqrt(float(n_d @ n_d))
        f_cmd = (float(f_des) * n_d_z / float(n_cmd[2])
                 if n_d_z > 0.0 and n_cmd[2] > n_d_z else float(f_des))
        g = self.gains
        if g['climb_reserve'] and n_cmd[2] > 0.0:
            # climb back with a thrust reserve: the vertical demand at most
            # (1 + climb_frac) f_hover, raised while sinking (full thrust to stop a sink)
            f_cmd = min(f_cmd, self._vertical_cap(vz, g['climb_frac']) / float(n_cmd[2]))
        f = f_cmd / max(float(h @ n_B) * float(n_B[2]), self.gains['thrust_dir_min'])
        F = self._allocate(f, u[0], u[1])
        self.t_sat = self.t_sat + dt if float(F.max()) >= self.f_max * (1.0 - 1e-9) else 0.0
        tau_real = (self.B[1:3, self.keep] @ F)
        self.tau_a += (1.0 - math.exp(-dt / max(self.tau_m, 1e-3))) * (tau_real - self.tau_a)
        omega = np.zeros(4)
        omega[self.keep] = np.sqrt(F / self.k_f)
        self.omega_prev = omega
        self.last = {'n_B': n_B.copy(), 'h': h, 'spin': r, 'f': f}
        return omega

    def _interval(self, a: np.ndarray, b: np.ndarray) -> tuple:
        """Collective interval ``(lo, hi)`` (N) in which every ``a + b f`` is in ``[0, F_max]``."""
        lo, hi = -math.inf, math.inf
        for ai, bi in zip(a, b):
            if abs(bi) < 1e-9:
                continue
            f1, f2 = (0.0 - ai) / bi, (self.f_max - ai) / bi
            lo, hi = max(lo, min(f1, f2)), min(hi, max(f1, f2))
        return lo, hi

    def _allocate(self, f: float, tx: float, ty: float) -> np.ndarray:
        """Thrusts (N) of the remaining rotors; torque before thrust, then clipped.

        With ``thrust_priority`` a collective above the interval the full torque
        allows keeps its value and the torque is scaled down instead (by the
        largest factor in ``[0, 1]`` that fits, bisection), down to the collective
        the rotors can give with no torque at all.
        """
        a = self.P[:, 1] * tx + self.P[:, 2] * ty
        b = self.P[:, 0]
        lo, hi = self._interval(a, b)
        if self.gains['thrust_priority'] and lo <= hi and f > hi:
            f = min(f, self._interval(0.0 * a, b)[1])
            s_lo, s_hi = 0.0, 1.0
            for _ in range(20):
                s = 0.5 * (s_lo + s_hi)
                if f <= self._interval(s * a, b)[1]:
                    s_lo = s
                else:
                    s_hi = s
            a = s_lo * a
            lo, hi = self._interval(a, b)
        if lo <= hi:
            f = min(max(f, lo), hi)
        else:
            f = 0.5 * (lo + hi)
        return np.clip(a + b * f, 0.0, self.f_max)
