"""Position loop: virtual acceleration -> collective thrust and desired roll/pitch.

The channel law (``laws.py``) gives the commanded world acceleration ``v`` (3,)
(m/s^2, excluding gravity) from the position error. Then (docs/controllers.md#position-loop)::

    v_z + g >= 0.2 g                              (never command free fall)
    |v_xy| <= (v_z + g) tan(tilt_max)             (tilt limit, direction kept)
    f_T     = m |v + g e3|                        (clipped to 4 F_max)
    phi_d   = asin(m (v_x s_psi - v_y c_psi) / f_T)
    theta_d = atan2(v_x c_psi + v_y s_psi, v_z + g)

with ``psi`` the *measured* yaw (so the tilt points the right way in the
world frame even with a yaw error) and the reference yaw as ``psi_d``. In the
reduced-attitude mode (``heading_free``, yaw given up) ``psi = psi_d``, so that
``R(q_d) e3`` is exactly the direction of ``v + g e3``.
``d_hat`` (world m/s^2) enters the laws of the ``aftdo`` and ``adrc`` families.

No family filters its input further: every law runs on the loop's input ``y``
(the shared estimate, docs/estimation.md, or the raw measurement with
``--estimator none``), except ADRC's, which feeds back its ESO states: per axis
``z1, z2`` (``laws.eso_states_step``, state ``pf`` (3, 3) ``[z1, z2,
initialised]``), one step per position tick ``Tp``, predicted with the last
commanded acceleration ``v(k-1)`` plus ``z3 = d_hat`` and corrected on the
position and velocity with the ESO's pole rule at ``w_o``
(docs/controllers.md#adrc).
"""
import math
from typing import NamedTuple

import numpy as np
from numba import njit

from aftdo_ros.core.rotation import euler_to_quat4, euler_xyzw
from .laws import FAM_CODE, channel_law, eso_states_step, gain_array


#: Correction rates (1/s, x y z) of the position loop's model-based estimate in the
#: reduced-attitude mode (``heading_free``): ``p_hat += Tp v_hat + Tp^2 a / 2``, ``v_hat
#: += Tp a`` with ``a`` the last commanded acceleration plus ``d_hat``, each corrected
#: by ``MODE_PF Tp`` times its innovation (docs/motor_loss.md).
MODE_PF = (3.0, 3.0, 15.0)


@njit(cache=True, inline='always')
def position_kernel(fam, dt, y, pr, vr, ar, yaw_ref, dhat, gains, eta_state, integ,
                    mass, g, tan_tilt, fT_max, out, pf, work, heading_free=False):
    """One position-loop step. ``out`` (8,) <- ``[q_d(4), f_T, v(3)]``; ``pf`` (3, 3)
    ADRC's ESO states ``[z1 (m), z2 (m/s), initialised]`` per axis (others: unused);
    ``work`` (3, 3) scratch."""
    e, ed, v = work[0], work[1], work[2]
    for i in range(3):
        pm = y[i]
        vm = y[3 + i]
        if fam == 2:  # adrc: feedback on the ESO states z1, z2
            eso_states_step(dt, pm, vm, out[5 + i] + dhat[i], gains[i, 17], pf[i], False)
            pm = pf[i, 0]
            vm = pf[i, 1]
        elif heading_free:
            # reduced-attitude mode (a lost rotor, the vehicle spinning): the loop runs
            # on a model-based estimate corrected at MODE_PF (1/s), which keeps the
            # spin-rate wobble of the measured position and velocity out of the
            # demanded thrust direction
            if pf[i, 2] == 0.0:
                pf[i, 0] = pm
                pf[i, 1] = vm
                pf[i, 2] = 1.0
            else:
                acc = out[5 + i] + dhat[i]
                pf[i, 0] += dt * pf[i, 1] + 0.5 * dt * dt * acc
                pf[i, 1] += dt * acc
                lk = min(MODE_PF[i] * dt, 1.0)
                pf[i, 0] += lk * (pm - pf[i, 0])
                pf[i, 1] += lk * (vm - pf[i, 1])
            pm = pf[i, 0]
            vm = pf[i, 1]
        e[i] = pm - pr[i]
        ed[i] = vm - vr[i]
    channel_law(fam, dt, e, ed, ar, dhat, gains, eta_state, integ, v)
    az = v[2] + g
    if az < 0.2 * g:
        az = 0.2 * g
    hxy = math.sqrt(v[0] * v[0] + v[1] * v[1])
    hmax = az * tan_tilt
    if hxy > hmax:
        v[0] *= hmax / hxy
        v[1] *= hmax / hxy
    v[2] = az - g
    fT = mass * math.sqrt(v[0] * v[0] + v[1] * v[1] + az * az)
    eta = euler_xyzw(y[6], y[7], y[8], y[9])
    psi = yaw_ref if heading_free else eta[2]
    cp, sp = math.cos(psi), math.sin(psi)
    arg = mass * (v[0] * sp - v[1] * cp) / fT
    if arg > 1.0:
        arg = 1.0
    elif arg < -1.0:
        arg = -1.0
    phi_d = math.asin(arg)
    theta_d = math.atan2(v[0] * cp + v[1] * sp, az)
    euler_to_quat4(phi_d, theta_d, yaw_ref, out)
    out[4] = min(fT, fT_max)
    out[5] = v[0]
    out[6] = v[1]
    out[7] = v[2]


