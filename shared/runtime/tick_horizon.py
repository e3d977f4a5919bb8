"""The newest tick a run's clock can have reached by now: a tick beyond it is not believed.

One message with a tick far ahead (a typo, a replay of another run, a hostile put) would
otherwise become a key's newest tick, and the real ticks after it would look old: a lockstep
process would drop them as copies and wedge, a realtime sim would keep a spoofed command for
ever, the recorder and the view would lose the key. The horizon judges a tick by the newest
tick believed so far and the wall time since: the run's clock cannot have moved faster than
``time.max_speedup`` times real time, plus ``time.ahead_slack`` ticks of lead that the
processes of one run legitimately have on each other (the sim one tick ahead of the legs, a
burst that arrives out of order).

Before a process has believed any tick it has nothing to judge by, and the first tick it hears
stands; keeping strangers off the bus is access control's job (docs/deployment.md, Security).
"""

from __future__ import annotations

import threading
import time
from typing import TYPE_CHECKING

from phasmid.shared.runtime.codec import Rejection

if TYPE_CHECKING:
    from phasmid.shared.settings.config import Config


class TickHorizon:
    """The ticks one process believes: ``admits`` a tick the run's clock can have reached,
    ``note`` one that was admitted (or that this process made)."""

    def __init__(self, tick_dt: float, max_speedup: float, slack: int) -> None:
        self._ticks_per_s = max_speedup / tick_dt
        self.slack = slack
        self.newest: int | None = None
        self._at = 0.0  # monotonic time the newest tick was noted
        self._lock = threading.Lock()  # zenoh's threads and the stepping thread both note ticks

    def limit(self, now: float | None = None) -> int | None:
        """The highest tick admitted now (None: no tick heard yet, any is admitted)."""
        if self.newest is None:
            return None
        elapsed = (time.monotonic() if now is None else now) - self._at
        return self.newest + self.slack + int(max(0.0, elapsed) * self._ticks_per_s)

    def admits(self, tick: int) -> bool:
        """Whether the run's clock can have reached ``tick`` by now."""
        limit = self.limit()
        return limit is None or tick <= limit

    def note(self, tick: int) -> None:
        """A tick believed: the run's clock has reached it."""
        with self._lock:
            if self.newest is None or tick > self.newest:
                self.newest, self._at = tick, time.monotonic()

    def take(self, tick: int) -> bool:
        """``admits`` and, if so, ``note``: True for a tick to believe."""
        if not self.admits(tick):
            return False
        self.note(tick)
        return True


def horizon_of(config: Config) -> TickHorizon:
    """A process's horizon with the run's settings (``time.max_speedup``, ``time.ahead_slack``)."""
    return TickHorizon(config.tick_dt, config.time.max_speedup, config.time.ahead_slack)


def ahead_of_clock(tick: int, horizon: TickHorizon) -> Rejection:
    """The rejection of a message whose tick the run's clock cannot have reached."""
    return Rejection(f"tick {tick} is ahead of the run's clock (newest believed {horizon.newest}, "
                     f"at most {horizon.limit()} by now)", "$.tick", str(tick))
