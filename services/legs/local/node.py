"""The legs-local node: the low-level control layer, the leg-local behaviours (docs/behaviours.md).

Consumes sim/joints, sim/contacts and sim/imu (lag 0), patterns/motivation and ground/profile
(lag 1; the profile where a node of the run senses the ground) and the
behaviours of the legs other nodes run (lag 1); publishes legs/<i>/behaviour every tick for its legs (all
six, or a subset: legs-local-0-3-4).
Delays: the pattern's motivation of tick k - 1 acts at tick k; a leg sees its neighbours' states
of tick k - 1 at tick k, in one node as across several.
"""

from __future__ import annotations

from typing import Any

from phasmid.shared.runtime.node import NodeContext, Outputs, TickNode
from phasmid.shared.world import robot as R

from .layer import LocalLayer


class LegsLocalNode(TickNode):
    """The behaviours of this node's legs, one step per tick."""

    def __init__(self, ctx: NodeContext) -> None:
        self.ctx = ctx
        self.layer = LocalLayer(ctx.legs, ctx.config, ctx.params)
        self.others = [j for j in range(R.LEG_COUNT) if j not in ctx.legs]
        self.missed = dict.fromkeys(ctx.legs, 0)
        ctx.status.update(legs=list(ctx.legs))

    def step(self, tick: int, stamp: float, inputs: dict[str, Any]) -> Outputs:
        joints = inputs["sim/joints"]
        seen = {j: inputs[f"legs/{j}/behaviour"] for j in self.others}
        with self.ctx.sections.time("behaviours"):  # forward kinematics, the behaviours, the Cruse rules
            out = self.layer.step(tick, joints.stamp, joints, inputs["sim/contacts"], inputs["patterns/motivation"], seen,
                                  inputs.get("sim/imu"), inputs.get("ground/profile"))
        for msg in out:
            if msg.missed_steps > self.missed[msg.leg]:  # a swing whose search found no ground
                self.missed[msg.leg] = msg.missed_steps
                self.ctx.log("warning", "missed_step", f"leg {msg.leg}: its swing found no ground within its reach "
                             f"({msg.missed_steps} missed so far)", key=self.ctx.keys.key(f"legs/{msg.leg}/behaviour"), tick=tick)
        return [(f"legs/{msg.leg}/behaviour", msg) for msg in out]
