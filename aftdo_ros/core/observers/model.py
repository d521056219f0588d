"""Observer-side kernels: the measured channels and the inputs of one observer tick.

- ``measured_channels(y, x1, x2)``: ``x1 = [p, eta]``, ``x2 = [v, eta']`` of a
  measured state (13,).
- ``motor_lag_step`` / :class:`MotorModel`: the controllers' first-order model of
  the motors (what every observer assumes; the plant stage uses it to define the
  true lumped disturbance).
- ``observer_inputs(...)``: the motor-lag model of the commanded speeds, the
  measured channels and the nominal accelerations
  (``plant.lumped.nominal_kernel``, the model the plant's true disturbance
  is defined against) in one call.
"""
import math

from numba import njit
import numpy as np

from aftdo_ros.core.plant.lumped import nominal_at
from aftdo_ros.core.rotation import euler_rates_xyz, euler_xyzw


@njit(cache=True, inline='always')
def motor_lag_step(u, omega_m, use_model, decay, avg, w_lo, w_hi, u_eff):
    """One control period of the nominal motor model, in place on ``omega_m`` (4,).

    The clipped command ``c = clip(u, w_lo, w_hi)`` drives a first-order lag:
    ``omega_m <- c + (omega_m - c) decay`` (``decay = exp(-Tc / tau_m)``), and
    ``u_eff`` gets the mean speed over the period, ``c + (omega_m0 - c) avg``.
    ``use_model=False`` copies ``u`` into both (no lag).
    """
    for i in range(4):
        if use_model:
            c = min(max(u[i], w_lo), w_hi)
            om0 = omega_m[i]
            u_eff[i] = c + (om0 - c) * avg
            omega_m[i] = c + (om0 - c) * decay
        else:
            u_eff[i] = u[i]
            omega_m[i] = u[i]


class MotorModel:
    """The controllers' nominal model of the motors (what every observer assumes).

    First-order lag ``tau_m`` of the *nominal* parameters on the clipped rotor
    speed command, stepped once per control period ``dt``. The observers feed
    its step-mean speed into the nominal model; the plant stage uses its speed
    at the tick to define the true lumped disturbance
    ``d = a_true(x) - a_nom(x, omega_m)`` (docs/metrics.md), so that the lag the
    observers already model is not part of ``d`` while model mismatch is.

    Parameters
    ----------
    params : VehicleParams
        Nominal parameters (``motor_time_constant`` s, ``omega_min``/``omega_max`` rad/s).
    dt : float
        Control period (s).
    omega0 : (4,) array
        Initial modelled speeds (rad/s).
    enabled : bool
        False (or ``tau_m = 0``): no lag, the command itself.
    """

    def __init__(self, params, dt: float, omega0, enabled: bool = True) -> None:
        tau = float(params.motor_time_constant)
        self.enabled = bool(enabled) and tau > 0.0
        self.decay, self.avg = 0.0, 0.0
        if self.enabled:
            r = float(dt) / tau
            self.decay = math.exp(-r)
            self.avg = (1.0 - self.decay) / r     # mean of exp(-s/tau) over the step
        self.w_lo = float(params.omega_min)
        self.w_hi = float(params.omega_max)
        self.omega = np.array(omega0, dtype=float)
        self.u_eff = np.array(omega0, dtype=float)

    def step(self, u, use_model: bool = True) -> np.ndarray:
        """Advance one period with command ``u`` (4,) rad/s; return the step-mean speeds."""
        motor_lag_step(np.asarray(u, dtype=float), self.omega, self.enabled and use_model,
                       self.decay, self.avg, self.w_lo, self.w_hi, self.u_eff)
        return self.u_eff


@njit(cache=True, inline='always')
def measured_channels(y, x1, x2):
    """``x1 = [p (m), eta (rad)]``, ``x2 = [v (m/s), eta' (rad/s)]`` from ``y`` (13,)."""
    f, t, ps = euler_xyzw(y[6], y[7], y[8], y[9])
    for i in range(3):
        x1[i] = y[i]
        x2[i] = y[3 + i]
    x1[3], x1[4], x1[5] = f, t, ps
    x2[3], x2[4], x2[5] = euler_rates_xyz(f, t, y[10], y[11], y[12])


@njit(cache=True, inline='always')
def observer_inputs(y, u, omega_m, use_model, decay, avg, w_lo, w_hi, P, u_eff, x1, x2, a):
    """Observer inputs of one tick in one call.

    Updates the modelled rotor speeds ``omega_m`` (4,) (first-order lag of the
    clipped command ``u`` over the step; ``use_model=False`` copies ``u``),
    writes the step-averaged speeds into ``u_eff``, the measured channels
    ``x1, x2`` and the nominal accelerations ``a`` (6,) with ``u_eff``.
    """
    motor_lag_step(u, omega_m, use_model, decay, avg, w_lo, w_hi, u_eff)
    measured_channels(y, x1, x2)
    nominal_at(y, u_eff, P, x1[3], x1[4], a)
