"""The measurement of a tick node, with the realtime truth fallback on ``sim/odom``.

The measurement of a controller node is ``sensors/odom``, or ``estimator/odom`` (the
shared estimate) in a run with ``estimator: shared``
(:func:`aftdo_ros.topics.measurement_topic`); estimator_node's is ``sensors/odom``.
"sensors/odom" below stands for the node's measurement topic.
"""
import time
from typing import Callable, Optional

import numpy as np

from aftdo_ros import messages, topics
from aftdo_ros.nodes.graph_node import read_lazy
from aftdo_ros.nodes.parameters import desc


class MeasurementInput:
    """The measured state y of each tick, ``on_measurement(t_ns, y)`` called once per tick.

    Realtime: fly on the true state (``sim/odom``) while ``sensors/odom`` is
    silent. The fault injector makes ``sensors/odom`` from ``sim/odom``, so a
    stalled or dead injector would leave the controllers without a
    measurement and the plant would cut the motors after ``hold_s``. When no
    ``sensors/odom`` came for ``truth_fallback_s`` of wall time (parameter
    declared here, default 0.1 s; 0 = never; lockstep never), the ticks run on
    ``sim/odom``, the true state without sensor faults or noise (event
    ``truth_fallback``, :attr:`truth_ticks`, ``truth_ticks`` in the stats,
    reported by ``aftdo run``). :meth:`poll` subscribes to ``sim/odom`` at its
    first call in a realtime run, so the subscription is matched before it is
    needed; its messages are dropped while ``sensors/odom`` arrives. The first
    ``sensors/odom`` that arrives again ends the fallback. Either way a
    measurement stamped at or before the newest one processed is dropped, so
    no tick runs twice.

    The node calls :meth:`poll` from its own ``poll`` and adds :meth:`stats`
    to its stats.

    Parameters
    ----------
    node : TickNode
        The owner.
    on_measurement : callable
        ``on_measurement(t_ns, y)``: the tick's stamp (ns) and measurement (13,).
    topic : Topic, optional
        The measurement topic (default: the controllers',
        :func:`aftdo_ros.topics.measurement_topic` of the run's estimator).
    """

    def __init__(self, node, on_measurement: Callable[[int, np.ndarray], None],
                 topic: Optional[topics.Topic] = None) -> None:
        self.node = node
        node.declare_parameter('truth_fallback_s', 0.1, desc(
            'realtime: wall seconds without the measurement (sensors/odom, or estimator/odom '
            'in a controller with the shared estimator) after which the node runs on '
            'sim/odom (the true state) until the measurement arrives again; 0 = never',
            read_only=True, fmin=0.0, fmax=60.0))
        self.truth_fallback_s = float(node.get_parameter('truth_fallback_s').value)
        self.on_measurement = on_measurement
        #: wall time (monotonic s) of the last sensors/odom
        self.meas_wall: Optional[float] = None
        self._truth_sub = None
        self._truth_on = False     # sim/odom messages are used (sensors/odom silent)
        self._truth_used = False   # ... and at least one was used since the switch
        self._last_y_ns: Optional[int] = None
        self._last_poll: Optional[float] = None   # wall s of the last poll (stall trace)
        #: ticks run on sim/odom
        self.truth_ticks = 0
        #: the measurement topic (the run's ``topics.measurement_topic`` unless given)
        self.topic = topic or topics.measurement_topic(node.scenario.estimator)
        node.subscribe(self.topic, self.on_sensors)

    def on_sensors(self, msg) -> None:
        """A ``sensors/odom`` message: ends a fallback, runs its tick."""
        y = messages.state_from_odometry(msg)
        if not self.node.finite_or_reject(self.topic, y):
            return
        self.meas_wall = time.monotonic()
        if self._truth_on:
            self._truth_on = False
            if self._truth_used:
                self.node.get_logger().info(f'{self.topic.name} back: truth fallback over '
                                            f'({self.truth_ticks} ticks on sim/odom so far)')
        self._measurement(messages.from_time(msg.header.stamp), y, False)

    def on_truth(self, msg) -> None:
        """A ``sim/odom`` message: runs its tick while the fallback is on (read only then)."""
        if not self._truth_on:
            return
        msg = read_lazy(msg)
        y = messages.state_from_odometry(msg)
        if not self.node.finite_or_reject(topics.SIM_ODOM, y):
            return
        if not self._truth_used:
            self._truth_used = True
            self.node.event('truth_fallback', f'no {self.topic.name} for more than '
                            f'{self.truth_fallback_s:.2f} s: running on sim/odom (true state, '
                            'no sensor faults or noise)')
        self._measurement(messages.from_time(msg.header.stamp), y, True)

    def _measurement(self, t_ns: int, y: np.ndarray, truth: bool) -> None:
        if not self.node.lockstep:
            if self._last_y_ns is not None and t_ns <= self._last_y_ns:
                return          # a tick already run (on the other source)
            self._last_y_ns = t_ns
        if truth:
            self.truth_ticks += 1
        self.on_measurement(t_ns, y)

    def poll(self) -> None:
        """Switch the ``sim/odom`` fallback on or off (realtime)."""
        node = self.node
        if node.lockstep or self.truth_fallback_s <= 0.0:
            return
        if node.stall_trace_s:
            now = time.monotonic()
            if self._last_poll is not None:
                node.trace_stall('the gap between two polls', now - self._last_poll)
            self._last_poll = now
        if self._truth_sub is None:
            # subscribed at the first poll, ahead of need: a subscription created when the
            # measurement stops is matched only after DDS discovery, which on a loaded
            # machine took longer than the plant's hold_s (a chaos run: motors cut)
            # lazy: its messages are read only while the fallback is on
            self._truth_sub = node.subscribe(topics.SIM_ODOM, self.on_truth, ready_check=False,
                                             lazy=True)
        if (not self._truth_on and self.meas_wall is not None and not node.done
                and time.monotonic() - self.meas_wall > self.truth_fallback_s):
            self._truth_on, self._truth_used = True, False
            if node.stall_trace_s:
                node.get_logger().info(f'stall trace: truth fallback armed '
                                       f'{time.monotonic() - self.meas_wall:.3f} s after the '
                                       f'last {self.topic.name} (wall {time.time():.3f})')

    def stats(self) -> dict:
        """Return ``{'truth_ticks': ticks run on sim/odom}`` for the node's stats."""
        return {'truth_ticks': self.truth_ticks}
