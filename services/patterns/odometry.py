"""Where the body has gone, as a robot can know it: leg odometry with the IMU's heading.

While a foot stands on the ground its motion relative to the body is the body's motion relative
to the ground, reversed. Each tick the feet that are in stance with ground contact now and the
tick before give the body's displacement in its own frame (the mean of their displacements,
negated); the IMU's heading turns it into the walk's frame and it is summed. Slipping feet make
it wrong by what they slip: it is an estimate, not the ground truth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from phasmid.shared.schema import messages as m


@dataclass
class LegOdometry:
    """Dead reckoning from the stance feet (body frame) and the heading."""

    x: float = 0.0
    y: float = 0.0
    last_feet: dict[int, tuple[float, float]] = field(default_factory=dict)

    def reset(self) -> None:
        self.x = self.y = 0.0
        self.last_feet.clear()

    def update(self, legs: list[m.LegBehaviour | None], heading: float) -> tuple[float, float]:
        """Add this tick's displacement; returns the position estimate (m)."""
        dx = dy = 0.0
        n = 0
        feet: dict[int, tuple[float, float]] = {}
        for b in legs:
            if b is None or b.disabled or b.phase != "stance" or not b.contact:
                continue
            feet[b.leg] = (b.foot[0], b.foot[1])
            last = self.last_feet.get(b.leg)
            if last is not None:
                dx -= feet[b.leg][0] - last[0]
                dy -= feet[b.leg][1] - last[1]
                n += 1
        self.last_feet = feet
        if n:
            c, s = math.cos(heading), math.sin(heading)
            dx, dy = dx / n, dy / n
            self.x += c * dx - s * dy
            self.y += s * dx + c * dy
        return self.x, self.y
