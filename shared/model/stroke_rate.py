"""How fast a leg's stroke may be reshaped while it walks: its step width (patterns) and its
stroke centre (legs-local) change at one rate, so no stance foot is yanked across its stroke."""

from __future__ import annotations

# At most one stroke unit per this many seconds: a full reversal of the step width takes twice
# that, so a direction change is smooth (docs/patterns.md, step widths).
STROKE_CHANGE_TIME = 0.5


def approach(current: float, target: float, dt: float) -> float:
    """One tick from ``current`` towards ``target``, by at most dt / STROKE_CHANGE_TIME."""
    limit = dt / STROKE_CHANGE_TIME
    return current + max(-limit, min(limit, target - current))
