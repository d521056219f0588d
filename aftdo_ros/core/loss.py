"""The loss-of-control rule (docs/metrics.md#loss-of-control), its reason strings, in one place.

A run has lost control at the first tick where any of these holds:

- **tilt**: the angle between body z and world z exceeds 90 deg
  (``R[2, 2] = 1 - 2 (q_x^2 + q_y^2) < 0``; reason :data:`REASON_TILT`);
- **ground**: the true altitude is below the ground, ``z < ground_z`` (m;
  reason :func:`reason_ground`);
- **saturation**: some nominal rotor speed command sits at a speed limit
  (``omega_min`` or ``omega_max``, within ``1e-6`` relative) continuously
  for more than ``saturation_limit_s`` (default 2 s; the event time is the
  first tick past the limit; reason :func:`reason_saturation`); a rotor the
  reduced-attitude mode has switched off (isolated as lost, commanded to
  zero on purpose) is not a saturated actuator and does not count, and
  neither is a remaining rotor the mode commands to its minimum (the
  opposite rotor's trim thrust is zero at low spin by design, and the
  allocation puts a rotor at zero thrust on purpose): in the mode only the
  upper limit counts;
- a non-finite state (:data:`REASON_NONFINITE`; the simulation cannot go on).

Tilt, ground and non-finite are *crashes* (nothing after them is meaningful:
the offline simulator and ``sim_node`` stop there when ``stop_on_loss``); a
saturation event is reported and the run goes on.

Two forms of the same rule: :class:`LossMonitor` steps tick by tick (the
offline simulator and ``sim_node``, with the numba kernel :func:`tick_check`),
:func:`loss_of_control` evaluates a whole recorded run at once (the metrics);
``test_metrics.py`` checks that they agree.
"""
from typing import List, Optional, Tuple

from numba import njit
import numpy as np

#: Reason of a tilt above 90 deg.
REASON_TILT = 'tilt > 90 deg'
#: Reason of a non-finite state.
REASON_NONFINITE = 'non-finite state'
#: Default continuous saturation time that counts as a loss of control, s.
SATURATION_LIMIT_S = 2.0
#: Relative tolerance of "at a speed limit".
SATURATION_TOL = 1e-6

#: Codes of :func:`tick_check` (crash part; +10 when a command is at a limit).
CODE_TILT, CODE_GROUND, CODE_NONFINITE, CODE_SATURATED = 1, 2, 3, 10


def reason_ground(ground_z: float) -> str:
    """Reason of a true altitude below ``ground_z`` (m)."""
    return f'altitude below ground (z < {ground_z:g} m)'


def reason_saturation(limit_s: float) -> str:
    """Reason of a continuous saturation longer than ``limit_s`` (s)."""
    return f'rotor saturation for over {limit_s:g} s'


def crash_reason(code: int, ground_z: float) -> Optional[str]:
    """Reason string of the crash part of a :func:`tick_check` or :func:`crash_code`
    code (None: no crash)."""
    crash = code % 10
    if crash == CODE_TILT:
        return REASON_TILT
    if crash == CODE_GROUND:
        return reason_ground(ground_z)
    if crash == CODE_NONFINITE:
        return REASON_NONFINITE
    return None


def saturation_tol(w_hi: float) -> float:
    """Absolute tolerance (rad/s) of "at a speed limit" for the upper limit ``w_hi``."""
    return SATURATION_TOL * max(abs(w_hi), 1.0)


@njit(cache=True, inline='always')
def crash_code(x, ground_z):
    """Crash test of the true state ``x`` (17,): 3 non-finite, 1 tilt > 90 deg, 2 below
    ``ground_z`` (m), 0 none."""
    for i in range(x.shape[0]):
        if not np.isfinite(x[i]):
            return 3
    if 1.0 - 2.0 * (x[6] * x[6] + x[7] * x[7]) < 0.0:
        return 1
    if x[2] < ground_z:
        return 2
    return 0


@njit(cache=True, inline='always')
def tick_check(x, cmd, w_lo, w_hi, tol, ground_z, off, mode_on):
    """Per-tick checks of the true state ``x`` (17,) and nominal command ``cmd`` (4,).

    Returns :func:`crash_code`, plus 10 when a command is within ``tol`` of a
    speed limit (e.g. 10 = only saturated; a non-finite state returns 3);
    rotors with ``off[i]`` (4,) bool (switched off by the mode) are not tested,
    and with ``mode_on`` (the reduced-attitude mode flies) only the upper limit is.
    """
    code = crash_code(x, ground_z)
    if code == 3:
        return 3
    for i in range(4):
        if off[i]:
            continue
        if cmd[i] >= w_hi - tol or (not mode_on and cmd[i] <= w_lo + tol):
            return code + 10
    return code


