"""The ground-sensing node: the antennae's ranges and the IMU in, the ground's profile ahead out.

Consumes sim/antennae and sim/imu (lag 0); publishes ground/profile every tick. The legs-local
layer reads it at lag 1 (off the loop's critical path) where a run has this node; a dataflow that
removes it leaves the front legs climbing by their reflexes alone.
"""

from __future__ import annotations

from typing import Any

from phasmid.shared.model.attitude import AttitudeFilter
from phasmid.shared.runtime.node import NodeContext, Outputs, TickNode

from .params import GroundParams
from .profile import GroundProfile


class GroundNode(TickNode):
    """The profile, one step per tick."""

    def __init__(self, ctx: NodeContext) -> None:
        params: GroundParams = ctx.params or GroundParams()
        dt = ctx.config.tick_dt
        self.profile = GroundProfile(params, ctx.config.sim.antennae, dt)
        self.attitude = AttitudeFilter(params.attitude, dt)

    def step(self, tick: int, stamp: float, inputs: dict[str, Any]) -> Outputs:
        """This tick's ranges and IMU reading in, the profile out."""
        imu = inputs["sim/imu"]
        attitude = self.attitude.update(imu) if imu is not None else None
        ranges = inputs["sim/antennae"]
        if ranges is not None:
            self.profile.update(ranges.range, attitude)
        return [("ground/profile", self.profile.message(tick, stamp))]
