"""Actuator fault models: loss of effectiveness, failure, stuck rotor (docs/faults.md).

Effectiveness is on rotor SPEED, as in the paper's Assumption 4: the motor
turns at ``alpha * command``; the thrust (``k_f Omega^2``) is then
``alpha^2`` times the commanded thrust (90 % speed = 81 % thrust).

* ``loe``: ``alpha(t) = 1 - r(t) (1 - efficiency)`` with the ramp fraction
  ``r(t) = min(1, (t - start) / ramp)`` (``r = 1`` for ``ramp = 0``: a step),
  for ``start <= t < end``; ``alpha = 1`` outside.
* ``motor_failure``: a ``loe`` with ``efficiency = 0``.
* ``stuck_rotor``: the motor command is frozen at ``speed`` (rad/s), or, when
  ``speed`` is null, at the command seen at the first call after onset. The
  motor's own lag still acts, so the rotor speed reaches the frozen value with
  the motor time constant.

Several LOE faults on one motor multiply their ``alpha``; a stuck rotor
overrides them. The applied command is clipped to ``[omega_min, omega_max]``.
"""
import math
from typing import Optional, Union

import numpy as np

from aftdo_ros.core.faults.specs import ActuatorSpec, Loe, MotorFailure
from aftdo_ros.core.faults.wires import actuate_kernel


def ramp_fraction(start: float, ramp: float, t: float) -> float:
    """``min(1, (t - start) / ramp)`` (1 for a step, ``ramp = 0``), times in s."""
    if ramp <= 0.0:
        return 1.0
    return min(1.0, max(0.0, (t - start) / ramp))


def loe_alpha(spec: Union[Loe, MotorFailure], t: float) -> float:
    """Speed effectiveness ``alpha`` (0..1) of a ``loe``/``motor_failure`` spec at ``t`` (s).

    Ignores the spec's time window (the caller checks it).
    """
    eff = 0.0 if spec.kind == 'motor_failure' else spec.efficiency
    return 1.0 - ramp_fraction(spec.start, spec.ramp, t) * (1.0 - eff)


class ActuatorFault:
    """Run-time state of one actuator fault.

    Parameters
    ----------
    fault : ActuatorSpec
        A typed spec of an actuator kind (``loe``, ``motor_failure``, ``stuck_rotor``).
    """

    def __init__(self, fault: ActuatorSpec) -> None:
        self.fault = fault
        self.motor = fault.motor - 1
        self._frozen: Optional[float] = None

    def alpha(self, t: float) -> float:
        """Speed effectiveness at ``t`` (1 for a stuck rotor, which overrides instead)."""
        if self.fault.kind == 'stuck_rotor':
            return 1.0
        return loe_alpha(self.fault, t)

    def stuck_speed(self, cmd_i: float) -> float:
        """Frozen command (rad/s) of a stuck rotor; captures ``cmd_i`` on the first call."""
        if self.fault.speed is not None:
            return self.fault.speed
        if self._frozen is None:
            self._frozen = float(cmd_i)
        return self._frozen


def apply_actuator_faults(faults, t: float, omega_cmd: np.ndarray, omega_min: float = 0.0,
                          omega_max: float = math.inf) -> np.ndarray:
    """Apply the active actuator faults to rotor commands (4,) rad/s.

    Parameters
    ----------
    faults : iterable of ActuatorFault
        The faults active at ``t`` (the caller filters by time window).
    t : float
        Time (s).
    omega_cmd : ndarray (4,)
        Nominal rotor speed commands (rad/s).

    Returns
    -------
    ndarray (4,)
        Speeds sent to the motors: ``alpha * cmd``, or the stuck value, clipped.
    """
    cmd = np.asarray(omega_cmd, dtype=float)
    mot, alpha = [], []
    stuck = [None] * 4
    for f in faults:
        if f.fault.kind == 'stuck_rotor':
            stuck[f.motor] = f.stuck_speed(cmd[f.motor])
        else:
            mot.append(f.motor)
            alpha.append(f.alpha(t))
    out = np.empty(4)
    lo, hi = float(omega_min), float(omega_max)
    # the compiled loop's kernel, run as Python here (4 products: no compile worth it)
    actuate_kernel.py_func(cmd, mot, alpha, lo, hi, out)
    for i, s in enumerate(stuck):
        if s is not None:
            out[i] = min(max(float(s), lo), hi)
    return out
