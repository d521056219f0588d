"""Tuning of the effectiveness estimator and the complete-loss isolator
(:mod:`~aftdo_ros.core.diagnosis.isolation`, docs/motor_loss.md)."""
from dataclasses import dataclass

from aftdo_ros.core.errors import ConfigError


@dataclass(frozen=True)
class IsolationParams:
    """Tuning of :class:`EffectivenessEstimator` and :class:`LossIsolator`.

    Attributes
    ----------
    tau_filter : float
        Time constant (s) of the first-order low-pass on ``lambda``.
    f_floor : float
        Fraction of the hover thrust per rotor below which a rotor's nominal
        thrust is too small to estimate its effectiveness (estimate held).
    threshold : float
        Single-rotor fit ``mu_i`` (thrust fraction) below which a rotor counts as lost.
    persistence_s : float
        Time (s) the fit must stay below ``threshold``.
    window_s : float
        A further motor is isolated only within this time (s) of the first
        decision (simultaneous losses): after the switch to the reduced-attitude
        mode the vehicle spins, and the yaw drag and gyroscopic torques the
        nominal model lacks no longer read as rotor effectiveness.
    sigma_thrust, sigma_torque : float
        Noise (1 sigma) of the one-step residual wrench, N and N m: with the
        benchmark noise (docs/faults.md#sensor-noise: 10 mm/s, 3 mrad/s) at 250 Hz,
        ``2 kg * 0.01 * sqrt(2) / 0.004 = 7 N`` and
        ``0.025 kg m^2 * 0.003 * sqrt(2) / 0.004 = 0.027 N m``.
    pair_persistence_s : float
        Persistence (s) for the opposing-pair hypothesis (its fit has no pitch
        or roll signal, only the noisier thrust and yaw rows: 1 sigma ~0.18 in
        ``mu``, so it must persist longer than a single rotor's, ~0.025).
    measured_fraction : float
        A hypothesis is isolated only when the *measured* change of the channel rates
        alone (without the nominal model's acceleration) carries at least this
        fraction of the deficit its fit implies: a rotor that lost thrust
        accelerates the vehicle, a frozen or held gyro only makes the model's
        commanded acceleration look unexplained (:func:`measured_agrees`).
    mu_floor : float
        A fit below this (a deficit of more than ``1 - mu_floor`` rotors' thrust,
        which no rotor loss makes) is a sensor jump, e.g. a held gyro catching up:
        the hypothesis' count restarts.
    complete_loss : float
        Complete-loss threshold on the d_hat effectiveness (thrust fraction): a
        hypothesis whose d_hat estimate has settled on its fit (within ``settled``)
        at or above this value is a partial loss, which keeps full attitude control
        (its hover trim needs ``lambda >= m g / (4 F_max) = 0.455``, realistic preset).
    settled : float
        The d_hat estimate counts as settled when it is within this of the fit.
    lag_fast : float
        The fastest real motor lag the lag test allows for, as a fraction of the
        nominal ``tau_m`` (:func:`lag_allowance`; 1: off; the benchmark's plant: 0.67).
    lag_fraction : float
        A hypothesis is not isolated while a faster motor lag could fake at least this
        fraction of its deficit (:func:`lag_explains`).
    onset, onset_healthy, onset_window_s, onset_fall_s : float
        The onset rule (:func:`onset_step`; ``onset`` 0: off): a single rotor whose fit
        fell below ``onset`` and then below ``threshold`` within two to
        ``onset_fall_s`` (s) of ticks, from an exponential mean (time constant
        ``onset_window_s``, s) of at least ``onset_healthy``, is isolated at its first
        tick below the threshold instead of after ``persistence_s``.
    onset_floor, onset_early, onset_margin : float
        The onset rule's band (:func:`onset_band_step`; off when ``onset_early <=
        onset_floor``): a fit in ``[onset_floor, onset_early)`` at the second tick of its
        fall is decided then, unless another free motor's d_hat effectiveness is lower
        by more than ``onset_margin`` (thrust fraction).
    onset_quiet : float
        The onset rule's and its band's quiet test (:func:`quiet_track`, :func:`quiet_before`;
        0: off): a decision of either needs the residual fits to have been steady before the
        fall, the root mean square over the four single rotors of each fit's deviation from
        its exponential mean (time constant ``onset_window_s``), taken at the tick before
        the fall, at most this (thrust fraction). A held or dropped gyro sample makes the
        fits jump tick by tick before its catch-up; a rotor loss falls from steady fits.
    consistent_margin : float
        After ``persistence_s``, a single rotor's first decision waits only while another
        free motor's d_hat effectiveness is lower by more than this (thrust fraction;
        ``LossIsolator.consistent``; an onset decision below ``threshold`` needs the plain
        ordering, which tells held gyro samples apart).
    """

    tau_filter: float = 0.008
    f_floor: float = 0.2
    threshold: float = 0.5
    persistence_s: float = 0.008
    window_s: float = 0.25
    sigma_thrust: float = 7.0
    sigma_torque: float = 0.03
    pair_persistence_s: float = 0.02
    measured_fraction: float = 0.3
    mu_floor: float = -0.5
    complete_loss: float = 0.45
    settled: float = 0.15
    lag_fast: float = 0.5
    lag_fraction: float = 0.5
    onset: float = 0.8
    onset_healthy: float = 0.95
    onset_window_s: float = 0.04
    onset_fall_s: float = 0.012
    onset_floor: float = 0.45
    onset_early: float = 0.58
    onset_margin: float = 0.03
    onset_quiet: float = 0.08
    consistent_margin: float = 0.05


def isolation_params(cfg: dict | None) -> IsolationParams:
    """``IsolationParams`` from a scenario's ``isolation:`` mapping (unknown keys refused)."""
    cfg = dict(cfg or {})
    known = IsolationParams.__dataclass_fields__
    bad = sorted(set(cfg) - set(known))
    if bad:
        raise ConfigError(f'isolation: unknown key(s) {", ".join(bad)} '
                          f'(known: {", ".join(known)})')
    return IsolationParams(**{k: float(v) for k, v in cfg.items()})
