"""How many messages a process took from the bus and how many it rejected, per key.

A process's status (``status/<process>``) carries these under ``inputs``, so a tool can tell
which keys a process really consumed and what it refused on each (the fuzzer's summary,
tests/fuzz_harness.py). Made-up keys cannot grow the table: past ``KEYS_COUNTED`` keys, new
ones share one row.
"""

from __future__ import annotations

import threading

KEYS_COUNTED = 256
OTHER_KEYS = "(other keys)"


class InputCounts:
    """Per key (a suffix below the robot's prefix where it is one): taken and rejected."""

    def __init__(self, prefix: str) -> None:
        self._head = prefix + "/"
        self._counts: dict[str, list[int]] = {}  # key -> [taken, rejected]
        self._lock = threading.Lock()

    def _row(self, key: str) -> list[int]:
        if key.startswith(self._head):
            key = key[len(self._head):]
        row = self._counts.get(key)
        if row is None:
            if len(self._counts) >= KEYS_COUNTED:
                key = OTHER_KEYS
            row = self._counts.setdefault(key, [0, 0])
        return row

    def taken(self, key: str) -> None:
        """A message on ``key`` passed every check and was handed to a node."""
        with self._lock:
            self._row(key)[0] += 1

    def rejected(self, key: str) -> None:
        """A message on ``key`` was refused (invalid, another run's, a tick out of reach)."""
        with self._lock:
            self._row(key)[1] += 1

    def as_dict(self) -> dict[str, dict[str, int]]:
        """``{key: {"taken": n, "rejected": n}}``, sorted by key."""
        with self._lock:
            return {k: {"taken": t, "rejected": r} for k, (t, r) in sorted(self._counts.items())}
