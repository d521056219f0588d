"""The loss isolator's decision rules (docs/motor_loss.md#isolation-of-a-complete-loss).

Small compiled functions on the isolator's per-tick fits, called by
:func:`aftdo_ros.core.diagnosis.isolation.isolation_step`: the persistence
counts, the onset rule, the quiet test, and the three tests that tell a lost rotor from a sensor
fault or a fast motor (measured acceleration, plausibility, motor lag). Fits are
thrust fractions (``mu``: 1 healthy, 0 lost); counts are control ticks.

In detail, the tests that tell a sensor fault and a partial loss from a
complete loss (docs/motor_loss.md#isolation-under-sensor-faults-and-partial-losses).
The lag test (:func:`lag_allowance`, :func:`lag_explains`): the same commands run
through a second motor lag of ``lag_fast`` x ``tau_m``, and a hypothesis whose deficit
the difference of the two lags' thrusts could fake for at least ``lag_fraction`` of
it gives no decision (a healthy rotor spinning down under a bang-bang command reads
as short of thrust; a lost rotor, which the controller commands up, gets no
allowance). The measured test:
the fit ``mu_m`` of the *measured* rate change alone, ``(x2_k - x2_{k-1}) / dt``,
must carry a fraction of the deficit (``1 - mu_m >= measured_fraction (1 - mu)``:
a frozen or held gyro shows no change, a lost rotor accelerates the vehicle;
:func:`measured_agrees`), and a hypothesis whose d_hat effectiveness has settled
on its fit at or above ``complete_loss`` (0.45, the hover-trim limit) is a partial
loss and gives no decision (``LossIsolator.partial``: full attitude control).
The onset rule (:func:`onset_track`, :func:`onset_step`): a fit that falls from a
healthy mean over the motor lag is decided at its first tick below the threshold, or
at the second tick of its fall when the fit lies in the band a lost rotor's motor lag
gives there (:func:`onset_band_step`). The quiet test (:func:`quiet_track`,
:func:`quiet_before`, ``LossIsolator.steady``): a first single-rotor decision needs the
fits to have been steady before the fall (a held or stale gyro makes them jump tick by
tick), or the d_hat effectiveness to confirm the loss.
"""
from numba import njit
import numpy as np


@njit(cache=True, inline='always')
def lag_allowance(u_fast, u, GB, k_f, out):
    """The deficit (N, >= 0) per hypothesis that rotors faster than the nominal motor
    lag would fake in the fits, in place on ``out`` (H,).

    ``u`` (4,) are the step-mean speeds of the nominal motor lag (rad/s), ``u_fast``
    (4,) those of the same commands through the fastest lag allowed (``lag_fast``).
    A healthy rotor with a lag between the two gives a thrust error ``dF_k`` between 0
    and ``e_k = k_f (u_fast,k^2 - u_k^2)`` (N). Hypothesis ``j``'s fit responds to
    rotor thrust errors by the row ``GB[j] = G[j] B`` (``GB[j, i] = 1`` for its own
    rotor), so the largest fake deficit is ``A_j = -sum_k min(0, GB[j, k] e_k)``: a
    rotor spinning down reads as short of thrust, the opposite rotor spinning up as
    well. A lost rotor is commanded up and its opposite down (the controller fights
    the torque it leaves), which gives no allowance.
    """
    e = (k_f * (u_fast[0] * u_fast[0] - u[0] * u[0]),
         k_f * (u_fast[1] * u_fast[1] - u[1] * u[1]),
         k_f * (u_fast[2] * u_fast[2] - u[2] * u[2]),
         k_f * (u_fast[3] * u_fast[3] - u[3] * u[3]))
    for j in range(out.shape[0]):
        a = 0.0
        for k in range(4):
            a -= min(0.0, GB[j, k] * e[k])
        out[j] = a


@njit(cache=True, inline='always')
def count_step(fits, free, count, n_single, n_pair, threshold):
    """Persistence counts (H,) int of the hypotheses after one tick of ``fits`` (H,).

    Rows 0..3 are single rotors, the rest pairs. A single rotor counts a tick when
    it is the lowest of the free single rotors and below ``threshold`` (the pairs'
    fits have no gyro signal: their noise must not restart a single rotor's count),
    a pair when it is the lowest of all free hypotheses and below ``threshold``;
    any other tick resets the count. Returns the hypothesis whose count reaches its
    persistence (``n_single`` or ``n_pair`` ticks), else -1.
    """
    low = -1
    low1 = -1
    for j in range(fits.shape[0]):
        if free[j] != 0 and (low < 0 or fits[j] < fits[low]):
            low = j
        if j < 4 and free[j] != 0 and (low1 < 0 or fits[j] < fits[low1]):
            low1 = j
    if low < 0:
        return -1
    new = -1
    for j in range(fits.shape[0]):
        if free[j] == 0:
            continue
        if (j == low1 if j < 4 else j == low) and fits[j] < threshold:
            count[j] += 1
            if count[j] >= (n_single if j < 4 else n_pair):
                new = j
        else:
            count[j] = 0
    return new


@njit(cache=True, inline='always')
def onset_track(fits, mean, low, before, onset, a):
    """Advance the onset rule's memory of the single rotors after one tick of ``fits``:
    ``mean`` (4,) the fits' exponential mean (gain ``a`` per tick), ``low`` (4,) the
    ticks on end below ``onset``, ``before`` (4,) the mean at the tick before the
    current run below ``onset`` began."""
    for i in range(4):
        if fits[i] >= onset:
            low[i] = 0.0
        else:
            if low[i] == 0.0:
                before[i] = mean[i]
            low[i] += 1.0
        mean[i] += a * (fits[i] - mean[i])


