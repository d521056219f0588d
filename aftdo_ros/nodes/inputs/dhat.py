"""``observer/disturbance``: the disturbance estimate of the two controller nodes."""
from typing import Optional

import numpy as np

from aftdo_ros import messages, topics
from aftdo_ros.nodes.inbox import Inbox


class DhatInput:
    """The disturbance estimate d_hat (6,) of a tick, optional input of a controller node.

    Lockstep: the tick waits for the estimate stamped ``t_k`` at most
    ``optional_timeout_s`` (the node's :meth:`missing` lists it as optional);
    on a timeout the observer is marked :attr:`stale` and the controller runs
    without compensation (``None``) without waiting again until an estimate
    arrives. Realtime: the newest estimate if its stamp lags ``t_k`` by at
    most ``stale_periods`` control periods, else None. With ``observer:
    none`` there is never an estimate.

    Parameters
    ----------
    node : TickNode
        The owner (its ``observer``, ``lockstep``, ``stale_periods``,
        ``tc_ns``, ``subscribe``, ``event``, ``pump``).
    """

    def __init__(self, node) -> None:
        self.node = node
        self.inbox = Inbox()
        #: True while the estimate is not waited for (timed out, or no observer)
        self.stale = node.observer == 'none'
        node.subscribe(topics.OBSERVER_DISTURBANCE, self.on_message)

    def on_message(self, msg) -> None:
        """Store an estimate; one after a stale period resumes the compensation."""
        node = self.node
        d = messages.disturbance_from_accel(msg)
        if not node.finite_or_reject(topics.OBSERVER_DISTURBANCE, d):
            return
        self.inbox.put(messages.from_time(msg.header.stamp), d)
        if self.stale and node.observer != 'none':
            node.get_logger().info('disturbance estimate back: compensation resumed')
            self.stale = False
        if node.lockstep:
            node.pump()

    def missing(self, t_ns: int) -> list:
        """Return ``[(topic name, False)]`` while the estimate of tick ``t_ns`` is awaited."""
        if self.stale or self.inbox.has(t_ns):
            return []
        return [(topics.OBSERVER_DISTURBANCE.name, False)]

    def for_tick(self, t_ns: int, missing: list) -> Optional[np.ndarray]:
        """Return d_hat for tick ``t_ns`` or None (stale / none), updating :attr:`stale`.

        ``missing``: the inputs of the tick that timed out (lockstep).
        """
        node = self.node
        if node.observer == 'none':
            return None
        if node.lockstep:
            d = self.inbox.get(t_ns)
            self.inbox.drop_before(t_ns)
            if d is None and any(n == topics.OBSERVER_DISTURBANCE.name for n, _r in missing):
                self.stale = True
                node.event('dhat_stale', 'disturbance estimate stale: running without '
                           'compensation')
            return d
        if self.inbox.fresh(t_ns, node.stale_periods * node.tc_ns):
            return self.inbox.latest
        node.event('dhat_stale', 'disturbance estimate stale: running without compensation')
        return None
