"""Recognising re-sent lockstep messages: a waiting participant re-publishes its last ticks
(shared/lockstep.py), so the recorder and the view see some (key, tick) pairs twice and keep
the first copy."""

from __future__ import annotations

# ticks remembered per key: more than a participant re-sends (lockstep.RESEND_TICKS, the loop's lag)
WINDOW = 16


class RecentTicks:
    """The ticks of one key seen lately."""

    def __init__(self, window: int = WINDOW) -> None:
        self.window = window
        self._ticks: set[int] = set()
        self._newest: int | None = None

    def seen(self, tick: int) -> bool:
        """True when this tick is a copy (seen lately, or older than the window); otherwise
        remembers it and returns False."""
        if tick in self._ticks or (self._newest is not None and tick <= self._newest - self.window):
            return True
        self._ticks.add(tick)
        self._newest = tick if self._newest is None else max(self._newest, tick)
        if len(self._ticks) > self.window:
            self._ticks.discard(min(self._ticks))
        return False
