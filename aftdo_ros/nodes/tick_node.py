"""The tick node: a consumer triggered by ``sensors/odom``, processing ticks in stamp order."""
from collections import OrderedDict
import time
from typing import Dict, Optional

import numpy as np

from aftdo_ros.nodes.graph_node import GraphNode


class TickNode(GraphNode):
    """A consumer triggered by ``sensors/odom``, processing ticks in stamp order.

    Subclasses implement :meth:`missing` (the inputs of tick ``t_ns`` not yet
    received, each flagged required or optional) and :meth:`process`. In
    lockstep a tick is processed once nothing is missing, or when the head
    tick has waited ``optional_timeout_s`` (only optional inputs missing) or
    ``input_timeout_s`` (a required one missing) of wall time; tick 0 waits
    ``start_timeout_s`` for any input (the start-up bound: the upstream nodes'
    first callbacks are far slower than their later ones on a loaded machine,
    and a tick 0 run without an input no longer equals the offline simulator).
    In realtime every tick is processed at once with the newest inputs.

    A dead publisher is detected once: a required input that timed out is
    marked stale and no longer waited for (the node goes on with its last
    value, as the stage allows), until a message of that topic arrives again
    (then it is waited for again, logged). So a dead ``position_node`` costs
    ``attitude_node`` one ``input_timeout_s``, not one per position tick.
    Inputs listed together in :attr:`stale_groups` (topics of one publisher)
    are marked stale together, so a publisher that died between two of its
    publishes of a tick still costs one timeout.
    """

    #: tuples of input topic names from one publisher, marked stale together
    stale_groups: tuple = ()

    def __init__(self, name: str, **kwargs) -> None:
        super().__init__(name, **kwargs)
        self.pending: 'OrderedDict[int, object]' = OrderedDict()
        self._head_since: Optional[float] = None
        #: stale required inputs: {topic name: reception count when marked}
        self.stale_inputs: Dict[str, int] = {}

    def _waiting_for(self, t_ns: int) -> list:
        """:meth:`missing` without the inputs marked stale (those back are unmarked)."""
        for name, count in list(self.stale_inputs.items()):
            if self.sub_counts.get(name, 0) > count:
                del self.stale_inputs[name]
                self.get_logger().info(f'{name} back: waiting for it again')
        return [(n, req) for n, req in self.missing(t_ns) if n not in self.stale_inputs]

    def missing(self, t_ns: int) -> list:
        """Return ``[(input name, required: bool), ...]`` not yet received for tick ``t_ns``."""
        return []

    def process(self, t_ns: int, y: np.ndarray, missing: list) -> None:
        """Run the stage for tick ``t_ns`` (``missing``: inputs that timed out)."""
        raise NotImplementedError

    def trigger(self, t_ns: int, y: np.ndarray) -> None:
        """Queue tick ``t_ns`` with its measurement ``y`` and process what is ready."""
        if not self.lockstep:
            self.process(t_ns, y, [])
            return
        self.pending[t_ns] = y
        self.pump()

    def pump(self) -> None:
        """Process queued ticks, oldest first, while their inputs are complete."""
        while self.pending:
            t_ns, y = next(iter(self.pending.items()))
            if self._waiting_for(t_ns):
                if self._head_since is None:
                    self._head_since = time.monotonic()
                return
            del self.pending[t_ns]
            self._head_since = None
            self.process(t_ns, y, [])

    def poll(self) -> None:
        """Lockstep: release the head tick when its wait exceeded the timeout."""
        if not self.pending or self._head_since is None:
            return
        t_ns, y = next(iter(self.pending.items()))
        miss = self._waiting_for(t_ns)
        if not miss:
            self.pump()
            return
        tick = self.tick_of(t_ns)
        if tick == 0:
            limit, bound = self.start_timeout_s, ' (start_timeout_s, the start-up bound)'
        elif any(req for _n, req in miss):
            limit, bound = self.input_timeout_s, ''
        else:
            limit, bound = self.optional_timeout_s, ''
        if time.monotonic() - self._head_since >= limit:
            del self.pending[t_ns]
            self._head_since = None
            names = ', '.join(n for n, _r in miss)
            self.event('timeout_' + '_'.join(n for n, _r in miss),
                       f'tick {tick}: no {names} after {limit:.2f} s{bound}: '
                       'proceeding without it')
            stale = [n for n, req in miss if req]
            # inputs of one publisher go stale together: a node killed between its two
            # setpoint publishes of a tick cost one timeout per topic before (2 x 1 s)
            for group in self.stale_groups:
                if any(n in group for n in stale):
                    stale += [n for n in group if n not in stale]
            for n in stale:
                if n not in self.stale_inputs:
                    self.stale_inputs[n] = self.sub_counts.get(n, 0)
                    self.event('stale_' + n.replace('/', '_'),
                               f'{n}: publisher silent, no longer waiting for it')
            self.process(t_ns, y, miss)
            self.pump()