class LossMonitor:
    """The rule, tick by tick.

    Parameters
    ----------
    omega_min, omega_max : float
        Rotor speed limits, rad/s.
    saturation_limit_s : float
        Continuous saturation that counts as a loss of control, s.
    ground_z : float
        Ground altitude, m (world z).
    stop_on_crash : bool
        The caller ends the run at a crash, so the saturation test of the
        crash tick is skipped (a run that goes on keeps testing it).

    Attributes
    ----------
    events : list of (t, reason)
        Every event found so far (a saturation event at most once).
    """

    def __init__(self, omega_min: float, omega_max: float,
                 saturation_limit_s: float = SATURATION_LIMIT_S, ground_z: float = 0.0,
                 stop_on_crash: bool = True) -> None:
        self.w_lo, self.w_hi = float(omega_min), float(omega_max)
        self.tol = saturation_tol(self.w_hi)
        self.sat_limit = float(saturation_limit_s)
        self.ground_z = float(ground_z)
        self.stop_on_crash = bool(stop_on_crash)
        self.events: List[Tuple[float, str]] = []
        self._sat_since: Optional[float] = None
        self._sat_reported = False
        self._no_off = np.zeros(4, dtype=np.bool_)

    def check(self, t: float, x: np.ndarray, cmd: np.ndarray, off=None,
              mode_on: bool = False) -> int:
        """Check tick ``t`` (s): true state ``x`` (17,), nominal command ``cmd`` (4,) rad/s.

        ``off`` (4,) bool, optional: rotors switched off by the reduced-attitude
        mode (not tested for saturation); ``mode_on``: the mode flies (the lower
        limit is not tested). Returns the crash code (0 none, 1 tilt,
        2 ground, 3 non-finite); a crash is appended to :attr:`events`, and so is
        a saturation over the limit (once), which does not count as a crash.
        """
        return self.feed(t, tick_check(x, cmd, self.w_lo, self.w_hi, self.tol, self.ground_z,
                                       self._no_off if off is None else off,
                                       bool(mode_on)))

    def feed(self, t: float, code: int) -> int:
        """:meth:`check` with the :func:`tick_check` code of tick ``t`` already known."""
        crash = code % 10
        if crash:
            self.events.append((t, crash_reason(crash, self.ground_z)))
            if self.stop_on_crash or crash == CODE_NONFINITE:
                return crash
        if code >= CODE_SATURATED:
            if self._sat_since is None:
                self._sat_since = t
            elif not self._sat_reported and t - self._sat_since > self.sat_limit:
                self.events.append((t, reason_saturation(self.sat_limit)))
                self._sat_reported = True
        else:
            self._sat_since = None
        return crash

    def feed_codes(self, codes: np.ndarray, dt: float) -> bool:
        """Feed the codes of ticks ``0, 1, ...`` (``t = k * dt``) of a whole run, as
        :meth:`feed` tick by tick (ticks with code 0 after a 0 change nothing, so
        they are skipped); return True if the run stops at a crash."""
        codes = np.asarray(codes)
        nz = np.flatnonzero(codes)
        resets = nz + 1
        ticks = np.union1d(nz, resets[resets < codes.shape[0]])
        for k in ticks.tolist():
            crash = self.feed(k * dt, int(codes[k]))
            if crash and (self.stop_on_crash or crash == CODE_NONFINITE):
                return True
        return False

    def summary(self) -> dict:
        """``{"lost": bool, "time_s": float | None, "reason": str | None,
        "events": [(t, reason), ...]}`` (the first event wins)."""
        first = min(self.events, key=lambda e: e[0]) if self.events else None
        return {'lost': first is not None, 'time_s': None if first is None else float(first[0]),
                'reason': None if first is None else first[1],
                'events': [(float(a), b) for a, b in self.events]}


def off_mask(t: np.ndarray, mode_events) -> Optional[np.ndarray]:
    """Rotors switched off by the reduced-attitude mode, (N, 4) bool over the ticks ``t``.

    From each ``mode_events`` entry (``{"t": s, "motors": [1..4], ...}``) on, its
    motors are off (the tick of the switch included, as :class:`LossMonitor` in
    the simulator); None without events.
    """
    if not mode_events:
        return None
    t = np.asarray(t, dtype=float)
    off = np.zeros((t.shape[0], 4), dtype=bool)
    for ev in mode_events:
        on = t >= float(ev['t']) - 1e-9
        for m in ev.get('motors', []):
            off[on, int(m) - 1] = True
    return off


def mode_mask(t: np.ndarray, mode_events) -> Optional[np.ndarray]:
    """Ticks (N,) bool at which the reduced-attitude mode flies (from its first event on,
    the tick of the switch included); None without events."""
    if not mode_events:
        return None
    return np.asarray(t, dtype=float) >= min(float(ev['t']) for ev in mode_events) - 1e-9


