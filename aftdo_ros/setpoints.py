"""Setpoints from ROS: goals and trajectories checked, scheduled by time, applied per tick.

Pure Python + numpy (no rclpy): position_node's ROS glue is
:mod:`aftdo_ros.nodes.inputs.goals`.

A setpoint is a position (m, ``odom``, ENU) and a yaw (rad) that becomes the
raw position reference from its time on (zero-order hold: velocity and
acceleration references 0, as a hover point); the position stage's reference
shaper (``core.controllers.shaper``) turns the jump into a speed- and
acceleration-limited move, as for a scenario's step. ``control/goal`` gives one,
``control/path`` (``nav_msgs/Path``) one per pose. Each is checked
(:func:`check_setpoint`): finite numbers, a unit-normable quaternion, the
``odom`` frame, inside the arena (:class:`Arena`); a refused message changes
nothing. Accepted setpoints go into a :class:`Schedule` in time order (none
replaced, none dropped: the schedule is bounded and refuses past its
capacity) and :class:`GoalReference` returns the newest one due at ``t``,
else the scenario's own reference.
"""
from bisect import insort
from dataclasses import dataclass
import math
from typing import List, Optional, Sequence, Tuple

import numpy as np

#: setpoints a schedule holds (pending and applied); more are refused
MAX_SETPOINTS = 10000
#: poses a single Path may carry
MAX_PATH_POSES = 1000


@dataclass(frozen=True)
class Arena:
    """Where a setpoint may lie: ``|x|, |y| <= xy_m`` around ``center``, ``z_min <= z <= z_max``.

    Attributes
    ----------
    center : tuple of 2 float
        Arena centre (x, y), m, ``odom``: the scenario's reference at t = 0.
    xy_m : float
        Half width, m.
    z_min_m, z_max_m : float
        Altitude range, m (``odom`` z, up).
    """

    center: Tuple[float, float] = (0.0, 0.0)
    xy_m: float = 50.0
    z_min_m: float = 0.5
    z_max_m: float = 50.0

    def contains(self, p: Sequence[float]) -> Optional[str]:
        """Return why ``p`` (3,) m lies outside the arena, or None when inside."""
        dx, dy = p[0] - self.center[0], p[1] - self.center[1]
        if abs(dx) > self.xy_m or abs(dy) > self.xy_m:
            return (f'position ({p[0]:g}, {p[1]:g}) m is outside the arena: |x - '
                    f'{self.center[0]:g}|, |y - {self.center[1]:g}| <= {self.xy_m:g} m')
        if not self.z_min_m <= p[2] <= self.z_max_m:
            return (f'altitude {p[2]:g} m is outside the arena: {self.z_min_m:g} <= z <= '
                    f'{self.z_max_m:g} m')
        return None


def yaw_of(q: Sequence[float]) -> float:
    """Return the yaw (rad, ZYX) of a quaternion ``[x, y, z, w]`` (any non-zero norm)."""
    x, y, z, w = (float(v) for v in q)
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def check_setpoint(p: Sequence[float], q: Sequence[float], frame: str, arena: Arena,
                   frames: Sequence[str] = ('', 'odom')) -> Tuple[Optional[str], float]:
    """Check one setpoint; return ``(reason refused or None, yaw rad)``.

    Parameters
    ----------
    p : sequence of 3 float
        Position, m, ``odom``.
    q : sequence of 4 float
        Orientation ``[x, y, z, w]``; only its yaw is used. All zeros means
        yaw 0 (an unset orientation).
    frame : str
        ``header.frame_id``: one of ``frames`` (``''`` is taken as ``odom``).
    arena : Arena
    """
    if frame not in frames:
        return f'frame_id {frame!r} is not {" or ".join(repr(f) for f in frames if f)}', 0.0
    vals = [float(v) for v in p] + [float(v) for v in q]
    if not all(math.isfinite(v) for v in vals):
        return 'non-finite value (NaN or inf) in the position or orientation', 0.0
    n = math.sqrt(sum(v * v for v in q))
    if n == 0.0:
        yaw = 0.0
    elif abs(n - 1.0) > 0.1:
        return f'orientation is not a unit quaternion (norm {n:.3g})', 0.0
    else:
        yaw = yaw_of(q)
    why = arena.contains([float(v) for v in p])
    return why, yaw


class Schedule:
    """Setpoints in time order; :meth:`at` gives the newest one due (see module docstring)."""

    def __init__(self, capacity: int = MAX_SETPOINTS) -> None:
        self.capacity = int(capacity)
        self._items: List[tuple] = []   # (t, seq, p (3,), yaw)
        self._seq = 0
        #: the setpoint of the last :meth:`at` (``(t, seq, p, yaw)``), None before the first
        self.current: Optional[tuple] = None
        #: setpoints that were due and done with (superseded by a newer due one)
        self.superseded = 0

    def __len__(self) -> int:
        return len(self._items)

    def room(self) -> int:
        """Return how many more setpoints the schedule takes."""
        return self.capacity - len(self._items)

    def add(self, t: float, p: Sequence[float], yaw: float) -> int:
        """Schedule ``p`` (3,) m, ``yaw`` rad from time ``t`` s on; return its sequence number.

        Ties are kept in arrival order. Raises ``OverflowError`` when full.
        """
        if self.room() <= 0:
            raise OverflowError(f'the schedule holds {self.capacity} setpoints already')
        self._seq += 1
        insort(self._items, (float(t), self._seq, tuple(float(v) for v in p), float(yaw)))
        return self._seq

    def at(self, t: float) -> Optional[Tuple[np.ndarray, float, float]]:
        """Return ``(p (3,), yaw, since s)`` of the newest setpoint due at ``t``, or None.

        The setpoints due before it are done with: dropped, counted in
        ``superseded``; :attr:`current` is the one returned.
        """
        due = 0
        while due < len(self._items) and self._items[due][0] <= t + 1e-12:
            due += 1
        if due == 0:
            return None
        if due > 1:
            self.superseded += due - 1
            del self._items[:due - 1]
        self.current = self._items[0]
        return np.array(self.current[2]), self.current[3], self.current[0]


class GoalReference:
    """A scenario whose ``reference_at`` follows a :class:`Schedule` once a setpoint is due.

    Everything else is the wrapped scenario's (attribute access is forwarded),
    so it stands in for the scenario inside ``core.pipeline.PositionStage``.
    """

    def __init__(self, scenario, schedule: Schedule) -> None:
        self._scenario = scenario
        self.schedule = schedule

    def __getattr__(self, name):
        return getattr(self._scenario, name)

    def reference_at(self, t: float):
        """``(p (3) m, v (3) m/s, a (3) m/s^2, yaw rad)`` at ``t``: the due setpoint or the
        scenario's reference."""
        sp = self.schedule.at(t)
        if sp is None:
            return self._scenario.reference_at(t)
        p, yaw, _since = sp
        return p, np.zeros(3), np.zeros(3), yaw
