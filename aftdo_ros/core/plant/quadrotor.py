"""6-DoF quadrotor plant: RK4 integration, true accelerations and lumped disturbance.

State ``x`` (17,) (docs/internals.md): ``[p (3) world m, v (3) world m/s,
q (4) body->world [x, y, z, w], w (3) body rad/s, Omega (4) rotor speeds rad/s]``.

Dynamics (docs/physics.md#rigid-body-equations; rotor geometry and torque signs derived in
:mod:`aftdo_ros.core.plant.rotors`)::

    p'     = v
    m v'   = R e3 f_T - m g e3 - K_t v + K_w (v_wind - v)          (world, per axis)
    q'     = 0.5 q (x) [w, 0]
    I w'   = tau + Gamma - K_r w - w x (I w)                       (body)
    Omega' = (clip(cmd, omega_min, omega_max) - Omega) / tau_m

with thrusts and torques from the *actual* rotor speeds ``Omega`` (state):
``F_i = k_f Omega_i^2``, ``[f_T, tau] = B F``. Gyroscopic torque: the rotors
carry the angular momentum ``h = I_r Omega_r e3`` (body) with
``Omega_r = sum s_i Omega_i = Omega1 - Omega2 + Omega3 - Omega4`` for the
spins ``[+1, -1, +1, -1]`` (motors 1, 3 CCW spin along +z), so the body feels
``Gamma = -w x h``. This is the paper's Eq. (4) sign of ``Omega_r``; the
opposite sign ``-w1 + w2 - w3 + w4`` would need ``Gamma = +w x h``
for the same physics. The reaction torque of rotor *acceleration*
(``-s_i I_r Omega_i'``) is neglected, as in the paper. With ``tau_m = 0`` the
rotors follow the clipped command instantly (set at the start of each step).

Integration: fixed-step classical RK4 (the command and the wind are held
constant over a step), then the quaternion is re-normalized. The fast path is
a numba kernel (:mod:`._kernel`, compiled on first use, cached on disk); the
numpy functions here are the reference implementation and the tested oracle.

Lumped disturbance (docs/observers.md#lumped-disturbance): per channel ``x2' = nominal + d``
with the *nominal model* evaluated with the commanded (post-saturation,
pre-fault) rotor speeds ``u`` (:func:`nominal_accel`)::

    p''_nom   = R e3 k_f sum(u_i^2) / m - g e3
    eta''_nom = d(W^-1)/dt w + W^-1 I^-1 (tau(u) - w x I w)

Nominal: rigid-body kinematics, gravity, thrust and torque of ``u`` through
the nominal ``k_f``, ``k_m``, ``l``, ``m``, ``I`` and the gyroscopic
``w x I w`` term. Not nominal (they end up in ``d``): actuator faults and
motor lag (``Omega != u``), drag ``K_t``, ``K_r``, wind force ``F_w``, rotor
gyroscopic torque ``Gamma``. ``d = true_accel - nominal_accel`` exactly, i.e.
``d_p = [R e3 sum(F_i(Omega) - F_i(u)) - K_t v + F_w] / m`` and
``d_eta = W^-1 I^-1 [tau(Omega) - tau(u) + Gamma - K_r w]``.
"""
from functools import lru_cache
import math
from typing import Optional, Sequence

import numpy as np

from aftdo_ros.core import rotation
from aftdo_ros.core.plant._kernel import rk4_n
from aftdo_ros.core.plant.params import VehicleParams
from aftdo_ros.core.plant.rotors import rotor_positions

STATE_SIZE = 17
IDX_P = slice(0, 3)
IDX_V = slice(3, 6)
IDX_Q = slice(6, 10)
IDX_W = slice(10, 13)
IDX_OMEGA = slice(13, 17)

_ZERO3 = np.zeros(3)
_ZERO3.flags.writeable = False


def pack_params(params: VehicleParams) -> np.ndarray:
    """Pack the plant constants into the float vector (32,) the numba kernel reads."""
    r = rotor_positions(params)
    return np.concatenate([
        [params.mass, params.gravity, *params.inertia, params.k_f, params.k_m,
         params.motor_time_constant, params.omega_min, params.omega_max,
         params.rotor_inertia],
        params.drag_translational, params.drag_rotational, params.drag_wind,
        r[:, 0], r[:, 1], params.spin_array,
    ]).astype(float)


def hover_state(params: VehicleParams, position: Sequence[float] = (0.0, 0.0, 5.0),
                yaw: float = 0.0) -> np.ndarray:
    """State (17,) at rest at ``position`` (world m), level, heading ``yaw`` (rad).

    Rotor speeds are all at ``params.hover_speed`` (thrust ``m g``, zero torque).
    """
    x = np.zeros(STATE_SIZE)
    x[IDX_P] = np.asarray(position, dtype=float)
    x[IDX_Q] = rotation.euler_to_quat([0.0, 0.0, yaw])
    x[IDX_OMEGA] = params.hover_speed
    return x


