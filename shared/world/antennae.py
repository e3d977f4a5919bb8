"""The antennae's rays in the body frame: one definition for the sim that casts them and the
ground-sensing node that turns their ranges back into points (``AntennaConfig``)."""

from __future__ import annotations

import numpy as np

from phasmid.shared.settings.config import AntennaConfig
from phasmid.shared.world import robot as R


def antenna_rays(cfg: AntennaConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(origins, unit directions, side) of every ray, body frame, the left antenna's first; side
    +1 left, -1 right. Each ray points at the ground a standing body has ``ahead`` of it."""
    ground_z = -R.standing_height()
    origins, directions, sides = [], [], []
    for side in (1.0, -1.0):
        o = np.array([cfg.origin[0], side * cfg.origin[1], cfg.origin[2]])
        for x in cfg.ahead:
            d = np.array([x, side * cfg.side, ground_z]) - o
            origins.append(o)
            directions.append(d / np.linalg.norm(d))
            sides.append(side)
    return np.array(origins), np.array(directions), np.array(sides)
