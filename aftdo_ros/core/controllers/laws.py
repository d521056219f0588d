"""Per-channel control laws of the four families and their gains.

Every family maps the tracking error of a double-integrator channel
``y'' = u + d`` (``u`` the commanded acceleration: world m/s^2 for the
position loop, Euler rad/s^2 for the attitude loop) to ``u``. Errors are
``e = y - r``, ``e' = y' - r'`` with ``y, y'`` the loop's input (the shared
estimate, or the raw measurement with ``--estimator none``), except ADRC's.

- ``aftdo`` (AFTDO-FTC, docs/controllers.md)::

      s  = e' + delta e + sigma beta(e)
      u  = r'' - delta e' - sigma beta'(e) e' - d_hat - k s - eta sat(s / phi)
      eta' = gamma_eta max(|s| - s_dz, 0) - kappa_eta (eta - eta_min),
      eta in [eta_min, eta_max]          (adaptive switching gain)

- ``smc``: the same surface and law with ``d_hat = 0`` and a fixed
  ``eta`` (the paper's 0.1); ``smc_robust`` uses ``eta_robust``, set
  above the disturbance bound of the scenarios (docs/controllers.md#tuning-and-presets).
- ``adrc`` (linear ADRC): ``u = r'' - 2 w_c (z2 - r') - w_c^2 (z1 - r) - z3``,
  state feedback on the ESO's states: ``z3 = d_hat`` from the observer and
  ``z1, z2`` the ESO's position and velocity estimates, run in the loop at its
  own period (``position.py``, ``attitude.py``: :func:`eso_states_step`, the
  ESO's pole rule with the bandwidth ``w_o``; docs/controllers.md#adrc).
- ``pid`` (PID with a clamped integral): ``u = r'' - kv e' - kp e - ki I``,
  ``I' = e`` with ``|ki I| <= i_max``; no disturbance estimate. Closed loop on
  ``y'' = u``: ``s^3 + kv s^2 + kp s + ki``, a triple pole at ``-w_c`` for the
  defaults ``kv = 3 w_c``, ``kp = 3 w_c^2``, ``ki = w_c^3``: the integral acts at
  the loop bandwidth, comparable to the observers' (docs/controllers.md#pid).

Common linear bandwidth: for the sliding-mode families the linear region
(``|e| < eps``, ``|s| < phi``) has poles ``-(k + eta/phi)`` and
``-(delta + sigma r1)`` (see ``surfaces.py``). The bandwidth ``w_c`` of a loop is
defined as their geometric mean, computed from the default ``aftdo`` gains of the
preset; unless given, ``adrc`` uses this ``w_c`` (double pole at ``-w_c``) and
``pid`` the triple pole above. All families share the same saturations, rates
and allocator. Each family takes only the gains its law reads
(:data:`FAMILY_KEYS`): a gain given for a family that does not use it is
refused with a ConfigError naming it.
"""
import math

import numpy as np
from numba import njit

from aftdo_ros.core.registry import CONTROLLERS, check_controller
from aftdo_ros.core.errors import ConfigError

from .surfaces import beta, dbeta, sat, linear_poles

FAM_CODE = {'aftdo': 0, 'smc': 1, 'smc_robust': 1, 'adrc': 2, 'pid': 3}
assert tuple(FAM_CODE) == CONTROLLERS

# column layout of the (3, NG) gain array of one loop
GAIN_KEYS = ('delta', 'k', 'sigma', 'a', 'eps', 'phi', 'eta', 'gamma_eta', 'eta_min',
             'eta_max', 'kappa_eta', 's_dz', 'w_c', 'kp', 'kv', 'ki', 'i_max', 'w_o')
G = {k: i for i, k in enumerate(GAIN_KEYS)}
NG = len(GAIN_KEYS)

#: The gains each family's law reads (what a scenario may give it; the tuner's
#: search space). ``w_c`` of ``pid`` sets the defaults of ``kp``, ``kv``, ``ki``.
FAMILY_KEYS = {
    'aftdo': ('delta', 'k', 'sigma', 'a', 'eps', 'phi', 'gamma_eta', 'eta_min', 'eta_max',
              'kappa_eta', 's_dz'),
    'smc': ('delta', 'k', 'sigma', 'a', 'eps', 'phi', 'eta'),
    'smc_robust': ('delta', 'k', 'sigma', 'a', 'eps', 'phi', 'eta_robust'),
    'adrc': ('w_c', 'w_o'),
    'pid': ('w_c', 'kp', 'kv', 'ki', 'i_max'),
}
assert tuple(FAMILY_KEYS) == CONTROLLERS

#: ADRC's ESO-state bandwidth over its loop bandwidth (``w_o = 4 w_c``, inside the
#: ``w_o = 3..5 w_c`` rule of docs/observers.md#eso).
W_O_RATIO = 4.0

