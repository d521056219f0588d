"""Batched takes: subscriptions outside every executor, read by a periodic drain.

An executor's subscription wakes the executor's thread once per message (the
``EventsExecutor`` is notified from the DDS receive thread for each sample):
the recorder's main thread woke about 7 800 times a second in a lockstep
composed graph. A :class:`Drain` subscription is an rcl subscription that no
executor waits on: DDS keeps what arrives in the reader's history (keep last
``depth``), and :meth:`Drain.drain`, called by the recorder's loop every
``drain_period``, takes every subscription until it is empty and hands the
messages on in the order they were received (the receive timestamp of each
sample's message info), so one wake-up reads a whole batch. The
subscriptions are ordinary DDS readers: they are matched, counted by the
readiness handshake and listed by ``ros2 topic info`` as before.
"""
from typing import Callable, List, Tuple

from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.type_support import check_is_valid_msg_type

#: ``on_message(data, received_ns, source_ns)``: the CDR bytes, the wall time the
#: sample was received and the publisher's source timestamp, ns since the epoch
OnMessage = Callable[[bytes, int, int], None]


class Drain:
    """Raw subscriptions of one node that are read in batches (see the module docstring)."""

    def __init__(self, node):
        self.node = node
        self._subs: List[Tuple[object, type, OnMessage]] = []

    def subscribe(self, msg_type, topic: str, qos_profile, on_message: OnMessage):
        """Create a raw subscription on ``topic`` read by :meth:`drain`; return its handle.

        ``qos_profile`` : ``rclpy.qos.QoSProfile`` (its depth bounds what one
        drain period may receive without loss on a keep-last history).
        """
        check_is_valid_msg_type(msg_type)     # imports the type support if not yet done
        with self.node.handle:
            handle = _rclpy.Subscription(self.node.handle, msg_type, topic,
                                         qos_profile.get_c_qos_profile())
        self._subs.append((handle, msg_type, on_message))
        return handle

    def drain(self, limit: int = 100000) -> int:
        """Take every subscription until empty (at most ``limit`` each); return how many.

        The messages of all subscriptions are handed to their ``on_message`` in
        the order of their receive timestamps (ties: subscription order).
        """
        batch = []
        for handle, msg_type, on_message in self._subs:
            take = handle.take_message
            with handle:
                for _ in range(limit):
                    got = take(msg_type, True)
                    if got is None:
                        break
                    info = got[1]
                    batch.append((info.get('received_timestamp') or 0, on_message, got[0],
                                  info.get('source_timestamp') or 0))
        batch.sort(key=_received)
        for received, on_message, data, source in batch:
            on_message(data, received, source)
        return len(batch)

    def destroy(self) -> None:
        """Destroy every subscription (before the node is destroyed)."""
        for handle, _, _ in self._subs:
            handle.destroy_when_not_in_use()
        self._subs = []


def _received(item) -> int:
    return item[0]
