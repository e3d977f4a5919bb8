"""The head's antennae as range sensors: each ray is cast from the head into the world and reports
how far along it the first thing outside the robot lies, with the sensor's noise, seeded by the
run. A ray that only grazes one of the robot's own links goes on past it; one that enters a leg
reads −1, nothing known there (PhysX gives a ray started inside a shape a hit at 0), so the
profile's bin behind a leg is unsure rather than wrong."""

from __future__ import annotations

import numpy as np
import sapien

from phasmid.shared.schema import messages as m
from phasmid.shared.settings import seeds
from phasmid.shared.settings.config import AntennaConfig
from phasmid.shared.world.antennae import antenna_rays

from .imu import quat_to_matrix

PAST_ROBOT = 1e-3  # m a ray starts again beyond a hit on the robot itself
MAX_ROBOT_HITS = 4  # a ray passes at most this many of the robot's links (a leg's two segments, twice)


class Antennae:
    """Casts the antennae's rays once per control tick."""

    def __init__(self, cfg: AntennaConfig, scene: sapien.Scene, robot_links: set, seed: int) -> None:
        self.cfg = cfg
        self.physx = scene.physx_system
        self.robot = robot_links
        self.origins, self.directions, _ = antenna_rays(cfg)
        self.rng = seeds.antennae(seed)

    def read(self, tick: int, stamp: float, p: np.ndarray, q_wxyz: np.ndarray) -> m.AntennaRanges:
        """The ranges of this tick from the body's pose (the sensor's own mount, not a reading
        any controller gets)."""
        rot = quat_to_matrix(*q_wxyz)
        origins = p + self.origins @ rot.T
        directions = self.directions @ rot.T
        noise = self.rng.normal(0.0, self.cfg.noise, len(origins))
        out = []
        for o, d, n in zip(origins, directions, noise, strict=True):
            r = self._cast(o, d)
            out.append(-1.0 if r is None else round(max(0.0, r + float(n)), 4))
        return m.AntennaRanges(tick=tick, stamp=stamp, range=out)

    def _cast(self, origin: np.ndarray, direction: np.ndarray) -> float | None:
        travelled = 0.0
        start = origin
        for _ in range(MAX_ROBOT_HITS + 1):
            hit = self.physx.raycast(start.astype(np.float32), direction.astype(np.float32), self.cfg.reach - travelled)
            if hit is None:
                return None
            travelled += hit.distance
            if hit.component not in self.robot:
                return travelled
            travelled += PAST_ROBOT
            start = origin + direction * travelled
        return None
