"""``control/goal`` and ``control/path``: position_node's goals from ROS at runtime.

Every message is answered on ``control/goal_status`` (JSON ``{"ok", "message",
"source", "t", "apply_at_s", "positions", "yaws"}``), accepted or refused, never
half-applied (:mod:`aftdo_ros.setpoints` checks every pose of a path before
any is scheduled). Times: a setpoint becomes the reference at the first
position tick at or after its stamp (lockstep: sim time, ``/clock``;
realtime: the ROS clock, ``run/info``'s ``stamp_epoch_ns`` + t); a zero
stamp, or one already past, means the next position tick. A stamp after the
end of the run is refused. A path's pose with a zero stamp takes the path's
header stamp. The arena (parameters ``arena_xy_m`` around the scenario's
reference at t = 0, ``arena_z_min_m``, ``arena_z_max_m``) bounds every
position.
"""
import math
from typing import List

from aftdo_ros import messages as m
from aftdo_ros import setpoints as sp
from aftdo_ros import topics as tp
from aftdo_ros.nodes.params import desc


class GoalInput:
    """The goal/path subscriptions, their checks and the schedule of one position_node."""

    def __init__(self, node) -> None:
        self.node = node
        node.declare_parameter('arena_xy_m', 50.0, desc(
            'setpoints (control/goal, control/path): half width of the arena around the '
            'scenario\'s reference at t = 0, m', read_only=True, fmin=0.0, fmax=1e6))
        node.declare_parameter('arena_z_min_m', 0.5, desc(
            'setpoints: lowest altitude, m (odom z)', read_only=True, fmin=-1e6, fmax=1e6))
        node.declare_parameter('arena_z_max_m', 50.0, desc(
            'setpoints: highest altitude, m (odom z)', read_only=True, fmin=-1e6, fmax=1e6))
        gp = node.get_parameter
        p0 = node.scenario.reference_at(0.0)[0]
        self.arena = sp.Arena(center=(float(p0[0]), float(p0[1])),
                              xy_m=float(gp('arena_xy_m').value),
                              z_min_m=float(gp('arena_z_min_m').value),
                              z_max_m=float(gp('arena_z_max_m').value))
        ns = node.get_namespace().strip('/')
        self.frames = ('', tp.FRAME_WORLD) + ((f'{ns}/{tp.FRAME_WORLD}',) if ns else ())
        self.schedule = sp.Schedule()
        self.reference = _Watched(node.scenario, self.schedule, self._on_applied)
        self.last_t = 0.0
        self.duration = float(node.scenario.duration)
        self.accepted = 0
        node.publisher(tp.CONTROL_GOAL_STATUS)
        node.subscribe(tp.CONTROL_GOAL, self._on_goal)
        node.subscribe(tp.CONTROL_PATH, self._on_path)

    # ---------------------------------------------------------------- time
    def _apply_time(self, t_ns: int) -> float:
        """Sim time (s) a setpoint stamped ``t_ns`` applies from (0 or past: the next tick)."""
        if t_ns == 0 or self.node.epoch_ns is None:
            return self.last_t + 1e-9
        return max(self.node.t_of(t_ns), self.last_t + 1e-9)

    def _on_applied(self, t: float, item) -> None:
        self.last_t = t
        if item is not None:
            _t, seq, p, yaw = item
            self.node.get_logger().info(
                f't={t:.3f} s: reference now setpoint #{seq}: ({p[0]:g}, {p[1]:g}, {p[2]:g}) '
                f'm, yaw {math.degrees(yaw):g} deg')

    # ------------------------------------------------------------ messages
    def _reply(self, ok: bool, message: str, source: str, **extra) -> None:
        status = {'ok': ok, 'message': message, 'source': source,
                  't': round(self.last_t, 9), **extra}
        self.node.publish(tp.CONTROL_GOAL_STATUS, m.json_string(status))

    def _refuse(self, topic, source: str, why: str, request=None) -> None:
        self.node.reject(topic, f'refused: {why}')
        self.node.get_logger().warning(f'{source} refused: {why}')
        self._reply(False, why, source, request=request)

    def _poses(self, poses, default_ns: int) -> List[tuple]:
        """Check ``[(stamp ns, frame, p, q), ...]``; return the setpoints or raise ValueError."""
        out = []
        for i, (t_ns, frame, p, q) in enumerate(poses):
            why, yaw = sp.check_setpoint(p, q, frame, self.arena, self.frames)
            if why is None:
                t = self._apply_time(t_ns or default_ns)
                if t > self.duration:
                    why = f'stamp {t:.3f} s is after the end of the run ({self.duration:g} s)'
            if why is not None:
                raise ValueError(why if len(poses) == 1 else f'pose {i}: {why}')
            out.append((t, [float(v) for v in p], yaw))
        return out

    def _schedule(self, topic, source: str, items: List[tuple], request) -> None:
        if len(items) > self.schedule.room():
            self._refuse(topic, source, f'{len(items)} setpoints do not fit: the schedule '
                                        f'takes {self.schedule.room()} more', request)
            return
        for t, p, yaw in items:
            self.schedule.add(t, p, yaw)
        self.accepted += len(items)
        self.node.get_logger().info(
            f'{source} accepted at t={self.last_t:.3f} s: {len(items)} setpoint(s), first '
            f'({items[0][1][0]:g}, {items[0][1][1]:g}, {items[0][1][2]:g}) m from '
            f't={items[0][0]:.3f} s')
        self._reply(True, f'{len(items)} setpoint(s) scheduled', source, request=request,
                    apply_at_s=[round(t, 9) for t, _p, _y in items],
                    positions=[p for _t, p, _y in items],
                    yaws=[round(y, 12) for _t, _p, y in items])

    def _on_goal(self, msg) -> None:
        pose = _pose(msg)
        request = {'stamp_ns': pose[0], 'frame_id': pose[1][:64],
                   'position': [_json_num(v) for v in pose[2]],
                   'orientation': [_json_num(v) for v in pose[3]]}
        try:
            items = self._poses([pose], 0)
        except ValueError as exc:
            self._refuse(tp.CONTROL_GOAL, 'goal', str(exc), request)
            return
        self._schedule(tp.CONTROL_GOAL, 'goal', items, request)

    def _on_path(self, msg) -> None:
        poses = list(msg.poses)
        request = {'stamp_ns': m.from_time(msg.header.stamp),
                   'frame_id': str(msg.header.frame_id)[:64], 'poses': len(poses)}
        if not poses:
            self._refuse(tp.CONTROL_PATH, 'path', 'the path has no poses', request)
            return
        if len(poses) > sp.MAX_PATH_POSES:
            self._refuse(tp.CONTROL_PATH, 'path', f'{len(poses)} poses: at most '
                                                  f'{sp.MAX_PATH_POSES} per path', request)
            return
        head = msg.header.frame_id
        parsed = [(t, f or head, p, q) for t, f, p, q in (_pose(ps) for ps in poses)]
        try:
            items = self._poses(parsed, request['stamp_ns'])
        except ValueError as exc:
            self._refuse(tp.CONTROL_PATH, 'path', str(exc), request)
            return
        self._schedule(tp.CONTROL_PATH, 'path', items, request)

    def stats(self) -> dict:
        """Counts for the node's stats: accepted, pending, superseded setpoints."""
        return {'setpoints_accepted': self.accepted, 'setpoints_pending': len(self.schedule),
                'setpoints_superseded': self.schedule.superseded}


def _json_num(v: float):
    """A float for JSON: itself when finite, else its text (``'nan'``, ``'inf'``)."""
    v = float(v)
    return v if math.isfinite(v) else str(v)


def _pose(msg) -> tuple:
    """``(stamp ns, frame_id, p (3), q (4))`` of a ``geometry_msgs/PoseStamped``."""
    p, q = msg.pose.position, msg.pose.orientation
    return (m.from_time(msg.header.stamp), str(msg.header.frame_id), (p.x, p.y, p.z),
            (q.x, q.y, q.z, q.w))


class _Watched(sp.GoalReference):
    """:class:`~aftdo_ros.setpoints.GoalReference` that reports each tick's time and each
    change of the current setpoint."""

    def __init__(self, scenario, schedule, on_tick) -> None:
        super().__init__(scenario, schedule)
        self._on_tick = on_tick
        self._last = None

    def reference_at(self, t: float):
        """The scenario's or the due setpoint's reference at ``t`` (see the base class)."""
        out = super().reference_at(t)
        cur = self.schedule.current
        self._on_tick(t, cur if cur is not self._last else None)
        self._last = cur
        return out
