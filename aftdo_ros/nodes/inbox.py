"""The inbox of one input topic: messages keyed by stamp, to match inputs to lockstep ticks."""
from collections import OrderedDict
from typing import Optional


class Inbox:
    """Latest messages of one input, keyed by stamp (ns), bounded in size.

    Parameters
    ----------
    keep : int
        Number of distinct stamps kept (oldest dropped first).
    """

    def __init__(self, keep: int = 256) -> None:
        self._items: 'OrderedDict[int, object]' = OrderedDict()
        self._keep = int(keep)
        self.latest = None
        self.latest_ns: Optional[int] = None

    def put(self, t_ns: int, value) -> None:
        """Store ``value`` stamped ``t_ns`` (ns) and make it the latest."""
        self._items[t_ns] = value
        while len(self._items) > self._keep:
            self._items.popitem(last=False)
        if self.latest_ns is None or t_ns >= self.latest_ns:
            self.latest, self.latest_ns = value, t_ns

    def has(self, t_ns: int) -> bool:
        """Return True when a value stamped exactly ``t_ns`` is held."""
        return t_ns in self._items

    def get(self, t_ns: int):
        """Return the value stamped ``t_ns`` or None."""
        return self._items.get(t_ns)

    def drop_before(self, t_ns: int) -> None:
        """Forget values stamped earlier than ``t_ns``."""
        for key in [k for k in self._items if k < t_ns]:
            del self._items[key]

    def fresh(self, t_ns: int, max_lag_ns: int) -> bool:
        """Return True when the latest value is at most ``max_lag_ns`` older than ``t_ns``."""
        return self.latest_ns is not None and t_ns - self.latest_ns <= max_lag_ns
