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

from phasmid.shared.model.behaviour import Behaviour
from phasmid.shared.model.patterns import PATTERN_NAMES
from phasmid.shared.schema.messages import LegMotivation
from phasmid.shared.settings.config import GaitConfig, PatternsConfig
from phasmid.shared.world.statics import centre_of_mass, standing_feet, support_margin

from .cruse import CruseRules, Neighbours, lifting_first, ready_to_lift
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
    # stance legs whose feet have been off the ground for a while (posture.ground_after): they
    # carry nothing, so the stability check does not count them (patterns.cruse_support_needs_ground)
    airborne: frozenset[int] = frozenset()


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

    def stance_speed(self, ctx: LegContext) -> float:
        """Factor on the stance's speed: 1, the commanded speed."""
        return 1.0

    def swing_pace(self, ctx: LegContext) -> float:
        """Factor on the swing's rate: 1, the nominal ``swing_time``."""
        return 1.0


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
    end_since: float | None = None  # when the stance reached its stroke's end
    was_ready: bool = False  # ready to lift off last tick (the others have seen it since)

    def __post_init__(self) -> None:
        super().__post_init__()
        self.rules = CruseRules(self.leg, self.patterns, self.gait.done_below)

    def start(self, asked: LegMotivation, ctx: LegContext) -> None:
        super().start(asked, ctx)
        self.rules.reset()
        self.stance_since = ctx.t
        self.end_since = None
        self.was_ready = False

    def adopt(self, leg: LegBehaviours, ctx: LegContext) -> None:
        super().adopt(leg, ctx)
        self.stance_since = ctx.t

    def request(self, leg: LegBehaviours, asked: LegMotivation, ctx: LegContext) -> tuple[float, float]:
        self.rules.observe(ctx.neighbours, ctx.t)
        self.pep = self.rules.pep(ctx.neighbours, ctx.t, ctx.position)
        was_swinging = self.wants_swing
        out = super().request(leg, asked, ctx)
        if was_swinging and not self.wants_swing:
            self.stance_since = ctx.t
        return out

    def stance_speed(self, ctx: LegContext) -> float:
        """With ``cruse_wait_for_legs``: 0 while another leg stands at the rear end of its stroke
        waiting to lift off, so the body waits for it instead of dragging it over the ground
        (every leg sees the same messages of the tick before, so all stance legs hold together).
        Off by default: on five legs it slowed the walk more than it saved (hind leg lost: 0.9 m
        instead of 1.8 m in 30 s); ``cruse_end_wait`` bounds the dragging instead."""
        if not self.patterns.cruse_wait_for_legs:
            return 1.0
        for j, b in ctx.neighbours.items():
            if (j != self.leg and b is not None and not b.disabled and b.walking and b.phase == "stance"
                    and b.stance.reflection <= self.gait.done_below):
                return 0.0
        return 1.0

    def swing_pace(self, ctx: LegContext) -> float:
        """Faster the less the other standing feet support the body: 1 with a margin of at least
        ``cruse_swing_margin`` (a tripod keeps ~0.15 m), up to ``cruse_swing_pace_max`` with none.
        A body on the edge of its support tips for as long as the swing lasts: with a middle leg
        lost, 0.5 s swings slid it sideways by a quarter of the distance, 0.25 s by a sixth."""
        p = self.patterns
        if p.cruse_swing_pace_max <= 1.0:
            return 1.0
        margin = support_margin(standing_feet(ctx.neighbours, {self.leg}), centre_of_mass(ctx.neighbours))
        short = 1.0 - max(0.0, min(1.0, margin / p.cruse_swing_margin))
        return 1.0 + (p.cruse_swing_pace_max - 1.0) * short

    def lift_off(self, leg: LegBehaviours, ctx: LegContext) -> bool:
        p = self.patterns
        if leg.phase != "stance" or ctx.t - self.stance_since < p.cruse_min_stance * self.gait.stance_time:
            self.was_ready = False
            return False
        # past the PEP; or at the stroke's end with no neighbour inhibiting (a PEP within reach);
        # or held at the stroke's end for longer than ``cruse_end_wait`` whatever inhibits it: the
        # foot cannot go further back, and standing there it is dragged (with a middle leg lost,
        # the middle leg across was inhibited by its front and hind neighbours in turn, stood for
        # 14 s of 30 and was dragged over the ground)
        at_end = leg.done("stance")
        self.end_since = (self.end_since if self.end_since is not None else ctx.t) if at_end else None
        overdue = self.end_since is not None and ctx.t - self.end_since >= p.cruse_end_wait
        ready = ready_to_lift(ctx.position, self.pep, at_end) or overdue
        # a lift-off waits one tick after the leg became ready: by then its message shows it ready
        # (foot past its PEP), so a neighbour that the same touch-down released and that goes first
        # (``cruse.lifting_first``) has inhibited it; both would lift together otherwise
        go, self.was_ready = ready and self.was_ready, ready
        if go and not overdue and p.cruse_stability_margin is not None:
            # the others' feet must carry the body without this one; the neighbours that go
            # first (``cruse.lifting_first``) are counted as lifted already
            first = {j for j, b in ctx.neighbours.items()
                     if b is not None and j != self.leg and lifting_first(j, b, self.leg, ctx.position, self.gait.done_below)}
            feet = standing_feet(ctx.neighbours, first | {self.leg} | ctx.airborne)
            go = support_margin(feet, centre_of_mass(ctx.neighbours)) >= p.cruse_stability_margin
        return go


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