@lru_cache(maxsize=64)
def _constants(params: VehicleParams):
    """Arrays used by the reference implementation (cached per parameter set)."""
    arrays = (rotor_positions(params), params.spin_array, params.inertia_array,
              np.array(params.drag_translational), np.array(params.drag_rotational),
              np.array(params.drag_wind))
    for a in arrays:
        a.flags.writeable = False
    return arrays


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def _body_forces(params: VehicleParams, omega: np.ndarray):
    """``(f_T, tau (3,), Omega_r)`` of rotor speeds (reference implementation)."""
    r, s = _constants(params)[:2]
    f = params.k_f * omega * omega
    tau = np.array([r[:, 1] @ f, -(r[:, 0] @ f), -(s @ (params.k_m * omega * omega))])
    return float(f.sum()), tau, float(s @ omega)


def derivative(params: VehicleParams, x: np.ndarray, omega_cmd: np.ndarray,
               wind: np.ndarray = _ZERO3) -> np.ndarray:
    """State derivative ``x'`` (17,) (numpy reference of the plant ODE).

    Parameters
    ----------
    params : VehicleParams
    x : ndarray (17,)
        State (see module docstring).
    omega_cmd : ndarray (4,)
        Rotor speed commands actually reaching the motors (after faults), rad/s.
    wind : ndarray (3,)
        Wind velocity, world frame, m/s.
    """
    x = np.asarray(x, dtype=float)
    v, q, w, om = x[IDX_V], x[IDX_Q], x[IDX_W], x[IDX_OMEGA]
    f_T, tau, om_r = _body_forces(params, om)
    R = rotation.quat_to_rot(q)
    I, Kt, Kr, Kw = _constants(params)[2:]  # noqa: E741
    acc = (R[:, 2] * f_T - Kt * v + Kw * (np.asarray(wind, dtype=float) - v)) / params.mass
    acc[2] -= params.gravity
    gamma = -_cross(w, np.array([0.0, 0.0, params.rotor_inertia * om_r]))
    wdot = (tau + gamma - Kr * w - _cross(w, I * w)) / I
    if params.motor_time_constant > 0.0:
        omdot = (np.clip(omega_cmd, params.omega_min, params.omega_max) - om) \
            / params.motor_time_constant
    else:
        omdot = np.zeros(4)
    return np.concatenate([v, acc, rotation.quat_derivative(q, w), wdot, omdot])


def rk4_step_reference(params: VehicleParams, x: np.ndarray, omega_cmd: np.ndarray,
                       wind: np.ndarray, dt: float) -> np.ndarray:
    """One RK4 step of ``dt`` s (numpy reference); returns the new state (17,)."""
    x = np.array(x, dtype=float)
    omega_cmd = np.asarray(omega_cmd, dtype=float)
    if params.motor_time_constant <= 0.0:
        x[IDX_OMEGA] = np.clip(omega_cmd, params.omega_min, params.omega_max)
    k1 = derivative(params, x, omega_cmd, wind)
    k2 = derivative(params, x + 0.5 * dt * k1, omega_cmd, wind)
    k3 = derivative(params, x + 0.5 * dt * k2, omega_cmd, wind)
    k4 = derivative(params, x + dt * k3, omega_cmd, wind)
    x = x + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    x[IDX_Q] /= math.sqrt(float(x[IDX_Q] @ x[IDX_Q]))
    return x


def _euler_accel(x: np.ndarray, wdot: np.ndarray) -> np.ndarray:
    """``eta'' = d(W^-1)/dt w + W^-1 w'`` at state ``x`` (rad/s^2)."""
    eta = rotation.quat_to_euler(x[IDX_Q])
    w = x[IDX_W]
    Wi = rotation.euler_rate_matrix_inv(eta)
    eta_dot = Wi @ w
    return rotation.euler_rate_matrix_inv_dot(eta, eta_dot) @ w + Wi @ wdot


def true_accel(params: VehicleParams, x: np.ndarray, wind: np.ndarray = _ZERO3) -> np.ndarray:
    """True accelerations (6,): ``[p'' (world m/s^2), eta'' (ZYX Euler rad/s^2)]``.

    Evaluated from the state ``x`` (17,), whose rotor speeds give the forces,
    and the wind (world m/s). The motor command does not enter.
    """
    x = np.asarray(x, dtype=float)
    xd = derivative(params, x, x[IDX_OMEGA], wind)
    return np.concatenate([xd[IDX_V], _euler_accel(x, xd[IDX_W])])


def nominal_accel(params: VehicleParams, y: np.ndarray, omega_cmd: np.ndarray) -> np.ndarray:
    """Nominal-model accelerations (6,) with the commanded rotor speeds ``u``.

    ``[p''_nom = R e3 k_f sum(u^2)/m - g e3 (world m/s^2),
    eta''_nom = d(W^-1)/dt w + W^-1 I^-1 (tau(u) - w x I w) (rad/s^2)]``.
    This is the model every observer and the simulator use, so that
    ``d = true_accel - nominal_accel`` (see the module docstring).

    Parameters
    ----------
    params : VehicleParams
    y : ndarray (13,) or (17,)
        Measured or true state; only ``q`` and ``w`` are used.
    omega_cmd : ndarray (4,)
        Commanded rotor speeds ``u`` (rad/s), post-saturation, pre-fault.
    """
    y = np.asarray(y, dtype=float)
    u = np.asarray(omega_cmd, dtype=float)
    q, w = y[IDX_Q], y[IDX_W]
    f_T, tau, _ = _body_forces(params, u)
    R = rotation.quat_to_rot(q)
    acc = R[:, 2] * (f_T / params.mass)
    acc[2] -= params.gravity
    I = _constants(params)[2]  # noqa: E741
    wdot = (tau - _cross(w, I * w)) / I
    return np.concatenate([acc, _euler_accel(y, wdot)])


