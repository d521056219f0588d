"""``fault/isolation``: the loss-isolation decision of the observer node."""
from typing import Callable

from aftdo_ros import messages, topics


class IsolationInput:
    """Hand the JSON decision of ``fault/isolation`` to ``on_decision(dec)``.

    The controller node passes its stage's ``on_isolation`` (the stage
    switches from the tick after ``t_detect``, as offline). Built before the
    node's ``sensors/odom`` input, so that a decision waiting with a
    measurement is taken first. A decision without a number ``t_detect`` and
    an integer ``motor`` is rejected (event ``bad_isolation``).
    """

    def __init__(self, node, on_decision: Callable[[dict], None]) -> None:
        self.node = node
        self.on_decision = on_decision
        node.subscribe(topics.FAULT_ISOLATION, self.on_message)

    def on_message(self, msg) -> None:
        """Check the decision and pass it on."""
        try:
            dec = messages.json_from_string(msg)
            float(dec['t_detect'])
            int(dec['motor'])
        except (ValueError, KeyError, TypeError) as exc:
            self.node.event('bad_isolation', f'fault/isolation rejected: {exc!r}')
            return
        self.on_decision(dec)
