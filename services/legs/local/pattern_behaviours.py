"""Per-pattern leg behaviours (docs/behaviours.md): motivated by their pattern, they motivate
the leg's swing or stance behaviour. One of each per leg; complementary, so only the behaviour
of the active pattern drives the leg. All behind one interface, ``PatternLegBehaviour.request``;
``LEG_BEHAVIOURS`` is the registry (one line per pattern, checked against the pattern names).

* ``cpg``: passes on what the CPG tripod pattern asks of this leg (the group logic is there:
  an imposed gait).
* ``cpg-local``: takes the tripod start from the pattern once, then alternates on this leg's own
  reflections only — swing done -> stance, stance done -> swing — with no information from other
  legs, so the legs drift apart (unstable by design).
* ``cruse``: the leg's own Cruse rules (``cruse.CruseRules``) set its PEP from its neighbours'
  states; the leg lifts off when its sensed foot passes the PEP, and stands again at touch-down.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

from phasmid.shared.behaviour import Behaviour
from phasmid.shared.config import GaitConfig, PatternsConfig
from phasmid.shared.messages import LegMotivation
from phasmid.shared.patterns import PATTERN_NAMES

from .cruse import CruseRules, Neighbours
from .leg import LegBehaviours

NO_PEP = -1.0  # what a pattern without a PEP of its own publishes


@dataclass
class LegContext:
    """What a per-pattern leg behaviour may use in one tick besides the leg itself."""

    t: float  # simulation time (s)
    starting: bool  # the first walking tick under this pattern
    position: float  # the foot's normalised stroke position (sensed)
    neighbours: Neighbours  # the other legs' behaviour messages of the previous tick
    stance_start: bool  # every leg starts in stance (the random start), no tripod start
    handover: bool = False  # this pattern took over from another while walking: adopt the leg's phase


@dataclass
class PatternLegBehaviour:
    """The leg-side behaviour of one pattern: asks (swing, stance) motivation of its leg."""

    name: ClassVar[str] = "cpg"
    leg: int
    gait: GaitConfig
    patterns: PatternsConfig
    behaviour: Behaviour = field(init=False)
    pep: float = NO_PEP

    def __post_init__(self) -> None:
        self.behaviour = Behaviour(self.name)

    def request(self, leg: LegBehaviours, asked: LegMotivation, ctx: LegContext) -> tuple[float, float]:
        """(swing, stance) motivation for the leg: here, what the pattern asked."""
        return asked.swing, asked.stance


@dataclass
class AlternatingLegBehaviour(PatternLegBehaviour):
    """Base of the behaviours that decide the leg's phases themselves after the start."""

    wants_swing: bool = False

    def start(self, asked: LegMotivation, ctx: LegContext) -> None:
        """Walking begins: the tripod start the pattern asks for, or all in stance."""
        self.wants_swing = asked.swing > asked.stance and not ctx.stance_start

    def adopt(self, leg: LegBehaviours, ctx: LegContext) -> None:
        """Take over from another pattern: go on with the phase the leg is in."""
        self.wants_swing = leg.phase == "swing"

    def request(self, leg: LegBehaviours, asked: LegMotivation, ctx: LegContext) -> tuple[float, float]:
        if ctx.starting:
            self.start(asked, ctx)
        elif ctx.handover:
            self.adopt(leg, ctx)
        elif self.wants_swing and leg.done("swing"):
            self.wants_swing = False
        elif not self.wants_swing and self.lift_off(leg, ctx):
            self.wants_swing = True
        return (1.0, 0.0) if self.wants_swing else (0.0, 1.0)

    def lift_off(self, leg: LegBehaviours, ctx: LegContext) -> bool:
        """Whether the standing leg starts its swing now."""
        return leg.done("stance")


class CpgLocalLegBehaviour(AlternatingLegBehaviour):
    """Alternates on the leg's own reflections after the tripod start."""

    name: ClassVar[str] = "cpg-local"


@dataclass
class CruseLegBehaviour(AlternatingLegBehaviour):
    """The Cruse rules of this leg: lift-off when the sensed foot passes the PEP its neighbours set."""

    name: ClassVar[str] = "cruse"
    rules: CruseRules = field(init=False)
    stance_since: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        self.rules = CruseRules(self.leg, self.patterns)

    def start(self, asked: LegMotivation, ctx: LegContext) -> None:
        super().start(asked, ctx)
        self.rules.reset()
        self.stance_since = ctx.t

    def adopt(self, leg: LegBehaviours, ctx: LegContext) -> None:
        super().adopt(leg, ctx)
        self.stance_since = ctx.t

    def request(self, leg: LegBehaviours, asked: LegMotivation, ctx: LegContext) -> tuple[float, float]:
        self.rules.observe(ctx.neighbours, ctx.t)
        self.pep = self.rules.pep(ctx.neighbours, ctx.t)
        was_swinging = self.wants_swing
        out = super().request(leg, asked, ctx)
        if was_swinging and not self.wants_swing:
            self.stance_since = ctx.t
        return out

    def lift_off(self, leg: LegBehaviours, ctx: LegContext) -> bool:
        if leg.phase != "stance" or ctx.t - self.stance_since < self.patterns.cruse_min_stance * self.gait.stance_time:
            return False
        # past the PEP; or at the stroke's end with no neighbour inhibiting (a PEP within reach)
        return ctx.position <= self.pep or (leg.done("stance") and self.pep >= -1.0)


# The registry: one line per pattern (docs/patterns.md, "adding a pattern").
LEG_BEHAVIOURS: dict[str, type[PatternLegBehaviour]] = {
    "cpg": PatternLegBehaviour,
    "cpg-local": CpgLocalLegBehaviour,
    "cruse": CruseLegBehaviour,
}
assert tuple(LEG_BEHAVIOURS) == PATTERN_NAMES, "every pattern needs its leg-side behaviour"


def make_pattern_behaviours(leg: int, gait: GaitConfig, patterns: PatternsConfig) -> dict[str, PatternLegBehaviour]:
    """One leg's behaviours, one per pattern."""
    return {name: cls(leg, gait, patterns) for name, cls in LEG_BEHAVIOURS.items()}
