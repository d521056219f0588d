"""``control/motor_cmd``: the previous tick's command of the estimator and observer nodes."""
from typing import Optional

import numpy as np

from aftdo_ros import messages, topics
from aftdo_ros.nodes.inbox import Inbox


class CommandInput:
    """The command (4,) rad/s applied over ``[t_{k-1}, t_k]``: the one stamped ``t_{k-1}``.

    Lockstep: tick k waits for the command of tick k - 1 (the node's
    :meth:`missing` lists it as required; none at tick 0); on a timeout the
    last command taken is kept. Realtime: the newest command. Before any
    command (tick 0): the hover speed (the plant starts at hover).

    Parameters
    ----------
    node : TickNode
        The owner (its ``scenario``, ``lockstep``, ``tick_of``, ``tick_stamp``,
        ``subscribe``, ``speeds_or_reject``, ``pump``).
    """

    def __init__(self, node) -> None:
        self.node = node
        self.inbox = Inbox()
        #: the command of the tick (rad/s): the hover speed before the first
        self.cmd = np.full(4, float(node.scenario.params.hover_speed))
        #: stamp (ns) of :attr:`cmd`; None for the hover command
        self.stamp_ns: Optional[int] = None
        node.subscribe(topics.CONTROL_MOTOR_CMD, self.on_message)

    def on_message(self, msg) -> None:
        """Store a command (a malformed one is rejected by the node)."""
        node = self.node
        cmd = node.speeds_or_reject(topics.CONTROL_MOTOR_CMD, msg)
        if cmd is not None:
            self.inbox.put(messages.from_time(msg.header.stamp), cmd)
            if node.lockstep:
                node.pump()

    def missing(self, t_ns: int) -> list:
        """Return ``[(topic name, True)]`` while the command of the tick before ``t_ns``
        is awaited (lockstep; none at tick 0)."""
        node = self.node
        k = node.tick_of(t_ns)
        if k == 0 or self.inbox.has(node.tick_stamp(k - 1)):
            return []
        return [(topics.CONTROL_MOTOR_CMD.name, True)]

    def for_tick(self, t_ns: int) -> np.ndarray:
        """Take the command for tick ``t_ns`` into :attr:`cmd` (and :attr:`stamp_ns`)
        and return it (lockstep: the one stamped at the tick before, else the last
        taken; realtime: the newest)."""
        node = self.node
        if node.lockstep:
            k = node.tick_of(t_ns)
            if k > 0:
                prev_ns = node.tick_stamp(k - 1)
                prev = self.inbox.get(prev_ns)
                if prev is not None:
                    self.cmd, self.stamp_ns = prev, prev_ns
                self.inbox.drop_before(prev_ns)
        elif self.inbox.latest is not None:
            self.cmd, self.stamp_ns = self.inbox.latest, self.inbox.latest_ns
        return self.cmd
