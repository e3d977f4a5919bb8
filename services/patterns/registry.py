"""The patterns side of each coordination pattern, behind one interface (docs/patterns.md).

A pattern here decides what the patterns layer asks of each leg; where the pattern's logic
lives in the legs (CPG Local, Cruse), it only gives the start and lets the legs' own behaviours
decide. ``PATTERNS`` is the registry: one line per pattern, checked against the pattern names.
"""

from __future__ import annotations

from typing import Protocol

from phasmid.shared.model.patterns import PATTERN_NAMES
from phasmid.shared.schema import messages as m
from phasmid.shared.world import robot as R

from .cpg import CpgTripod, mean_reflection

Requests = list[tuple[float, float]]
TRIPOD_START: Requests = [(1.0, 0.0) if i in R.TRIPOD_A else (0.0, 1.0) for i in range(R.LEG_COUNT)]


class Pattern(Protocol):
    """What the coordinator needs of a pattern."""

    def reset(self) -> None:
        """Walking starts under this pattern."""

    def adopt(self, legs: list[m.LegBehaviour | None]) -> None:
        """This pattern takes over from another while walking."""

    def requests(self, legs: list[m.LegBehaviour | None]) -> Requests:
        """(swing, stance) motivation per leg this tick."""

    def reflection(self, legs: list[m.LegBehaviour | None]) -> float:
        """How far the pattern is from its current goal (the pattern behaviour's reflection)."""


class LegLedPattern:
    """A pattern whose coordination lives in the legs' own behaviours: it asks for the tripod
    start (which the legs take once, when walking begins) and nothing else."""

    def __init__(self, done_below: float) -> None:
        self.done_below = done_below

    def reset(self) -> None:
        pass

    def adopt(self, legs: list[m.LegBehaviour | None]) -> None:
        pass

    def requests(self, legs: list[m.LegBehaviour | None]) -> Requests:
        return TRIPOD_START

    def reflection(self, legs: list[m.LegBehaviour | None]) -> float:
        return mean_reflection(legs)


# The registry: one line per pattern, a factory taking the "goal reached" threshold.
PATTERNS: dict[str, type[CpgTripod] | type[LegLedPattern]] = {
    "cpg": CpgTripod,
    "cpg-local": LegLedPattern,
    "cruse": LegLedPattern,
}
assert tuple(PATTERNS) == PATTERN_NAMES, "every pattern needs its patterns-side module"


def make_patterns(done_below: float) -> dict[str, Pattern]:
    """One instance of each pattern."""
    return {name: cls(done_below) for name, cls in PATTERNS.items()}
