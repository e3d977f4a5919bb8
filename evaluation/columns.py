"""Compact growing tables of numbers: a 30-minute run has 180,000 ticks per topic, and a list of
Python tuples costs ~300 bytes a row where these cost 8 bytes a value."""

from __future__ import annotations

from array import array

import numpy as np


class Columns:
    """Rows of ``width`` floats, appended one at a time, read back as an (n, width) array."""

    def __init__(self, width: int) -> None:
        self.width = width
        self._buf = array("d")

    def add(self, *values: float) -> None:
        self._buf.extend(values)

    def __len__(self) -> int:
        return len(self._buf) // self.width

    def numpy(self) -> np.ndarray:
        return np.frombuffer(self._buf, dtype=np.float64).reshape(-1, self.width).copy()
