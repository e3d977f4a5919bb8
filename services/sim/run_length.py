"""How long a run of the sim lasts: a fixed number of ticks, which the experiment may shorten."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from phasmid.shared.schema import messages as m


class RunLength:
    """The last tick of a run of a fixed number of ticks (``time.max_ticks``; 0: no end), which an
    ``experiment/end`` may bring forward. Set on zenoh's thread, read by the sim's main loop."""

    def __init__(self, max_ticks: int, current: Callable[[], int], log: Callable[..., Any]) -> None:
        self.last: int | None = max_ticks or None  # None: no end
        self.current, self.log = current, log

    def running(self, tick: int) -> bool:
        """True while the sim should go on to the tick after ``tick``."""
        return self.last is None or tick < self.last

    def on_end(self, _key: str, msg: m.RunEnd) -> None:
        """Bring the end forward (never back). An end already passed stops the run at once, with a
        warning: the run is then longer than its schedule asked, so not reproducible tick for tick."""
        if self.last is None:  # a sim without an end (phasmid up) is not ended by a message
            self.log("warning", "end_ignored", f"{msg.reason}: this sim runs without a tick limit", tick=msg.tick)
            return
        now = self.current()
        end = min(self.last, max(msg.end_tick, now))
        if msg.end_tick < now:
            self.log("warning", "end_late", f"the end at tick {msg.end_tick} came at tick {now}", tick=now)
        elif end < self.last:
            self.log("info", "end", f"{msg.reason}: ending after tick {end}", tick=now, value=str(end))
        self.last = end