class PositionState(NamedTuple):
    """The position controller's record: ``fam`` (1,) int family code; ``c`` (4,)
    ``[mass (kg), g (m/s^2), tan_tilt, fT_max (N)]``; ``hf`` (1,) int heading-free flag;
    ``gains`` (3, G); ``eta_state``, ``integ`` (3,) law state; ``out`` (8,) ``[q_d (4)
    xyzw, f_T (N), v (3) m/s^2]``; ``pf`` (3, 3) ADRC's ESO states; ``work`` (3, 3) scratch
    of the step."""

    fam: np.ndarray
    c: np.ndarray
    hf: np.ndarray
    gains: np.ndarray
    eta_state: np.ndarray
    integ: np.ndarray
    out: np.ndarray
    pf: np.ndarray
    work: np.ndarray


@njit(cache=True, inline='always')
def position_step(s, dt, y, ref, dhat):
    """One position-loop step on the record ``s``: ``ref`` (10,) ``[p (3) m, v (3) m/s,
    a (3) m/s^2, yaw rad]`` world, ``dhat`` (>= 3,) world m/s^2 in 0:3."""
    position_kernel(s.fam[0], dt, y, ref[0:3], ref[3:6], ref[6:9], ref[9], dhat, s.gains,
                    s.eta_state, s.integ, s.c[0], s.c[1], s.c[2], s.c[3], s.out, s.pf,
                    s.work, s.hf[0] != 0)


class PositionController:
    """Position controller of one family.

    Parameters
    ----------
    family : str
        ``aftdo``, ``smc``, ``smc_robust``, ``adrc`` or ``pid``.
    params : VehicleParams
        Mass (kg), gravity (m/s^2), rotor F_max (N).
    gains : dict, optional
        Overrides of ``laws.DEFAULT_GAINS['position']``.
    tilt_max_deg : float
        Tilt limit of the commanded attitude (deg).
    """

    def __init__(self, family: str, params, gains: dict | None = None,
                 tilt_max_deg: float = 35.0) -> None:
        self.family = family
        self.fam = FAM_CODE.get(family, -1)
        self.gains = gain_array('position', family, gains, where='gains.position',
                                preset=getattr(params, 'name', None))
        self.mass = float(params.mass)
        self.g = float(params.gravity)
        self.tan_tilt = math.tan(math.radians(tilt_max_deg))
        self.fT_max = 4.0 * float(params.f_max)
        self.eta_state = np.empty(3)
        self.integ = np.zeros(3)
        self.out = np.zeros(8)
        self.pf = np.zeros((3, 3))
        self._zero = np.zeros(3)
        self.record = PositionState(
            np.array([self.fam], dtype=np.int64),
            np.array([self.mass, self.g, self.tan_tilt, self.fT_max]),
            np.zeros(1, dtype=np.int64), self.gains, self.eta_state, self.integ, self.out,
            self.pf, np.zeros((3, 3)))
        self.reset()

    @property
    def heading_free(self) -> bool:
        """Tilt from the reference yaw instead of the measured one (reduced-attitude mode)."""
        return bool(self.record.hf[0])

    @heading_free.setter
    def heading_free(self, value: bool) -> None:
        self.record.hf[0] = 1 if value else 0

    def reset(self) -> None:
        """Reset the adaptive switching gain, the integrator and ADRC's ESO states."""
        self.eta_state[:] = self.gains[:, 8]
        self.integ[:] = 0.0
        self.pf[:] = 0.0

    def update(self, dt: float, y: np.ndarray, p_ref, v_ref, a_ref, yaw_ref: float,
               d_hat: np.ndarray | None):
        """One step.

        Parameters
        ----------
        dt : float
            Position period (s).
        y : (13,) measured state.
        p_ref, v_ref, a_ref : (3,) reference position (m), velocity (m/s),
            acceleration (m/s^2), world frame.
        yaw_ref : float
            Reference yaw (rad).
        d_hat : (3,) or (6,) or None
            Disturbance estimate (world m/s^2 in the first three entries).

        Returns
        -------
        q_d : (4,) desired attitude quaternion [x, y, z, w]
        thrust : float, collective thrust (N)
        """
        dh = self._zero if d_hat is None else np.asarray(d_hat, float)[:3]
        ref = np.empty(10)
        ref[0:3], ref[3:6], ref[6:9], ref[9] = p_ref, v_ref, a_ref, yaw_ref
        position_step(self.record, float(dt), y, ref, dh)
        return self.out[:4].copy(), float(self.out[4])