# Defaults. Sliding-mode gains of the position loop (delta, k) and of the attitude
# loop (delta, k, sigma) and eta = 0.1 are the paper's Table 2; a, eps, sigma_pos,
# phi and the adaptation constants are not in the paper and chosen here. The dead
# zones s_dz of the adaptive switching gain sit above the sliding variable's noise
# under the benchmark's sensor noise at scale 2 (position s ~ 20 mm/s, attitude
# s ~ 20 mrad/s 1 sigma at scale 1): below them eta stays at eta_min instead of
# winding up on noise (it did: eta at eta_max, rotor commands chattering).
# i_max bounds PID's integral term ki I (m/s^2, rad/s^2): above the fault
# disturbances of the scenarios (paper_b ~0.5 m/s^2, ~0.16 rad/s^2).
DEFAULT_GAINS = {
    'position': {'delta': 1.0, 'k': 5.0, 'sigma': 1.0, 'a': 0.7, 'eps': 0.05, 'phi': 0.2,
                 'eta': 0.1, 'eta_robust': 1.5, 'gamma_eta': 2.0, 'eta_min': 0.1,
                 'eta_max': 2.0, 'kappa_eta': 0.5, 's_dz': 0.3, 'i_max': 2.0},
    'attitude': {'delta': 15.0, 'k': 60.0, 'sigma': 10.0, 'a': 0.7, 'eps': 0.02, 'phi': 0.5,
                 'eta': 0.1, 'eta_robust': 15.0, 'gamma_eta': 50.0, 'eta_min': 0.1,
                 'eta_max': 20.0, 'kappa_eta': 0.5, 's_dz': 0.5, 'i_max': 1.0},
}

# Per-preset replacements of the defaults. The Table 2 attitude gains (poles near
# -60 and -57 rad/s) are far above what the realistic preset's motors
# (tau_m = 25 ms, a pole at -40 rad/s) can follow: every family rings or
# saturates with them. For 'realistic' the attitude loop is tuned to a linear
# bandwidth of ~16.5 rad/s (poles -20.2 and -13.4), 3.4x the position loop's
# ~4.8 rad/s (poles -5.5 and -4.2). On the paper preset (Table 1 inertia 1.25 /
# 2.5 kg m^2 with 2x thrust headroom: at most ~1.5 rad/s^2 roll/pitch and
# ~0.12 rad/s^2 yaw acceleration) the Table 2 gains saturate the rotors from
# the first second and every family loses control; there the attitude loop
# uses k = 5, delta = 2, sigma = 1 (poles -5.2 and -6.2 rad/s) and a robust
# eta of 0.5 rad/s^2 (above scenario B's ~0.16 rad/s^2 attitude disturbance,
# inside the ~1.5 rad/s^2 the motors can produce). Table 2 is
# restored with scenario `gains: {<family>: {attitude: {k: 60.0, delta: 15.0,
# sigma: 10.0}}}`.
# Presets are matched by name (VehicleParams.name): a custom preset file gets the
# Table 2 defaults unless its scenario sets `gains`.
PRESET_GAINS = {
    'realistic': {'attitude': {'delta': 5.0, 'k': 20.0, 'sigma': 2.0}},
    'paper': {'attitude': {'delta': 2.0, 'k': 5.0, 'sigma': 1.0, 'eta_robust': 0.5}},
}


def loop_bandwidth(g: dict) -> float:
    """Linear bandwidth (rad/s) of the AFTDO-FTC law with gains ``g``."""
    p1, p2 = linear_poles(g['delta'], g['k'], g['sigma'], g['a'], g['eps'],
                          g['eta_min'], g['phi'])
    return float(np.sqrt(p1 * p2))


