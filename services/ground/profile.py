"""The ground's height profile ahead of the front legs from the antennae's ranges: each range
turned back into the point it touched (the ray's geometry, shared/world/antennae.py), levelled by
the IMU's filtered attitude, and gathered into bins ahead per side. Each bin keeps its height and a
confidence over a few ticks: high where touches keep coming and agree, low at an edge or a face
(touches of several heights) and where none came lately. No networking: node.py steps it per tick."""

from __future__ import annotations

import numpy as np

from phasmid.shared.model.attitude import levelled
from phasmid.shared.schema import messages as m
from phasmid.shared.settings.config import AntennaConfig
from phasmid.shared.world.antennae import antenna_rays

from .params import GroundParams

UNEVEN_CONFIDENCE = 0.2  # what a bin of touches at several heights (an edge, a face) is worth
HEIGHT_LIMIT = 10.0  # m: GroundProfile's bound; a touch further above or below (a hostile range) is no ground


class GroundProfile:
    """The profile's bins, per side, and their memory."""

    def __init__(self, params: GroundParams, antennae: AntennaConfig, dt: float) -> None:
        self.p = params
        self.origins, self.directions, self.sides = antenna_rays(antennae)
        self.x = [params.first + i * params.bin_width for i in range(params.bins)]
        self.height = {side: [0.0] * params.bins for side in (1.0, -1.0)}
        self.confidence = {side: [0.0] * params.bins for side in (1.0, -1.0)}
        self.alpha_h = min(1.0, dt / params.height_tau)
        self.alpha_c = min(1.0, dt / params.confidence_tau)

    def points(self, ranges: list[float], attitude: tuple[float, float] | None) -> list[tuple[float, float, float, float]]:
        """The touched points as (x, y, z, side), levelled; rays that touched nothing left out."""
        if len(ranges) != len(self.origins):  # antennae off, or another sim's rays: nothing to place
            return []
        hits = [(self.origins[i] + r * self.directions[i]).tolist() for i, r in enumerate(ranges) if r >= 0.0]
        sides = [float(self.sides[i]) for i, r in enumerate(ranges) if r >= 0.0]
        return [(x, y, z, s) for (x, y, z), s in zip(levelled(hits, attitude), sides, strict=True)]

    def update(self, ranges: list[float], attitude: tuple[float, float] | None) -> None:
        """Take one tick's ranges."""
        p = self.p
        touched: dict[tuple[float, int], list[float]] = {}
        for x, _y, z, side in self.points(ranges, attitude):
            b = int(np.floor((x - p.first) / p.bin_width + 0.5))
            if 0 <= b < p.bins and abs(z) <= HEIGHT_LIMIT:
                touched.setdefault((side, b), []).append(z)
        for side in (1.0, -1.0):
            h, c = self.height[side], self.confidence[side]
            for b in range(p.bins):
                zs = touched.get((side, b))
                if zs is None:
                    c[b] -= self.alpha_c * c[b]
                    continue
                z = sum(zs) / len(zs)
                even = max(zs) - min(zs) <= p.even_band
                # a bin touched the first time takes the touch as it is, not a blend with nothing
                h[b] = z if c[b] < 1e-3 else h[b] + self.alpha_h * (z - h[b])
                c[b] += self.alpha_c * ((1.0 if even else UNEVEN_CONFIDENCE) - c[b])

    def message(self, tick: int, stamp: float) -> m.GroundProfile:
        """The profile as published."""
        def r(v: list[float], nd: int) -> list[float]:
            return [round(float(x), nd) for x in v]
        return m.GroundProfile(tick=tick, stamp=stamp, x=r(self.x, 4), left=r(self.height[1.0], 4),
                               right=r(self.height[-1.0], 4), left_confidence=r(self.confidence[1.0], 3),
                               right_confidence=r(self.confidence[-1.0], 3))
