"""The legs-local node: the low-level control layer, the leg-local behaviours (docs/behaviours.md).

Consumes sim/joints, sim/contacts and sim/imu (lag 0), patterns/motivation (lag 1) and the
behaviours of the legs other nodes run (lag 1); publishes legs/<i>/behaviour every tick for its legs (all
six, or a subset: legs-local-0-3-4).
Delays: the pattern's motivation of tick k - 1 acts at tick k; a leg sees its neighbours' states
of tick k - 1 at tick k, in one node as across several.
"""

from __future__ import annotations

import argparse
from typing import Any

from phasmid.shared.runtime.node import NodeContext, Outputs, TickNode
from phasmid.shared.world import robot as R

from .layer import LocalLayer


class LegsLocalNode(TickNode):
    """The behaviours of this node's legs, one step per tick."""

    def __init__(self, ctx: NodeContext) -> None:
        self.ctx = ctx
        self.keys = ctx.keys
        self.layer = LocalLayer(ctx.legs, ctx.config)
        self.others = [j for j in range(R.LEG_COUNT) if j not in ctx.legs]
        self.missed = dict.fromkeys(ctx.legs, 0)
        ctx.status.update(legs=list(ctx.legs))

    def step(self, tick: int, stamp: float, inputs: dict[str, Any]) -> Outputs:
        k = self.keys
        joints = inputs[k.sim_joints]
        seen = {j: inputs[k.leg_behaviour(j)] for j in self.others}
        with self.ctx.sections.time("behaviours"):  # forward kinematics, the behaviours, the Cruse rules
            out = self.layer.step(tick, joints.stamp, joints, inputs[k.sim_contacts], inputs[k.pattern_motivation], seen,
                                  inputs.get(k.sim_imu))
        for msg in out:
            if msg.missed_steps > self.missed[msg.leg]:  # a swing whose search found no ground
                self.missed[msg.leg] = msg.missed_steps
                self.ctx.log("warning", "missed_step", f"leg {msg.leg}: its swing found no ground within its reach "
                             f"({msg.missed_steps} missed so far)", key=k.leg_behaviour(msg.leg), tick=tick)
        return [(k.leg_behaviour(msg.leg), msg) for msg in out]


def add_options(p: argparse.ArgumentParser) -> None:
    """The legs-local service's own option (``python -m phasmid.services.legs.local``)."""
    p.add_argument("--disable-leg", type=R.leg_list, metavar="LEGS", help="hold these legs lifted, out of the gait: "
                   "2, or 0,5 (gait.disabled_legs)")


def options_settings(a: argparse.Namespace) -> list[str]:
    """The configuration the option stands for."""
    return [f"gait.disabled_legs={list(a.disable_leg)}"] if a.disable_leg else []


def build(ctx: NodeContext) -> LegsLocalNode:
    """The node for this run (shared/runtime/node.py)."""
    return LegsLocalNode(ctx)
