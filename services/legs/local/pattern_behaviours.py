"""Per-pattern leg behaviours (SPEC §3, last item): motivated by their pattern, they motivate the
leg's swing or stance behaviour. One of each per leg; complementary, so only the behaviour of
the active pattern drives the leg.

* ``cpg``: passes on what the CPG tripod pattern asks of this leg (the group logic is there).
* ``cpg-local``: takes the tripod start from the pattern once, then alternates on this leg's own
  reflections only — swing done -> stance, stance done -> swing — with no information from other
  legs, so the legs drift apart (SPEC §4: unstable by design).
* ``cruse``: swings when the pattern says this leg may (the rules' verdict) and stands otherwise;
  the rules themselves live in the patterns service, which sees all legs.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from phasmid.shared.behaviour import Behaviour
from phasmid.shared.messages import LegMotivation

from .leg import LegBehaviours


@dataclass
class PatternLegBehaviour:
    """The leg-side behaviour of one pattern."""

    name: str
    behaviour: Behaviour = field(init=False)

    def __post_init__(self) -> None:
        self.behaviour = Behaviour(self.name)

    def request(self, leg: LegBehaviours, asked: LegMotivation, starting: bool) -> tuple[float, float]:
        """(swing, stance) motivation for the leg."""
        return asked.swing, asked.stance


@dataclass
class CpgLocalLegBehaviour(PatternLegBehaviour):
    """Alternates on the leg's own reflections after the tripod start."""

    wants_swing: bool = False

    def request(self, leg: LegBehaviours, asked: LegMotivation, starting: bool) -> tuple[float, float]:
        if starting:
            self.wants_swing = asked.swing > asked.stance
        elif self.wants_swing and leg.done("swing"):
            self.wants_swing = False
        elif not self.wants_swing and leg.done("stance"):
            self.wants_swing = True
        return (1.0, 0.0) if self.wants_swing else (0.0, 1.0)


def make_pattern_behaviours() -> dict[str, PatternLegBehaviour]:
    """One leg's behaviours, one per pattern."""
    return {"cpg": PatternLegBehaviour("cpg"), "cpg-local": CpgLocalLegBehaviour("cpg-local"),
            "cruse": PatternLegBehaviour("cruse")}
