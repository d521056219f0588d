"""Controllers: sliding surface, per-family laws, position and attitude loops.

Families (``registry.CONTROLLERS``): ``aftdo`` (AFTDO-FTC), ``smc`` (paper eta = 0.1),
``smc_robust`` (eta above the disturbance bound), ``adrc`` (linear ADRC with
the ESO), ``pid`` (PID, triple pole). See ``laws.py`` for the formulas and the
common-bandwidth tuning.
"""
from .attitude import AttitudeController
from .laws import DEFAULT_GAINS, gain_array, loop_bandwidth
from .position import PositionController


__all__ = ['AttitudeController', 'PositionController', 'DEFAULT_GAINS', 'gain_array',
           'loop_bandwidth']
