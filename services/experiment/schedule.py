"""An experiment's command schedule as a state machine over simulated time and body pose."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from phasmid.shared.schema import messages as m
from phasmid.shared.settings.experiment import Step
from phasmid.shared.world import robot as R
from phasmid.shared.world.world import surface_distance


@dataclass
class ScheduleRunner:
    """Fires the steps in order; the current step's command is what the experiment sends."""

    steps: list[Step]
    objects: dict[str, m.WorldObject] = field(default_factory=dict)
    index: int = -1
    fired_at: float = 0.0
    heading: float = 0.0  # unwrapped heading (rad)
    heading_at_fire: float = 0.0
    _last_yaw: float | None = None
    events: list[tuple[str, dict]] = field(default_factory=list)

    def _track_heading(self, yaw: float) -> None:
        if self._last_yaw is not None:
            d = yaw - self._last_yaw
            self.heading += (d + math.pi) % (2 * math.pi) - math.pi
        self._last_yaw = yaw

    def _due(self, step: Step, t: float, x: float, pose: m.BodyPose | None) -> bool:
        kind = step.trigger()
        if kind == "within":
            obj = self.objects.get(step.target)
            if obj is None or pose is None:
                return False
            fx, fy = R.body_front(pose.pose.position.x, pose.pose.position.y, pose.pose.orientation.yaw())
            return surface_distance(fx, fy, obj) <= step.within  # type: ignore[operator]
        if kind == "at":
            return t >= step.at  # type: ignore[operator]
        if kind == "turned":
            return abs(math.degrees(self.heading - self.heading_at_fire)) >= step.turned  # type: ignore[operator]
        if kind == "beyond_x":
            return x >= step.beyond_x  # type: ignore[operator]
        return t - self.fired_at >= (step.after or 0.0)

    @property
    def finished(self) -> bool:
        """True once the last step has fired."""
        return bool(self.steps) and self.index == len(self.steps) - 1

    def update(self, t: float, pose: m.BodyPose | None) -> m.ControlCommand | None:
        """Advance to simulated time ``t``; the command in force (None before the first step)."""
        x = pose.pose.position.x if pose else 0.0
        if pose is not None:
            self._track_heading(pose.pose.orientation.yaw())
        while self.index + 1 < len(self.steps) and self._due(self.steps[self.index + 1], t, x, pose):
            self.index += 1
            step = self.steps[self.index]
            self.fired_at = t
            self.heading_at_fire = self.heading
            self.events.append(("step", {"index": self.index, "label": step.label or step.command.direction,
                                         "direction": step.command.direction, "trigger": step.trigger(),
                                         "heading_deg": round(math.degrees(self.heading), 2), "x": round(x, 4)}))
        return self.steps[self.index].command if self.index >= 0 else None
