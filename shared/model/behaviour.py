"""The behaviour formalism (after Kerscher et al.; docs/behaviours.md): B = (r, a, F).

A behaviour has a motivation (from the layer above), an inhibition (the largest inhibiting
input of its rivals), an activation ι = motivation · (1 - inhibition), an activity a that never
exceeds the activation, and a reflection r (target rating: 1 = far from the goal, 0 = reached).
Its transfer function F is whatever the owner computes from the sensor input and ι.

The same class serves the leg behaviours (swing/stance), the per-pattern leg behaviours and the
coordination patterns; ``complementary`` wires a set of rivals so only one is active at a time.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from phasmid.shared.schema.messages import BehaviourTrace


def _clip01(x: float) -> float:
    return 0.0 if x < 0.0 else 1.0 if x > 1.0 else x


@dataclass
class Behaviour:
    """One behaviour's state."""

    name: str
    motivation: float = 0.0
    inhibition: float = 0.0
    activity: float = 0.0
    reflection: float = 1.0

    @property
    def activation(self) -> float:
        """ι = motivation · (1 - inhibition)."""
        return _clip01(self.motivation) * (1.0 - _clip01(self.inhibition))

    def follow(self, alpha: float) -> None:
        """Let the activity approach the activation (first order, factor ``alpha`` per tick);
        it never exceeds the activation, so a falling activation cuts it at once."""
        target = self.activation
        a = self.activity + alpha * (target - self.activity)
        self.activity = _clip01(min(a, target))

    def trace(self) -> BehaviourTrace:
        """The three traces of this behaviour (as published)."""
        return BehaviourTrace(motivation=round(_clip01(self.motivation), 6), activity=round(self.activity, 6),
                              reflection=round(_clip01(self.reflection), 6))


def complementary(behaviours: Sequence[Behaviour], weight: float = 1.0) -> None:
    """Each behaviour is inhibited by the largest activity among its rivals."""
    if len(behaviours) < 2:
        for b in behaviours:
            b.inhibition = 0.0
        return
    # the largest activity and the largest of the others: one pass, not one per behaviour
    top, first, second = -1, -float("inf"), -float("inf")
    for k, b in enumerate(behaviours):
        a = b.activity
        if a > first:
            top, first, second = k, a, first
        elif a > second:
            second = a
    for k, b in enumerate(behaviours):
        b.inhibition = _clip01(weight * (second if k == top else first))


def step_complementary(behaviours: Sequence[Behaviour], alpha: float) -> Behaviour | None:
    """One tick of a complementary set: inhibitions from the rivals' activities, then the
    activities follow. Returns the most active behaviour (None if none is active)."""
    complementary(behaviours)
    best = None
    for b in behaviours:
        b.follow(alpha)
        if best is None or b.activity > best.activity:  # the first of the most active, as max() gives
            best = b
    return best if best is not None and best.activity > 0.0 else None
