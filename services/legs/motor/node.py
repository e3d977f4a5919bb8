"""The legs-motor node: the motor control layer, spiking swing and stance primitives per leg
(docs/motor-primitives.md).

Consumes legs/<i>/behaviour with lag 1 (the behaviour of tick k - 1 drives the network during
tick k, so the network runs in parallel with the sim's physics step); publishes
legs/<i>/command (joint targets decoded from the goal-out nodes) and legs/<i>/spikes (mean rate
per population; per-neuron counts with ``motor.spike_counts``) every tick.
All legs, or a subset (legs-motor-0-3-4): a leg's neurons do not depend on the split.
"""

from __future__ import annotations

import time
from typing import Any

from phasmid.shared.runtime.node import NodeContext, Outputs, TickNode
from phasmid.shared.schema import messages as m

from .layer import MotorLayer


class LegsMotorNode(TickNode):
    """The motor primitives of this node's legs, one control tick of the network per tick."""

    def __init__(self, ctx: NodeContext) -> None:
        cfg, legs = ctx.config, ctx.legs
        self.ctx = ctx
        t0 = time.monotonic()
        self.layer = MotorLayer(legs, cfg, say=lambda s: ctx.log("info", "building", s), motor=ctx.params)
        cached = [i for i in legs if i not in self.layer.built]
        ctx.log("info", "network_built", f"{sum(self.layer.sizes.values()) * 2 * len(legs)} LIF neurons for legs "
                f"{list(legs)}, {ctx.params.backend} executor, ready in {time.monotonic() - t0:.1f} s"
                + (f" (legs {cached} from the cache)" if cached else ""))
        ctx.status.update(legs=list(legs), backend=ctx.params.backend)

    def step(self, tick: int, stamp: float, inputs: dict[str, Any]) -> Outputs:
        layer, legs = self.layer, self.ctx.legs
        behaviours = {i: inputs[f"legs/{i}/behaviour"] for i in legs}
        with self.ctx.sections.time("snn"):
            layer.set_inputs(behaviours)
            q, counts = layer.step()
        out: list[tuple[str, Any]] = []
        for i, target in zip(legs, layer.targets(q), strict=True):
            b = behaviours[i]
            walking = bool(b and b.walking)
            out.append((f"legs/{i}/command", m.LegCommand(
                tick=tick, stamp=stamp, leg=i, q=target,
                walking=walking, primitive=(b.phase if walking else "none"))))  # type: ignore[arg-type]
        out += [(f"legs/{msg.leg}/spikes", msg) for msg in layer.spikes(tick, stamp, counts, self.ctx.params.spike_counts)]
        return out