@njit(cache=True, inline='always')
def onset_step(count, free, low, before, healthy, n_fall):
    """The onset rule (module docstring): the single rotor counting its first tick below
    ``threshold`` (``count`` 1, still ``free``) whose fit fell from a healthy level (its
    mean above ``onset`` at least ``healthy``) over two to ``n_fall`` ticks (``low``;
    :func:`onset_track`) is returned after that one tick, else -1. A lost rotor's thrust
    decays over the motor lag: its fit falls from about 1 over two or three ticks
    (paper_a seed 1: 0.89, 0.67, 0.52, 0.36); a held sample drops a fit in one tick,
    and a frozen gyro read through the estimator's rate tracker lets the fits wander
    at a lower level (means 0.84-0.92 before their falls): both wait for the full
    persistence."""
    for j in range(4):
        if (count[j] == 1 and free[j] != 0 and 2.0 <= low[j] <= n_fall
                and before[j] >= healthy):
            return j
    return -1


@njit(cache=True, inline='always')
def onset_band_step(fits, free, low, before, healthy, floor, early):
    """The onset rule's band (docs/motor_loss.md#isolation-of-a-complete-loss): the lowest
    free single rotor at the second tick of its fall below ``onset`` (``low`` 2;
    :func:`onset_track`) from a mean of at least ``healthy`` (``before``) whose fit lies
    in ``[floor, early)`` (thrust fractions) is returned, else -1.

    Two ticks into the fall (12 ms after the loss on paper_a) a rotor that lost its
    thrust reads about 0.5 (the step-mean thrust of a rotor spinning down with the
    plant's 25 ms lag: 0.45 at 8-12 ms), one tick before its fit passes the threshold;
    a partial loss to 70 % speed (49 % thrust) spins down to its speed over the same lag
    and needs six ticks from 0.8 to 0.6, and a held gyro sample catching up drops a
    fit below ``floor`` at once (the onset rule then decides, with the plain d_hat
    ordering)."""
    j = -1
    for i in range(4):
        if free[i] != 0 and (j < 0 or fits[i] < fits[j]):
            j = i
    if j >= 0 and low[j] == 2.0 and floor <= fits[j] < early and before[j] >= healthy:
        return j
    return -1


@njit(cache=True, inline='always')
def quiet_track(fits, mean, low, quiet, onset, a):
    """Advance the quiet test's memory after one tick of ``fits``, called before
    :func:`onset_track` (``mean``, ``low``: its memory of the previous tick). ``quiet``
    (5,) ``[q, qb_1..qb_4]``: ``q`` the exponential mean (gain ``a`` per tick) of the mean
    square deviation of the four single rotors' fits from their onset means, ``qb_i`` the
    value of ``q`` before rotor ``i``'s current run below ``onset`` began."""
    dev = 0.0
    for i in range(4):
        e = fits[i] - mean[i]
        dev += 0.25 * e * e
        if fits[i] < onset and low[i] == 0.0:
            quiet[1 + i] = quiet[0]
    quiet[0] += a * (dev - quiet[0])


@njit(cache=True, inline='always')
def quiet_before(j, quiet, limit):
    """Whether single rotor ``j`` (0..3) fell from steady fits: the root mean square
    deviation before its fall (:func:`quiet_track`) is at most ``limit`` (thrust
    fraction; ``limit <= 0``: the test off, always True)."""
    return limit <= 0.0 or quiet[1 + j] <= limit * limit


@njit(cache=True, inline='always')
def measured_agrees(j, fits, fitm, fraction):
    """The measured-acceleration test of hypothesis ``j`` (module docstring): the fit of
    the measured rate change alone, ``fitm[j]``, shows at least ``fraction`` of the
    deficit of the residual's fit ``fits[j]``, ``1 - fitm >= fraction (1 - fit)``."""
    return 1.0 - fitm[j] >= fraction * (1.0 - fits[j])


@njit(cache=True, inline='always')
def lag_explains(j, fits, allow, fraction):
    """The lag test of hypothesis ``j`` (module docstring): a motor lag faster than the
    nominal one could fake at least ``fraction`` of the deficit of its fit,
    ``allow[j] >= fraction (1 - fits[j])``."""
    return allow[j] >= fraction * (1.0 - fits[j])


@njit(cache=True, inline='always')
def plausible(j, fits, fitm, floor):
    """Whether both fits of hypothesis ``j`` are at least ``floor``: a larger deficit
    than ``1 - floor`` rotors' thrust is no rotor loss (a sensor jump)."""
    return fits[j] >= floor and fitm[j] >= floor


def sound_effectiveness(lam4):
    """The d_hat effectiveness (4,) as an array when it can be judged by, else None
    (None given, another shape, or a value not finite)."""
    if lam4 is None:
        return None
    lam = np.asarray(lam4, dtype=float)
    return lam if lam.shape == (4,) and np.all(np.isfinite(lam)) else None


def d_hat_agrees(lam, hyp, others, margin):
    """Whether a decision for the motors ``hyp`` agrees with the d_hat effectiveness
    ``lam`` (4,): none of the motors ``others`` reads lower than the lowest of ``hyp``
    by more than ``margin`` (thrust fraction)."""
    return not others or min(lam[i] for i in hyp) <= min(lam[i] for i in others) + margin


def d_hat_partial(lam, hyp, fit, complete_loss, settled):
    """Whether the d_hat effectiveness ``lam`` (4,) of the motors ``hyp`` has settled on
    their fit (within ``settled``) at or above ``complete_loss``: a partial loss."""
    low = min(lam[i] for i in hyp)
    return low >= complete_loss and abs(low - float(fit)) <= settled
