"""Where a process's time per tick goes: named sections, summed, reported per tick.

Every process times its own plumbing (``waiting`` for inputs, ``encode``, ``zenoh`` puts,
``decode``); its host charges each node's own CPU time to ``node:<name>``
(shared/runtime/host.py), and the nodes time parts of their work (``physics``, ``snn``,
``behaviours``, ``recording``, ...). A process publishes the totals as a ``timing`` log event
when it stops, and shows them in its status; ``phasmid run`` collects them into ``cpu.json`` and
``make bench`` its work share. ``node:<name>`` and ``recording`` are CPU time; the other
sections are wall time (``waiting`` is time blocked).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager


class Sections:
    """Seconds per named section and the number of ticks they were spent over (thread-safe adds)."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}
        self.ticks = 0
        self._lock = threading.Lock()

    def add(self, name: str, seconds: float) -> None:
        """Charge ``seconds`` to ``name``."""
        with self._lock:
            self.seconds[name] = self.seconds.get(name, 0.0) + seconds

    @contextmanager
    def time(self, name: str) -> Iterator[None]:
        """Charge the time spent in the ``with`` block to ``name``."""
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.add(name, time.perf_counter() - t0)

    def restart(self) -> None:
        """Forget what was charged so far: called once the loop has closed, so start-up (waiting
        for the other processes, the first puts) is not charged to the ticks."""
        with self._lock:
            self.seconds.clear()
            self.ticks = 0

    def per_tick_ms(self) -> dict[str, float]:
        """Milliseconds per tick for each section (empty before the first tick)."""
        with self._lock:
            if not self.ticks:
                return {}
            return {k: round(v / self.ticks * 1e3, 4) for k, v in sorted(self.seconds.items())}
