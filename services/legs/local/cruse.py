"""The Cruse rules as one leg's own behaviour (docs/patterns.md): the leg computes its posterior
extreme position (PEP) from its neighbours' states, received as their ``legs/<j>/behaviour``
messages of the previous tick, and decides its own lift-off. No process sees all legs: with the
legs split over processes the gait emerges from the messages between them.

Each rule shifts this (receiving) leg's PEP, in normalised stroke units (+1 front, -1 rear):

1. a neighbour in swing inhibits the start of this leg's swing: PEP moved back, beyond reach, so
   the stance is prolonged (senders: the posterior neighbour on the same side, and across);
2. a neighbour's touch-down excites the start of swing: PEP forward for a window after it
   (senders as rule 1);
3. a neighbour far back in its stance excites the start of swing: PEP forward, more the further
   back the sender's foot is (senders: the anterior neighbour on the same side, and across).

Same-side couplings are the stronger (weights in ``PatternsConfig``, Walknet's scaled to our
stroke). One deviation: rule 1 also acts backwards on the same side (a swinging leg inhibits its
posterior neighbour too, ``cruse_rule1_backward``). Without it a hind leg released by its
contralateral partner's touch-down lifted while its middle leg was still swinging: the two legs
of a side in the air together, in every cycle at speed 1 (measured, forward, seed 0). A disabled
leg (held up, out of the gait) is bridged: the front and hind legs of its side couple directly,
as in amputee insects.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from phasmid.shared.schema import messages as m
from phasmid.shared.settings.config import PatternsConfig

POSTERIOR = {0: 2, 2: 4, 1: 3, 3: 5}  # the posterior neighbour on the same side
ANTERIOR = {v: k for k, v in POSTERIOR.items()}
ACROSS = {0: 1, 1: 0, 2: 3, 3: 2, 4: 5, 5: 4}
SEGMENT = {0: "front", 1: "front", 2: "middle", 3: "middle", 4: "hind", 5: "hind"}
Neighbours = dict[int, m.LegBehaviour | None]


def neighbour(chain: dict[int, int], leg: int, states: Neighbours) -> int | None:
    """The next leg along ``chain`` that takes part in the gait: a disabled one is bridged."""
    s = chain.get(leg)
    while s is not None and (b := states.get(s)) is not None and b.disabled:
        s = chain.get(s)
    return s


def across_senders(leg: int, states: Neighbours) -> list[tuple[int, bool]]:
    """The legs whose states act on ``leg`` across the body. A disabled leg passes its couplings
    to the legs beside it on its side: the leg across from a lost one listens to that one's
    front and hind neighbours, and a leg beside a lost one listens to the leg across from it as
    well. Without this, with a middle leg lost, its contralateral partner swung together with
    the hind leg of the gap's side, leaving two feet on the ground, in every third step.
    Returns (sender, bridged) pairs."""
    def disabled(j: int) -> bool:
        b = states.get(j)
        return b is not None and b.disabled

    partner = ACROSS[leg]
    out = [(partner, False)] if not disabled(partner) else [
        (n, True) for n in (ANTERIOR.get(partner), POSTERIOR.get(partner)) if n is not None and not disabled(n)]
    for beside in (ANTERIOR.get(leg), POSTERIOR.get(leg)):
        if beside is not None and disabled(beside) and not disabled(ACROSS[beside]):
            out.append((ACROSS[beside], True))
    return out


def ready_to_lift(stroke: float, pep: float, at_end: bool) -> bool:
    """A stance leg may lift off: its foot past its PEP, or at its stroke's end with a PEP within
    reach (no neighbour inhibiting it)."""
    return stroke <= pep or (at_end and pep >= -1.0)


def lifting_first(j: int, b: m.LegBehaviour, leg: int, stroke: float, done_below: float) -> bool:
    """Whether neighbour ``j`` may lift off in this tick (its last message: a walking stance leg
    past its PEP, or at its stroke's end with a PEP within reach) and goes before ``leg`` (at
    ``stroke``): further back, or the lower index at the same place. Messages are a tick old, so
    two legs that one touch-down releases both see the other standing: without the precedence a
    middle leg and the hind leg across lifted together (two feet left on the ground)."""
    if b.disabled or not b.walking or b.phase != "stance":
        return False
    return ready_to_lift(b.stroke, b.pep, b.stance.reflection <= done_below) and (b.stroke, j) < (stroke, leg)


@dataclass
class CruseRules:
    """One receiving leg's rules: its memory of the neighbours' touch-downs, and its PEP."""

    leg: int
    cfg: PatternsConfig
    done_below: float = 0.02  # the gait's "stance done" reflection (GaitConfig.done_below)
    last_phase: dict[int, str] = field(default_factory=dict)
    touchdown_at: dict[int, float] = field(default_factory=dict)

    def reset(self) -> None:
        self.last_phase.clear()
        self.touchdown_at.clear()

    def observe(self, states: Neighbours, t: float) -> None:
        """Note the neighbours' touch-downs (swing -> stance) seen in their latest states."""
        for j, b in states.items():
            if b is None or j == self.leg:
                continue
            if b.phase == "stance" and self.last_phase.get(j) == "swing":
                self.touchdown_at[j] = t
            self.last_phase[j] = b.phase

    def pep(self, states: Neighbours, t: float, stroke: float | None = None) -> float:
        """This leg's PEP now, from its neighbours' states (rules 1-3). ``stroke``: where this leg's
        foot is; a rule-1 sender that may lift off in this same tick and is further back counts
        as swinging already (``lifting_first``)."""
        c, r = self.cfg, self.leg

        def swinging(j: int, b: m.LegBehaviour) -> bool:
            return b.phase == "swing" or (stroke is not None and lifting_first(j, b, r, stroke, self.done_below))

        pep = c.cruse_pep
        senders = across_senders(r, states)
        across = [(j, False) for j, _bridged in senders]
        bridged = {j for j, b in senders if b}
        front = neighbour(ANTERIOR, r, states)
        b = states.get(front) if front is not None else None
        if front is not None and b is not None and not b.disabled and b.walking and swinging(front, b):  # rule 1, backwards
            pep -= c.cruse_rule1_backward
        for s, same in ((neighbour(POSTERIOR, r, states), True), *across):  # rules 1 and 2
            b = states.get(s) if s is not None else None
            if b is None or b.disabled or not b.walking:
                continue
            if swinging(s, b):
                # Walknet's middle pair couples weakly; a coupling bridged over a lost leg joins a
                # front or hind leg to a middle one and takes the front and hind pairs' strength
                middle = SEGMENT[r] == "middle" and s not in bridged
                pep -= c.cruse_rule1_same if same else (c.cruse_rule1_across_middle if middle else c.cruse_rule1_across)
            td = self.touchdown_at.get(s)
            if td is not None and c.cruse_rule2_delay <= t - td <= c.cruse_rule2_delay + c.cruse_rule2_window:
                pep += c.cruse_rule2_same if same else c.cruse_rule2_across
        for s, same in ((neighbour(ANTERIOR, r, states), True), *across):  # rule 3
            b = states.get(s) if s is not None else None
            if b is None or b.disabled or not b.walking or b.phase != "stance":
                continue
            depth = (c.cruse_rule3_from - b.stroke) / (c.cruse_rule3_from + 1.0)
            if depth <= 0.0:
                continue
            if same:
                w = c.cruse_rule3_same_front if SEGMENT[s] == "front" else c.cruse_rule3_same_hind
            else:
                w = {"front": c.cruse_rule3_across_front, "middle": c.cruse_rule3_across_middle,
                     "hind": c.cruse_rule3_across_hind}[SEGMENT[r]]
            pep += w * min(depth, 1.0)
        return max(-10.0, min(1.0, pep))
