"""The CPG tripod pattern (docs/patterns.md): groups A = {0, 3, 4} and B = {1, 2, 5} alternate swing and
stance; each group waits, through the reflections of its legs' behaviours, until the other group
has finished its phase too. Stable by construction: the sync is re-established every half cycle."""

from __future__ import annotations

from dataclasses import dataclass

from phasmid.shared.schema import messages as m
from phasmid.shared.world import robot as R


def leg_done(b: m.LegBehaviour | None, phase: str, done_below: float) -> bool:
    """The leg's behaviour for ``phase`` is active and has reached its goal (a disabled leg,
    held lifted out of the gait, never holds its group up)."""
    if b is not None and b.disabled:
        return True
    if b is None or b.phase != phase:
        return False
    trace = b.swing if phase == "swing" else b.stance
    return trace.reflection <= done_below


@dataclass
class CpgTripod:
    """Which group swings, and when to hand over."""

    done_below: float
    swinging: tuple[int, ...] = R.TRIPOD_A
    flips: int = 0

    def reset(self) -> None:
        """Start again with group A swinging (the tripod start)."""
        self.swinging = R.TRIPOD_A

    def adopt(self, behaviours: list[m.LegBehaviour | None]) -> None:
        """Take over from another pattern: the group with more legs in swing now keeps swinging."""
        in_swing = {i for i, b in enumerate(behaviours) if b is not None and b.phase == "swing"}
        self.swinging = R.TRIPOD_A if len(in_swing & set(R.TRIPOD_A)) >= len(in_swing & set(R.TRIPOD_B)) else R.TRIPOD_B

    def requests(self, behaviours: list[m.LegBehaviour | None]) -> list[tuple[float, float]]:
        """(swing, stance) motivation per leg; flips the groups when both have finished."""
        standing = tuple(i for i in range(R.LEG_COUNT) if i not in self.swinging)
        if all(leg_done(behaviours[i], "swing", self.done_below) for i in self.swinging) and all(
                leg_done(behaviours[i], "stance", self.done_below) for i in standing):
            self.swinging = standing
            self.flips += 1
        return [(1.0, 0.0) if i in self.swinging else (0.0, 1.0) for i in range(R.LEG_COUNT)]

    def reflection(self, behaviours: list[m.LegBehaviour | None]) -> float:
        """How far the current half cycle is from done."""
        return mean_reflection(behaviours)


def mean_reflection(behaviours: list[m.LegBehaviour | None]) -> float:
    """The mean reflection of the legs' active behaviours."""
    rs = [(b.swing if b.phase == "swing" else b.stance).reflection for b in behaviours if b is not None]
    return sum(rs) / len(rs) if rs else 1.0