def saturated_rotors(motor_cmd: np.ndarray, limits: Optional[tuple],
                     off: Optional[np.ndarray] = None,
                     mode: Optional[np.ndarray] = None) -> Optional[np.ndarray]:
    """Per rotor and tick (N, 4) bool: command ``motor_cmd`` (N, 4) rad/s at a speed limit
    as the rule counts it; None without ``limits`` ``(omega_min, omega_max)``.

    ``off`` (N, 4) bool, optional: rotors switched off by the mode (:func:`off_mask`),
    not counted; ``mode`` (N,) bool, optional (:func:`mode_mask`): ticks where the mode
    flies, at which only the upper limit counts."""
    if limits is None:
        return None
    lo, hi = limits
    tol = saturation_tol(hi)
    at_lo = motor_cmd <= lo + tol
    if mode is not None:
        at_lo = at_lo & ~np.asarray(mode, dtype=bool)[:, None]
    at = (motor_cmd >= hi - tol) | at_lo
    if off is not None:
        at = at & ~off
    return at


def saturated(motor_cmd: np.ndarray, limits: Optional[tuple],
              off: Optional[np.ndarray] = None,
              mode: Optional[np.ndarray] = None) -> Optional[np.ndarray]:
    """Ticks (N,) bool with some command ``motor_cmd`` (N, 4) at a limit; None without limits
    (``off`` and ``mode`` as :func:`saturated_rotors`)."""
    at = saturated_rotors(motor_cmd, limits, off, mode)
    return None if at is None else np.any(at, axis=1)


def longest_run_s(t: np.ndarray, flag: np.ndarray) -> float:
    """Longest stretch (s) of consecutive ticks ``t`` (N,) with ``flag`` (N,) bool true,
    measured as the rule does: last tick minus first tick of the stretch."""
    flag = np.asarray(flag, dtype=bool)
    if not np.any(flag):
        return 0.0
    edges = np.diff(np.concatenate([[0], flag.astype(np.int8), [0]]))
    starts = np.flatnonzero(edges == 1)
    stops = np.flatnonzero(edges == -1) - 1
    return float(np.max(t[stops] - t[starts]))


def longest_saturation(t: np.ndarray, motor_cmd: np.ndarray, limits: Optional[tuple],
                       off: Optional[np.ndarray] = None,
                       mode: Optional[np.ndarray] = None) -> Optional[list]:
    """Longest continuous saturation (s) of each rotor, as the rule counts it (4 floats);
    None without ``limits`` (arguments as :func:`saturated_rotors`)."""
    at = saturated_rotors(motor_cmd, limits, off, mode)
    if at is None:
        return None
    return [longest_run_s(np.asarray(t, dtype=float), at[:, i]) for i in range(4)]


def loss_of_control(t: np.ndarray, tilt_cos: np.ndarray, z: np.ndarray,
                    motor_cmd: np.ndarray, *, limits: Optional[tuple] = None,
                    ground_z: float = 0.0,
                    saturation_limit_s: float = SATURATION_LIMIT_S,
                    off: Optional[np.ndarray] = None,
                    mode: Optional[np.ndarray] = None) -> tuple:
    """The rule over a whole run; return ``(lost, time_s | None, reason | None)``.

    Parameters
    ----------
    t : ndarray (N,)
        Tick times, s.
    tilt_cos : ndarray (N,)
        Cosine of the tilt (``R[2, 2]``; ``cos(roll) cos(pitch)``).
    z : ndarray (N,)
        True altitude, m.
    motor_cmd : ndarray (N, 4)
        Nominal rotor speed commands, rad/s.
    limits : (omega_min, omega_max), optional
        Speed limits, rad/s; without them saturation is not checked.
    ground_z, saturation_limit_s : float
        As :class:`LossMonitor`.
    off : ndarray (N, 4) bool, optional
        Rotors switched off by the reduced-attitude mode (:func:`off_mask`).
    mode : ndarray (N,) bool, optional
        Ticks where the mode flies (:func:`mode_mask`): only the upper limit counts.
    """
    found = []
    k = np.flatnonzero(tilt_cos < 0.0)
    if k.size:
        found.append((float(t[k[0]]), REASON_TILT))
    k = np.flatnonzero(z < ground_z)
    if k.size:
        found.append((float(t[k[0]]), reason_ground(ground_z)))
    sat = saturated(motor_cmd, limits, off, mode)
    if sat is not None and np.any(sat):
        edges = np.diff(np.concatenate([[0], sat.astype(np.int8), [0]]))
        starts = np.flatnonzero(edges == 1)
        stops = np.flatnonzero(edges == -1)  # exclusive
        for s0, s1 in zip(starts, stops):
            seg_t = t[s0:s1]
            over = np.flatnonzero(seg_t - t[s0] > saturation_limit_s)
            if over.size:
                found.append((float(seg_t[over[0]]), reason_saturation(saturation_limit_s)))
                break
    if not found:
        return False, None, None
    t_loc, reason = min(found, key=lambda e: e[0])
    return True, t_loc, reason