def disturbance(params: VehicleParams, x: np.ndarray, omega_nominal: np.ndarray,
                wind: np.ndarray = _ZERO3) -> np.ndarray:
    """True lumped disturbance ``d`` (6,) = ``true_accel - nominal_accel`` (docs/observers.md).

    Units: ``d[:3]`` world m/s^2, ``d[3:]`` Euler rad/s^2.
    """
    return true_accel(params, x, wind) - nominal_accel(params, x, omega_nominal)


class Quadrotor:
    """Fixed-step RK4 quadrotor plant.

    Parameters
    ----------
    params : VehicleParams
    dt : float
        Integration step (s), default 1 ms.
    x0 : ndarray (17,), optional
        Initial state; default :func:`hover_state` at (0, 0, 5) m.
    backend : {'numba', 'numpy'}
        ``'numba'`` (fast kernel, compiled on first step) or ``'numpy'``
        (the reference implementation).

    Attributes
    ----------
    t : float
        Simulated time (s) since construction / :meth:`reset`.
    wind : ndarray (3,)
        Wind (world m/s) used in the last step (for :meth:`true_disturbance`).

    Examples
    --------
    >>> plant = Quadrotor(load_preset('realistic'))
    >>> plant.advance(np.full(4, plant.params.hover_speed), np.zeros(3), 4)  # 4 ms
    """

    def __init__(self, params: VehicleParams, dt: float = 1e-3,
                 x0: Optional[np.ndarray] = None, backend: str = 'numba') -> None:
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0.0):
            raise ValueError(f'dt: must be a positive number of seconds, got {dt!r}')
        if backend not in ('numba', 'numpy'):
            raise ValueError(f"backend: must be 'numba' or 'numpy', got {backend!r}")
        self.params = params
        self.dt = float(dt)
        self.backend = backend
        self._P = pack_params(params)
        self.wind = np.zeros(3)
        self.reset(x0)

    def reset(self, x0: Optional[np.ndarray] = None, t: float = 0.0) -> None:
        """Set the state (17,) (default hover at (0, 0, 5) m) and the time (s)."""
        x = hover_state(self.params) if x0 is None else np.array(x0, dtype=float)
        if x.shape != (STATE_SIZE,) or not np.all(np.isfinite(x)):
            raise ValueError(f'x0: must be 17 finite numbers, got shape {x.shape}')
        x[IDX_Q] = rotation.quat_normalize(x[IDX_Q])
        self._x = x
        self.t = float(t)

    @property
    def x(self) -> np.ndarray:
        """Copy of the state (17,)."""
        return self._x.copy()

    def step(self, omega_cmd: np.ndarray, wind: np.ndarray = _ZERO3) -> None:
        """Advance one step of ``dt`` with rotor commands (4,) rad/s and wind (3,) world m/s."""
        self.advance(omega_cmd, wind, 1)

    def advance(self, omega_cmd: np.ndarray, wind: np.ndarray, n_steps: int) -> None:
        """Advance ``n_steps`` RK4 steps with the command and wind held constant.

        Parameters
        ----------
        omega_cmd : ndarray (4,)
            Rotor speed commands reaching the motors (after actuator faults), rad/s;
            clipped to ``[omega_min, omega_max]`` inside the motor model.
        wind : ndarray (3,)
            Wind velocity, world frame, m/s.
        n_steps : int
            Number of steps (``n_steps * dt`` seconds).
        """
        cmd = np.array(omega_cmd, dtype=float).reshape(4)
        wnd = np.array(wind, dtype=float).reshape(3)
        n = int(n_steps)
        if n < 0:
            raise ValueError(f'n_steps: must be >= 0, got {n_steps!r}')
        if self.backend == 'numba':
            rk4_n(self._x, cmd, wnd, self._P, self.dt, n)
        else:
            x = self._x
            for _ in range(n):
                x = rk4_step_reference(self.params, x, cmd, wnd, self.dt)
            self._x = x
        self.wind = wnd
        self.t += n * self.dt

    def true_accel(self) -> np.ndarray:
        """True ``[p'', eta'']`` (6,) at the current state with the last wind."""
        return true_accel(self.params, self._x, self.wind)

    def true_disturbance(self, omega_nominal: np.ndarray) -> np.ndarray:
        """True lumped disturbance (6,) at the current state (see module docstring).

        Parameters
        ----------
        omega_nominal : ndarray (4,)
            Nominal commanded rotor speeds (rad/s): ``control/motor_cmd``,
            after saturation, before actuator faults.
        """
        return disturbance(self.params, self._x, omega_nominal, self.wind)
