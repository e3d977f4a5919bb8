"""From a drive command to step widths per leg (docs/patterns.md, step widths)."""

from __future__ import annotations

from phasmid.shared.model import stroke_rate
from phasmid.shared.world import robot as R


def target_step_widths(direction: str, turn: float) -> list[float]:
    """Signed fore-aft amplitude per leg: forward 1, backward -1; a turn reduces the inner side
    to 1 - 2·turn (turn = 1: the inner legs walk backwards, the robot turns on the spot)."""
    inner = 1.0 - 2.0 * turn
    widths = []
    for leg in R.LEGS:
        if direction == "backward":
            w = -1.0
        elif direction == "left":
            w = inner if leg.is_left else 1.0
        elif direction == "right":
            w = 1.0 if leg.is_left else inner
        else:
            w = 1.0
        widths.append(w)
    return widths


def heading_correction(widths: list[float], error: float, gain: float, limit: float) -> list[float]:
    """Narrow the step width on the side to turn towards: ``error`` > 0 (rad) means the robot
    points right of where it should, so the left legs step shorter."""
    delta = max(-limit, min(limit, gain * error))
    out = []
    for w, leg in zip(widths, R.LEGS, strict=True):
        sign = 1.0 if w >= 0 else -1.0  # walking backwards the same narrowing turns the other way
        if (delta > 0) == (leg.is_left == (sign > 0)):
            w = w - sign * abs(delta)
        out.append(w)
    return out


def approach(current: list[float], target: list[float], dt: float) -> list[float]:
    """Move each step width towards its target at the stroke's rate (``shared.stroke_rate``)."""
    return [stroke_rate.approach(c, t, dt) for c, t in zip(current, target, strict=True)]
