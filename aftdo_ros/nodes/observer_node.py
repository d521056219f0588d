"""observer_node: the disturbance observer (``core.pipeline.ObserverStage``) on the graph.

Subscribes ``sensors/odom`` (measured state y, tick k; ``estimator/odom``, the shared
estimate, in a run with ``estimator: shared``) and ``control/motor_cmd``
(the nominal command); publishes ``observer/disturbance`` (d_hat, stamp t_k),
``observer/effectiveness`` (per-motor thrust effectiveness from d_hat, stamp
t_k) and, once per isolated motor, ``fault/isolation`` (JSON decision,
``core.diagnosis.isolation``).
Tick k uses the command applied over ``[t_{k-1}, t_k]``, i.e. the one stamped
``t_{k-1}`` (docs/internals.md). In lockstep the node waits for it (at most
``input_timeout_s`` wall, then uses the newest it has); in realtime it uses
the newest command. The stage gets the command's stamp: its loss isolator
only counts ticks one period after the previous tick whose command is the one
stamped at the previous tick (a missed tick or a stale command in realtime
resets its residual pair, ``ObserverStage.update``). With ``observer: none``
the node publishes nothing.
"""
import numpy as np

from aftdo_ros import messages as m
from aftdo_ros import serialized as sz
from aftdo_ros import topics as tp
from aftdo_ros.core.pipeline import ObserverStage
from aftdo_ros.nodes.inbox import Inbox
from aftdo_ros.nodes.process import run
from aftdo_ros.nodes.tick_node import TickNode


class ObserverNode(TickNode):
    """The observer node (see module docstring)."""

    def __init__(self, **kwargs) -> None:
        super().__init__('observer_node', **kwargs)
        self.stage = ObserverStage(self.scenario, self.observer)
        hover = np.full(4, float(self.scenario.params.hover_speed))
        self.warm_up(lambda x0: ObserverStage(self.scenario, self.observer).update(
            0.0, x0[:13], hover))
        self.cmds = Inbox()
        # Command before tick 0: the hover speed (the plant starts at hover).
        self.cmd_prev = np.full(4, float(self.scenario.params.hover_speed))
        self.cmd_prev_ns = None  # stamp of cmd_prev (None: the hover command)
        self.y_topic = tp.measurement_topic(self.scenario.estimator)
        self.subscribe(self.y_topic, self._on_y)
        self.subscribe(tp.CONTROL_MOTOR_CMD, self._on_cmd)
        self.publisher(tp.OBSERVER_DISTURBANCE)
        self.publisher(tp.OBSERVER_EFFECTIVENESS)
        self.publisher(tp.FAULT_ISOLATION)

    def _on_y(self, msg) -> None:
        y = m.state_from_odometry(msg)
        if self.finite_or_reject(self.y_topic, y):
            self.trigger(m.from_time(msg.header.stamp), y)

    def _on_cmd(self, msg) -> None:
        cmd = self.speeds_or_reject(tp.CONTROL_MOTOR_CMD, msg)
        if cmd is not None:
            self.cmds.put(m.from_time(msg.header.stamp), cmd)
            if self.lockstep:
                self.pump()

    def missing(self, t_ns: int) -> list:
        """The previous tick's command is required (none at tick 0)."""
        k = self.tick_of(t_ns)
        if k == 0 or self.cmds.has(self.tick_stamp(k - 1)):
            return []
        return [(tp.CONTROL_MOTOR_CMD.name, True)]

    def process(self, t_ns: int, y: np.ndarray, missing: list) -> None:
        """Run the observer for tick ``t_ns`` and publish d_hat."""
        if self.lockstep:
            k = self.tick_of(t_ns)
            prev = self.cmds.get(self.tick_stamp(k - 1)) if k > 0 else None
            if prev is not None:
                self.cmd_prev, self.cmd_prev_ns = prev, self.tick_stamp(k - 1)
            if k > 0:
                self.cmds.drop_before(self.tick_stamp(k - 1))
        elif self.cmds.latest is not None:
            self.cmd_prev, self.cmd_prev_ns = self.cmds.latest, self.cmds.latest_ns
        cmd_t = None if self.cmd_prev_ns is None else self.t_of(self.cmd_prev_ns)
        d_hat = self.stage.update(self.t_of(t_ns), y, self.cmd_prev, cmd_t)
        if d_hat is not None:
            if self.stage.isolation is not None:
                self.publish(tp.FAULT_ISOLATION, m.json_string(self.stage.isolation), t_ns)
            self.publish(tp.OBSERVER_EFFECTIVENESS,
                         sz.effectiveness_state_cdr(self.stage.effectiveness, t_ns), t_ns)
            self.publish(tp.OBSERVER_DISTURBANCE, sz.accel_cdr(d_hat, t_ns), t_ns)


def main(args=None) -> int:
    """Console script ``observer_node``."""
    return run(ObserverNode, args)
