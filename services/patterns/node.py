"""The patterns node: multi-leg coordination patterns (docs/patterns.md).

Consumes legs/<i>/behaviour of all six legs and sim/imu (lag 0), control/drive (lag 1); publishes
patterns/motivation and patterns/state every tick.
Delays: a drive of tick k - 1 acts at tick k; the motivation of tick k reaches the legs at k + 1.
"""

from __future__ import annotations

from typing import Any

from phasmid.shared.runtime.node import NodeContext, Outputs, TickNode
from phasmid.shared.world import robot as R

from .coordinator import Coordinator


class PatternsNode(TickNode):
    """The coordinator of the patterns, one step per tick."""

    def __init__(self, ctx: NodeContext) -> None:
        cfg = ctx.config
        self.ctx = ctx
        self.coord = Coordinator(cfg.gait, cfg.time.control_dt, cfg.patterns)

    def step(self, tick: int, stamp: float, inputs: dict[str, Any]) -> Outputs:
        legs = [inputs[f"legs/{i}/behaviour"] for i in range(R.LEG_COUNT)]
        stamp = next((b.stamp for b in legs if b is not None), stamp)
        with self.ctx.sections.time("coordination"):
            motivation, state = self.coord.step(tick, stamp, inputs["control/drive"], legs, inputs["sim/imu"])
        self.ctx.status.update(walking=state.walking, pattern=state.active, flips=getattr(self.coord.cpg, "flips", 0))
        return [("patterns/motivation", motivation), ("patterns/state", state)]
