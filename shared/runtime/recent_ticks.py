"""Recognising re-sent lockstep messages: a waiting participant re-publishes its last ticks
(shared/runtime/lockstep.py), so the recorder and the view see some (key, tick) pairs twice and keep
the first copy."""

from __future__ import annotations

from collections import deque

# ticks remembered per key: more than a participant re-sends (lockstep.RESEND_TICKS, the loop's lag)
WINDOW = 16


class RecentTicks:
    """The ticks of one key seen lately."""

    def __init__(self, window: int = WINDOW) -> None:
        self.window = window
        self._ticks: set[int] = set()
        self._order: deque[int] = deque()  # the same ticks, oldest first (they come nearly in order)
        self._newest: int | None = None

    def seen(self, tick: int) -> bool:
        """True when this tick is a copy (seen lately, or older than the window); otherwise
        remembers it and returns False."""
        if tick in self._ticks or (self._newest is not None and tick <= self._newest - self.window):
            return True
        self._ticks.add(tick)
        self._order.append(tick)
        if self._newest is None or tick > self._newest:
            self._newest = tick
        if len(self._order) > self.window:
            self._ticks.discard(self._order.popleft())
        return False
