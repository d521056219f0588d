"""observer_node: the disturbance observer (``core.pipeline.ObserverStage``) on the graph.

Subscribes ``sensors/odom`` (measured state y, tick k; ``estimator/odom``, the shared
estimate, in a run with ``estimator: shared``) and ``control/motor_cmd``
(the nominal command); publishes ``observer/disturbance`` (d_hat, stamp t_k),
``observer/effectiveness`` (per-motor thrust effectiveness from d_hat, stamp
t_k) and, once per isolated motor, ``fault/isolation`` (JSON decision,
``core.diagnosis.isolation``).
Tick k uses the command applied over ``[t_{k-1}, t_k]``, i.e. the one stamped
``t_{k-1}`` (docs/internals.md; :class:`~aftdo_ros.nodes.inputs.command.CommandInput`,
as estimator_node). In lockstep the node waits for it (at most
``input_timeout_s`` wall, then keeps the last one taken); in realtime it uses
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
from aftdo_ros.nodes.inputs.command import CommandInput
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
        self.y_topic = tp.measurement_topic(self.scenario.estimator)
        self.subscribe(self.y_topic, self._on_y)
        self.command = CommandInput(self)
        self.publisher(tp.OBSERVER_DISTURBANCE)
        self.publisher(tp.OBSERVER_EFFECTIVENESS)
        self.publisher(tp.FAULT_ISOLATION)

    def _on_y(self, msg) -> None:
        y = m.state_from_odometry(msg)
        if self.finite_or_reject(self.y_topic, y):
            self.trigger(m.from_time(msg.header.stamp), y)

    def missing(self, t_ns: int) -> list:
        """The previous tick's command is required (none at tick 0)."""
        return self.command.missing(t_ns)

    def process(self, t_ns: int, y: np.ndarray, missing: list) -> None:
        """Run the observer for tick ``t_ns`` and publish d_hat."""
        cmd = self.command.for_tick(t_ns)
        stamp = self.command.stamp_ns
        cmd_t = None if stamp is None else self.t_of(stamp)
        d_hat = self.stage.update(self.t_of(t_ns), y, cmd, cmd_t)
        if d_hat is not None:
            if self.stage.isolation is not None:
                self.publish(tp.FAULT_ISOLATION, m.json_string(self.stage.isolation), t_ns)
            self.publish(tp.OBSERVER_EFFECTIVENESS,
                         sz.effectiveness_state_cdr(self.stage.effectiveness, t_ns), t_ns)
            self.publish(tp.OBSERVER_DISTURBANCE, sz.accel_cdr(d_hat, t_ns), t_ns)


def main(args=None) -> int:
    """Console script ``observer_node``."""
    return run(ObserverNode, args)
