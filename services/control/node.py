"""The control node: the high-level control interface (docs/architecture.md, the control interface).

Consumes control/cmd/<source> from any number of sources (validated; garbage is logged and
ignored) and sim/clock (lag 0); publishes control/drive every tick with the winning source.
Sources named in ``control.lockstep_sources`` are waited for in lockstep (lag 1) and then pace
control by themselves (no sim/clock: one link and its wake-ups less per tick); the others are
taken when they arrive (their time is the tick at which control sees them).
"""

from __future__ import annotations

from typing import Any

from phasmid.shared.runtime.node import NodeContext, Outputs, TickNode
from phasmid.shared.schema import messages as m

from .arbiter import Arbiter


class ControlNode(TickNode):
    """The arbiter between command sources, one drive per tick."""

    def __init__(self, ctx: NodeContext) -> None:
        self.ctx = ctx
        self.keys = ctx.keys
        self.arbiter = Arbiter(ctx.config.control)
        self.synced = sorted(set(ctx.config.control.lockstep_sources))
        # per source its newest command since the last tick, in arrival order: one per source
        # however many come while the loop stalls (the arbiter keeps only the newest anyway)
        self.arrived: dict[str, m.ControlCommand] = {}
        self.last_source = "none"

    def receive(self, key: str, msg: Any) -> None:
        source = key.rsplit("/", 1)[-1]
        if source not in self.synced:  # the paced ones come as lockstep inputs
            self.arrived.pop(source, None)
            self.arrived[source] = msg

    def step(self, tick: int, stamp: float, inputs: dict[str, Any]) -> Outputs:
        arrived, self.arrived = self.arrived, {}
        offered = [*arrived.items(), *((s, inputs[f"control/cmd/{s}"]) for s in self.synced)]
        for source, cmd in offered:
            if cmd is not None and (asked := self.arbiter.offer(source, cmd, stamp)) is not None:
                self.ctx.log("warning", "hold_cut", f"{source} asked to hold its command {asked:g} s; cut to "
                             f"{self.arbiter.max_hold(source):g} s (control.max_holds)", key=self.keys.key(f"control/cmd/{source}"),
                             tick=tick)
        with self.ctx.sections.time("arbitration"):
            drive = self.arbiter.resolve(tick, stamp)
        if drive.source != self.last_source:
            self.ctx.log("info", "source_changed", f"tick {tick}: {self.last_source} -> {drive.source} ({drive.direction})",
                         tick=tick)
            self.last_source = drive.source
        self.ctx.status.update(source=drive.source, direction=drive.direction)
        return [("control/drive", drive)]
