"""sweep: a joint-sweep commander that stands in for the leg layers (foundation demo and tests).

Publishes legs/<i>/command every tick, consumes sim/joints with lag 1: the command of tick k
is computed while the sim steps to tick k, so the two run in parallel (it needs no feedback). After ``--stand`` seconds
of standing it lifts and swings one leg at a time while the other five hold the standing pose,
so the robot stays up and every joint of every leg moves once per cycle.
"""

from __future__ import annotations

import math
import sys

from phasmid.shared.runtime.node import run_lockstep
from phasmid.shared.runtime.process_args import parse_service_args
from phasmid.shared.runtime.service import Service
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


def main(argv: list[str] | None = None) -> int:
    def extra(p):
        p.add_argument("--stand", type=float, default=2.0, help="seconds of standing before the sweep")
        p.add_argument("--per-leg", type=float, default=1.0, help="seconds per leg")
        p.add_argument("--hold", action="store_true", help="never sweep: stand still")

    cfg, args = parse_service_args("sweep", argv, extra)
    with Service(args.name, cfg) as svc:
        keys = [svc.keys.leg_command(i) for i in range(R.LEG_COUNT)]
        stand = math.inf if args.hold else args.stand

        def step(tick: int, stamp: float, _inputs: dict) -> list:
            return [(keys[i], m.LegCommand(tick=tick, stamp=stamp, leg=i, q=q, walking=False))
                    for i, q in enumerate(sweep_targets(stamp, stand, args.per_leg))]

        return run_lockstep(svc, "sweep", keys, step)


if __name__ == "__main__":
    sys.exit(main())
