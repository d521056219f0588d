"""``control/attitude_setpoint`` and ``control/thrust_setpoint``: the attitude node's setpoints."""
from typing import Callable, Optional

import numpy as np

from aftdo_ros import messages, topics
from aftdo_ros.nodes.inbox import Inbox


class SetpointsInput:
    """The attitude setpoint q_d (4,) and the thrust setpoint (N) of the position loop.

    Required on position ticks (k a multiple of ``position_every``): the
    node's :meth:`missing` lists them, so lockstep waits ``input_timeout_s``
    wall, then reuses the last setpoints; between position ticks the last
    setpoints hold (:attr:`q_d`, :attr:`thrust`). Non-finite setpoints are
    rejected and the previous ones kept. ``on_new()`` is called after every
    setpoint stored.
    """

    #: both come from position_node: one dead publisher, one timeout (``stale_groups``)
    STALE_GROUP = (topics.CONTROL_ATTITUDE_SETPOINT.name, topics.CONTROL_THRUST_SETPOINT.name)

    def __init__(self, node, on_new: Callable[[], None]) -> None:
        self.node = node
        self.on_new = on_new
        self.attitude = Inbox()
        self.thrust_in = Inbox()
        #: the setpoints held (the last ones taken), None before the first
        self.q_d: Optional[np.ndarray] = None
        self.thrust: Optional[float] = None
        node.subscribe(topics.CONTROL_ATTITUDE_SETPOINT, self.on_attitude)
        node.subscribe(topics.CONTROL_THRUST_SETPOINT, self.on_thrust)

    def on_attitude(self, msg) -> None:
        """Store an attitude setpoint (quaternion, x y z w)."""
        q = messages.quaternion_from_msg(msg)
        if self.node.finite_or_reject(topics.CONTROL_ATTITUDE_SETPOINT, q):
            self.attitude.put(messages.from_time(msg.header.stamp), q)
            self.on_new()

    def on_thrust(self, msg) -> None:
        """Store a thrust setpoint (N, body z)."""
        f = np.array([messages.thrust_from_msg(msg)])
        if self.node.finite_or_reject(topics.CONTROL_THRUST_SETPOINT, f):
            self.thrust_in.put(messages.from_time(msg.header.stamp), float(f[0]))
            self.on_new()

    def any_latest(self) -> bool:
        """True once both setpoints were received (realtime: a deferred tick can run)."""
        return self.attitude.latest is not None and self.thrust_in.latest is not None

    def missing(self, t_ns: int) -> list:
        """Return the setpoints of position tick ``t_ns`` not yet received (required)."""
        node = self.node
        miss = []
        if node.tick_of(t_ns) % node.position_every == 0:
            if not self.attitude.has(t_ns):
                miss.append((topics.CONTROL_ATTITUDE_SETPOINT.name, True))
            if not self.thrust_in.has(t_ns):
                miss.append((topics.CONTROL_THRUST_SETPOINT.name, True))
        return miss

    def take(self, t_ns: int) -> bool:
        """Hold the setpoints of tick ``t_ns`` (lockstep: its stamp; realtime: the newest).

        A setpoint not received keeps the held one. Returns True when both are held.
        """
        if self.node.lockstep:
            q, f = self.attitude.get(t_ns), self.thrust_in.get(t_ns)
            self.attitude.drop_before(t_ns)
            self.thrust_in.drop_before(t_ns)
        else:
            q, f = self.attitude.latest, self.thrust_in.latest
        if q is not None:
            self.q_d = q
        if f is not None:
            self.thrust = f
        return self.q_d is not None and self.thrust is not None