def gain_array(loop: str, family: str, overrides: dict | None = None,
               where: str = 'gains', preset: str | None = None) -> np.ndarray:
    """Build the (3, NG) gain array of one loop for one family.

    Parameters
    ----------
    loop : str
        ``'position'`` or ``'attitude'``.
    family : str
        One of ``registry.CONTROLLERS``.
    overrides : dict, optional
        Values replacing the defaults (a number, or 3 numbers per channel);
        unknown keys raise ConfigError naming ``<where>.<key>``.
    preset : str, optional
        Preset name: its :data:`PRESET_GAINS` replace the defaults first.
    """
    check_controller(family)
    g = dict(DEFAULT_GAINS[loop])
    g.update(PRESET_GAINS.get(preset or '', {}).get(loop, {}))
    mine = FAMILY_KEYS[family]
    for key, value in (overrides or {}).items():
        if key not in g and key not in GAIN_KEYS:
            raise ConfigError(f'{where}.{key}: unknown gain (known: '
                              f'{", ".join(sorted(set(g) | set(GAIN_KEYS)))})')
        if key not in mine:
            raise ConfigError(f'{where}.{key}: the {family} law does not use this gain '
                              f'(its gains: {", ".join(mine)})')
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise ConfigError(f'{where}.{key}: must be a number, got {value!r}') from None
        if arr.ndim == 0:
            g[key] = float(arr)
        elif arr.shape == (3,):
            g[key] = arr
        else:
            raise ConfigError(f'{where}.{key}: need a number or 3 numbers, got {value!r}')
        if not np.all(np.isfinite(arr)) or np.any(arr < 0):
            raise ConfigError(f'{where}.{key}: must be finite and >= 0, got {value!r}')
    a = np.asarray(g['a'])
    if np.any(a <= 0) or np.any(a >= 1):
        raise ConfigError(f'{where}.a: need 0 < a < 1, got {g["a"]!r}')
    for key in ('eps', 'phi'):
        if np.any(np.asarray(g[key]) <= 0):
            raise ConfigError(f'{where}.{key}: must be > 0')
    if family == 'smc_robust':
        g['eta'] = g['eta_robust']
    scalar = {k: float(v) if np.ndim(v) == 0 else float(np.mean(v)) for k, v in g.items()}
    wc = loop_bandwidth(scalar)
    g.setdefault('w_c', wc)
    w = np.asarray(g['w_c'], dtype=float)
    g.setdefault('w_o', W_O_RATIO * w)
    g.setdefault('kv', 3.0 * w)
    g.setdefault('kp', 3.0 * w * w)
    g.setdefault('ki', w ** 3)
    out = np.zeros((3, NG))
    for key in GAIN_KEYS:
        out[:, G[key]] = g[key]
    return out


@njit(cache=True, inline='always')
def channel_law(fam, dt, e, ed, rdd, dhat, gains, eta_state, integ, out):
    """Commanded accelerations ``out`` (3,) of one loop; updates the adaptive
    switching gain ``eta_state`` (3,) and the PID integrator ``integ`` (3,)."""
    for i in range(3):
        gi = gains[i]
        if fam == 2:  # adrc: e, ed from the ESO states z1, z2 (the caller's)
            wc = gi[12]
            out[i] = rdd[i] - 2.0 * wc * ed[i] - wc * wc * e[i] - dhat[i]
            continue
        if fam == 3:  # pid: parallel form, integral term |ki I| <= i_max
            ki = gi[15]
            ii = integ[i] + dt * e[i]
            if ki > 0.0:
                lim = gi[16] / ki
                if ii > lim:
                    ii = lim
                elif ii < -lim:
                    ii = -lim
            integ[i] = ii
            out[i] = rdd[i] - gi[14] * ed[i] - gi[13] * e[i] - ki * ii
            continue
        delta, k, sigma, a, eps, phi = gi[0], gi[1], gi[2], gi[3], gi[4], gi[5]
        s = ed[i] + delta * e[i] + sigma * beta(e[i], a, eps)
        if fam == 0:  # adaptive switching gain
            ex = abs(s) - gi[11]
            deta = -gi[10] * (eta_state[i] - gi[8])
            if ex > 0.0:
                deta += gi[7] * ex
            et = eta_state[i] + dt * deta
            if et < gi[8]:
                et = gi[8]
            elif et > gi[9]:
                et = gi[9]
            eta_state[i] = et
            dh = dhat[i]
        else:
            et = gi[6]
            dh = 0.0
        out[i] = (rdd[i] - delta * ed[i] - sigma * dbeta(e[i], a, eps) * ed[i] - dh
                  - k * s - et * sat(s / phi))


@njit(cache=True, inline='always')
def eso_states_step(dt, y1, y2, acc, w_o, p, angle):
    """One step of ADRC's ESO states ``z1, z2`` of one channel, in place on ``p`` (>= 3,)
    ``[z1, z2, initialised]``: predict with the acceleration ``acc`` = the law's last
    command plus ``z3 = d_hat`` (``y'' = u + d``), correct ``z1`` by ``k1 = 1 - q`` times
    the innovation on ``y1`` and ``z2`` by ``k2 = 1 - q^2`` times the innovation on
    ``y2``, ``q = exp(-w_o dt)`` (the pole rule of ``observers/eso.py``; ``w_o`` rad/s,
    ``dt`` s). ``angle``: ``y1`` is an angle (innovation and ``z1`` wrapped to
    [-pi, pi)). The first call starts from ``y1``, ``y2``."""
    if p[2] == 0.0:
        p[0] = y1
        p[1] = y2
        p[2] = 1.0
        return
    q = math.exp(-w_o * dt)
    z1 = p[0] + dt * p[1] + 0.5 * dt * dt * acc
    z2 = p[1] + dt * acc
    r1 = y1 - z1
    if angle:
        r1 = (r1 + math.pi) % (2.0 * math.pi) - math.pi
    z1 += (1.0 - q) * r1
    if angle:
        z1 = (z1 + math.pi) % (2.0 * math.pi) - math.pi
    p[0] = z1
    p[1] = z2 + (1.0 - q * q) * (y2 - z2)
