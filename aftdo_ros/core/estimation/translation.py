"""Per-axis linear Kalman filter on ``[p, v, b_a]`` driven by the nominal acceleration.

One world axis (x, y or z) with the state ``s = [p (m), v (m/s), b_a (m/s^2)]``:
``b_a`` is a slow random-walk acceleration bias (the constant part of the
model mismatch: wrong mass, thrust coefficient, steady wind drag). Over one
control period ``T`` with the nominal acceleration ``a`` (m/s^2, from the
commanded rotor speeds through the nominal motor and thrust model)::

    s+ = F s + B a + G w_a + [0, 0, w_b]
    F = [[1, T, T^2/2], [0, 1, T], [0, 0, 1]],  B = G = [T^2/2, T, 0]

``w_a ~ N(0, sigma_a^2)`` is the acceleration the nominal model misses within
a period (piecewise-constant white acceleration), ``w_b ~ N(0, sigma_b^2 T)``
the bias walk. Measurement ``z = [p, v] + n``, ``n ~ N(0, diag(sigma_p^2,
sigma_v^2))`` (the sensor-noise spec). Pure functions here (numpy for the
design, numba for the step); :mod:`aftdo_ros.core.estimation.estimator`
combines three axes with the attitude filter.
"""
import numpy as np
from numba import njit
from scipy.linalg import solve_discrete_are

__all__ = ['axis_model', 'steady_state_gain', 'kf_axis_step']


def axis_model(T: float, sigma_a: float, sigma_b: float) -> tuple:
    """Discrete model ``(F (3, 3), B (3,), Q (3, 3))`` of one axis.

    Parameters
    ----------
    T : float
        Period, s.
    sigma_a : float
        Std of the acceleration the nominal model misses, per period, m/s^2.
    sigma_b : float
        Bias random-walk intensity, m/s^2 / sqrt(s) (per-period variance
        ``sigma_b^2 T``).
    """
    F = np.array([[1.0, T, 0.5 * T * T], [0.0, 1.0, T], [0.0, 0.0, 1.0]])
    B = np.array([0.5 * T * T, T, 0.0])
    Q = sigma_a ** 2 * np.outer(B, B)
    Q[2, 2] += sigma_b ** 2 * T
    return F, B, Q


def steady_state_gain(F: np.ndarray, Q: np.ndarray, H: np.ndarray, R: np.ndarray) -> tuple:
    """Steady-state Kalman gain ``K`` and prior covariance ``P`` from the DARE (scipy).

    ``P = F P F' - F P H' (H P H' + R)^-1 H P F' + Q``, ``K = P H' (H P H' + R)^-1``
    (the gain of the measurement update of the prior ``P``).
    """
    P = solve_discrete_are(F.T, H.T, Q, R)
    K = P @ H.T @ np.linalg.inv(H @ P @ H.T + R)
    return K, P


@njit(cache=True)
def kf_axis_step(s, P, a, zp, zv, F, B, Q, rp, rv):
    """Predict with acceleration ``a`` (m/s^2), update with ``zp`` (m), ``zv`` (m/s).

    In place on ``s`` (3,) and ``P`` (3, 3); ``rp``, ``rv`` the measurement
    variances (m^2, m^2/s^2). Joseph form of the update (P stays symmetric
    positive definite). Scalar code (no temporaries, no BLAS call). Returns the
    squared Mahalanobis norm of the innovation.
    """
    sp0 = F[0, 0] * s[0] + F[0, 1] * s[1] + F[0, 2] * s[2] + B[0] * a
    sp1 = F[1, 0] * s[0] + F[1, 1] * s[1] + F[1, 2] * s[2] + B[1] * a
    sp2 = F[2, 0] * s[0] + F[2, 1] * s[1] + F[2, 2] * s[2] + B[2] * a
    # Pp = F P F' + Q
    FP = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            FP[i, j] = F[i, 0] * P[0, j] + F[i, 1] * P[1, j] + F[i, 2] * P[2, j]
    Pp = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            Pp[i, j] = (FP[i, 0] * F[j, 0] + FP[i, 1] * F[j, 1] + FP[i, 2] * F[j, 2]
                        + Q[i, j])
    # update with H = [[1, 0, 0], [0, 1, 0]]
    S00 = Pp[0, 0] + rp
    S01 = 0.5 * (Pp[0, 1] + Pp[1, 0])
    S11 = Pp[1, 1] + rv
    det = S00 * S11 - S01 * S01
    i00, i01, i11 = S11 / det, -S01 / det, S00 / det
    K = np.empty((3, 2))
    for i in range(3):
        K[i, 0] = Pp[i, 0] * i00 + Pp[i, 1] * i01
        K[i, 1] = Pp[i, 0] * i01 + Pp[i, 1] * i11
    e0 = zp - sp0
    e1 = zv - sp1
    s[0] = sp0 + K[0, 0] * e0 + K[0, 1] * e1
    s[1] = sp1 + K[1, 0] * e0 + K[1, 1] * e1
    s[2] = sp2 + K[2, 0] * e0 + K[2, 1] * e1
    # P = A Pp A' + K R K',  A = I - K H
    AP = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            AP[i, j] = Pp[i, j] - K[i, 0] * Pp[0, j] - K[i, 1] * Pp[1, j]
    for i in range(3):
        for j in range(3):
            v = AP[i, j] - AP[i, 0] * K[j, 0] - AP[i, 1] * K[j, 1]
            P[i, j] = v + K[i, 0] * rp * K[j, 0] + K[i, 1] * rv * K[j, 1]
    return e0 * (i00 * e0 + i01 * e1) + e1 * (i01 * e0 + i11 * e1)
