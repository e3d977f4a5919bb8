"""The Cruse pattern (SPEC §4): the first three Cruse rules, from the legs' states.

Each rule shifts a receiving leg's posterior extreme position (PEP), the stroke position at
which its stance may end and its swing begin (stroke units: +1 front, -1 rear):

1. a leg in swing inhibits the start of swing in its anterior neighbour and across the body
   (PEP moved back, beyond reach: the neighbour's stance is prolonged);
2. the touch-down of a leg excites the start of swing in its anterior neighbour and across
   (PEP moved forward for a short window after the touch-down);
3. a leg far back in its stance excites the start of swing in its posterior neighbour and across
   (PEP moved forward, more the further back the sender is).

Rules 1 and 2 act from posterior to anterior on one side and across within a segment; rule 3
from anterior to posterior and across; same-side couplings are the stronger (weights in
``PatternsConfig``). No gait is scheduled: a stance leg lifts off when its stroke position passes
its PEP, and the legs that are granted lift-off in the same tick immediately inhibit their
neighbours (rule 1), hind legs and legs further back first.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from phasmid.shared import messages as m
from phasmid.shared.config import GaitConfig, PatternsConfig

POSTERIOR = {0: 2, 2: 4, 1: 3, 3: 5}  # the posterior neighbour on the same side
ANTERIOR = {v: k for k, v in POSTERIOR.items()}
ACROSS = {0: 1, 1: 0, 2: 3, 3: 2, 4: 5, 5: 4}
SEGMENT = {0: "front", 1: "front", 2: "middle", 3: "middle", 4: "hind", 5: "hind"}


@dataclass
class CruseRules:
    """The rules' state: which legs are swinging (granted), and recent touch-downs."""

    cfg: PatternsConfig
    gait: GaitConfig
    swinging: set[int] = field(default_factory=set)
    touchdown_at: dict[int, float] = field(default_factory=dict)
    stance_since: dict[int, float] = field(default_factory=dict)
    last_phase: dict[int, str] = field(default_factory=dict)

    def reset(self) -> None:
        self.swinging.clear()
        self.touchdown_at.clear()
        self.stance_since.clear()
        self.last_phase.clear()

    def adopt(self, behaviours: list[m.LegBehaviour | None], t: float) -> None:
        """Take over from another pattern: the legs in swing now finish their swings."""
        self.reset()
        for i, b in enumerate(behaviours):
            if b is not None and not b.disabled:
                self.last_phase[i] = b.phase
                if b.phase == "swing":
                    self.swinging.add(i)
                else:
                    self.stance_since[i] = t

    @staticmethod
    def _neighbour(chain: dict[int, int], r: int, legs: list[m.LegBehaviour | None]) -> int | None:
        """The next leg along ``chain`` that takes part: a disabled leg is bridged, so the front
        and hind legs of a side without its middle leg couple directly (as in amputee insects)."""
        s = chain.get(r)
        while s is not None and legs[s] is not None and legs[s].disabled:
            s = chain.get(s)
        return s

    def _pep(self, r: int, legs: list[m.LegBehaviour | None], t: float) -> float:
        c = self.cfg
        pep = c.cruse_pep
        across = ACROSS[r]
        senders_12 = [(self._neighbour(POSTERIOR, r, legs), "same"), (across, "across")]
        for s, side in senders_12:
            b = legs[s] if s is not None else None
            if b is None or b.disabled:
                continue
            if s in self.swinging:  # rule 1
                if side == "same":
                    pep -= c.cruse_rule1_same
                else:
                    pep -= c.cruse_rule1_across_middle if SEGMENT[r] == "middle" else c.cruse_rule1_across
            td = self.touchdown_at.get(s)
            if td is not None and 0.0 <= t - td <= c.cruse_rule2_window:  # rule 2
                pep += c.cruse_rule2_same if side == "same" else c.cruse_rule2_across
        for s, side in ((self._neighbour(ANTERIOR, r, legs), "same"), (across, "across")):  # rule 3
            b = legs[s] if s is not None else None
            if b is None or b.disabled or s in self.swinging or b.phase != "stance":
                continue
            depth = (c.cruse_rule3_from - b.stroke) / (c.cruse_rule3_from + 1.0)
            if depth <= 0.0:
                continue
            if side == "same":
                w = c.cruse_rule3_same_front if SEGMENT[s] == "front" else c.cruse_rule3_same_hind
            else:
                w = {"front": c.cruse_rule3_across_front, "middle": c.cruse_rule3_across_middle,
                     "hind": c.cruse_rule3_across_hind}[SEGMENT[r]]
            pep += w * min(depth, 1.0)
        return pep

    def requests(self, legs: list[m.LegBehaviour | None], t: float) -> tuple[list[tuple[float, float]], list[float]]:
        """(swing, stance) motivation per leg, and each leg's PEP."""
        done = self.gait.done_below
        for i, b in enumerate(legs):
            if b is None:
                continue
            prev = self.last_phase.get(i)
            if b.phase == "stance" and prev == "swing":
                self.touchdown_at[i] = t
            if b.phase == "stance" and prev != "stance":
                self.stance_since[i] = t
            self.last_phase[i] = b.phase
            if i in self.swinging and b.phase == "swing" and b.swing.reflection <= done:
                self.swinging.discard(i)  # swing done (touch-down): stance again
            if b.disabled:
                self.swinging.discard(i)
        peps = [self._pep(i, legs, t) for i in range(len(legs))]
        # lift-off candidates: in stance long enough and past their PEP; hind legs and legs
        # further back first, each grant inhibiting its neighbours at once (rule 1)
        candidates = []
        for i, b in enumerate(legs):
            if b is None or b.disabled or i in self.swinging or b.phase != "stance":
                continue
            if t - self.stance_since.get(i, t) < self.cfg.cruse_min_stance * self.gait.stance_time:
                continue
            if b.stroke <= peps[i]:
                candidates.append((i // 2 * -1, b.stroke, i))
        for _, _, i in sorted(candidates):
            if self._pep(i, legs, t) < legs[i].stroke:  # a grant in this tick moved its PEP back (rule 1)
                continue
            self.swinging.add(i)
        reqs = [(1.0, 0.0) if i in self.swinging else (0.0, 1.0) for i in range(len(legs))]
        return reqs, [max(-10.0, min(1.0, p)) for p in peps]
