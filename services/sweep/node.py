"""The sweep node: a joint-sweep commander that stands in for the leg layers (foundation demo and tests).

Publishes legs/<i>/command every tick, consumes sim/joints with lag 1: the command of tick k
is computed while the sim steps to tick k, so the two run in parallel (it needs no feedback). After ``sweep.stand`` seconds
of standing it lifts and swings one leg at a time while the other five hold the standing pose,
so the robot stays up and every joint of every leg moves once per cycle (``[sweep]`` in the
configuration: ``stand``, ``per_leg``, ``hold``).
"""

from __future__ import annotations

import math
from typing import Any

from phasmid.shared.runtime.node import NodeContext, Outputs, TickNode
from phasmid.shared.schema import messages as m
from phasmid.shared.world import robot as R

LIFT_BETA = 0.5  # rad added to beta at the top of a lift (stays inside the limit 2.2166)
LIFT_GAMMA = 0.5  # rad taken from gamma (folds the knee)
SWING = 0.15  # rad of protraction, forward then back, during a lift


def sweep_targets(t: float, stand: float, per_leg: float) -> list[list[float]]:
    """Joint targets of all legs at simulation time ``t``."""
    targets = R.standing_targets()
    if t < stand:
        return targets
    k, phase = divmod((t - stand) / per_leg, 1.0)
    leg = R.LEGS[int(k) % R.LEG_COUNT]
    lift = math.sin(math.pi * phase)
    d, a = R.protraction_to_joints(leg, SWING * math.sin(2 * math.pi * phase))
    targets[leg.index] = R.clamp_to_limits([d, a, R.STANDING_POSE[2] + LIFT_BETA * lift,
                                            R.STANDING_POSE[3] - LIFT_GAMMA * lift])
    return targets


class SweepNode(TickNode):
    """Standing, then each leg swept in turn: all six legs' commands every tick."""

    def __init__(self, ctx: NodeContext) -> None:
        s = ctx.params
        self.topics = [f"legs/{i}/command" for i in range(R.LEG_COUNT)]
        self.stand = math.inf if s.hold else s.stand
        self.per_leg = s.per_leg

    def step(self, tick: int, stamp: float, inputs: dict[str, Any]) -> Outputs:
        return [(self.topics[i], m.LegCommand(tick=tick, stamp=stamp, leg=i, q=q, walking=False))
                for i, q in enumerate(sweep_targets(stamp, self.stand, self.per_leg))]
