"""The shared state estimator (docs/estimation.md): pure numpy/numba core.

- :mod:`~aftdo_ros.core.estimation.translation`: per-axis Kalman filter on
  ``[p, v, b_a]`` driven by the nominal thrust acceleration;
- :mod:`~aftdo_ros.core.estimation.mekf`: multiplicative EKF of the
  attitude with a gyro-bias state;
- :mod:`~aftdo_ros.core.estimation.estimator`: both in one state record and
  one compiled step, :class:`StateEstimator`.
"""
from aftdo_ros.core.estimation.estimator import (COV_INDEX, DEFAULTS, EstimatorState,
                                                 estimator_step, OUTPUT_SIZE, StateEstimator)

__all__ = ['COV_INDEX', 'DEFAULTS', 'EstimatorState', 'estimator_step', 'OUTPUT_SIZE',
           'StateEstimator']
