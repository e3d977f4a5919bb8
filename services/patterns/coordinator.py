"""The pattern class (docs/patterns.md): the coordination patterns as complementary behaviours,
and the walking state. Plain functions of ticks, no networking.

Walking = a direction is given and a pattern is active. The active pattern decides, per leg,
the swing and stance motivation (or only the start, where the legs coordinate themselves); the
drive decides the step widths (direction, turn) and speed. Straight walking holds its heading
by the IMU and its line by leg odometry: nothing here reads the simulator's ground truth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from phasmid.shared.model.behaviour import Behaviour, step_complementary
from phasmid.shared.model.patterns import PATTERN_NAMES
from phasmid.shared.schema import messages as m
from phasmid.shared.settings.config import GaitConfig, PatternsConfig
from phasmid.shared.world import robot as R

from .odometry import LegOdometry
from .registry import make_patterns
from .steering import approach, heading_correction, target_step_widths


def wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


@dataclass
class Coordinator:
    gait: GaitConfig
    dt: float
    patterns_cfg: PatternsConfig = field(default_factory=PatternsConfig)
    behaviours: dict[str, Behaviour] = field(default_factory=lambda: {n: Behaviour(n) for n in PATTERN_NAMES})
    walking: bool = False
    step_widths: list[float] = field(default_factory=lambda: [1.0] * R.LEG_COUNT)
    pattern_in_use: str = ""  # the pattern that decided the legs' motivation last tick
    held_heading: float | None = None  # the heading straight walking holds
    heading_error_sum: float = 0.0  # rad·s, the integral part of the heading hold
    last_direction: str = "stop"
    odometry: LegOdometry = field(default_factory=LegOdometry)

    def __post_init__(self) -> None:
        self.patterns = make_patterns(self.gait.done_below)
        self.cpg = self.patterns["cpg"]
        self.alpha = min(1.0, self.dt / self.patterns_cfg.switch_tau)

    def line_heading(self, position: tuple[float, float], direction: str) -> float:
        """The heading to hold now: the held one, turned towards a point ``line_lookahead`` metres
        along the line the straight walk began on (its origin is where the odometry started), so
        a sideways drift is steered back."""
        held = self.held_heading or 0.0
        lookahead = self.patterns_cfg.line_lookahead
        if lookahead <= 0:
            return held
        dx, dy = position
        offset = -dx * math.sin(held) + dy * math.cos(held)  # left of the line > 0
        # walking backwards the body's heading moves the robot the other way across the line
        sign = 1.0 if direction == "forward" else -1.0
        return held - sign * math.atan2(offset, lookahead)

    def step(self, tick: int, stamp: float, drive: m.Drive | None, legs: list[m.LegBehaviour | None],
             imu: m.ImuReading | None = None) -> tuple[m.PatternMotivation, m.PatternState]:
        direction = drive.direction if drive else "stop"
        pattern = drive.pattern if drive else "cpg"
        moving = direction != "stop"
        for name, b in self.behaviours.items():
            wanted = 1.0 if (moving and name == pattern) else 0.0
            # a switch of pattern fades motivations (not activities) over; stopping is at once
            b.motivation = wanted if not moving else b.motivation + self.alpha * (wanted - b.motivation)
        active = step_complementary(list(self.behaviours.values()), self.alpha)
        walking = moving and active is not None
        targets = target_step_widths(direction, drive.turn if drive else 1.0)
        straight = walking and direction in ("forward", "backward")
        yaw = imu.orientation.yaw() if imu is not None else None
        if not straight or direction != self.last_direction:
            self.held_heading = yaw if straight else None
            self.heading_error_sum = 0.0
            self.odometry.reset()
        self.last_direction = direction
        position = self.odometry.update(legs, yaw) if (straight and yaw is not None) else (0.0, 0.0)
        pc = self.patterns_cfg
        if straight and self.held_heading is not None and yaw is not None and pc.heading_hold:
            error = wrap(self.line_heading(position, direction) - yaw)
            limit = pc.heading_max / max(pc.heading_integral, 1e-9)  # no wind-up beyond what it may correct
            self.heading_error_sum = max(-limit, min(limit, self.heading_error_sum + error * self.dt))
            correction = pc.heading_gain * error + pc.heading_integral * self.heading_error_sum
            targets = heading_correction(targets, correction, 1.0, pc.heading_max)
        if walking and not self.walking:
            for p in self.patterns.values():
                p.reset()
            self.step_widths = list(targets)  # the feet stand mid-stroke: any width fits them
        elif walking:
            self.step_widths = approach(self.step_widths, targets, self.dt)
        self.walking = walking
        name = active.name if active is not None else pattern
        if walking and self.pattern_in_use and name != self.pattern_in_use:
            self.patterns[name].adopt(legs)  # hand-over: the new one starts from the legs' phases
        self.pattern_in_use = name if walking else ""
        requests = self.patterns[name].requests(legs) if walking else [(0.0, 0.0)] * R.LEG_COUNT
        for n, b in self.behaviours.items():
            b.reflection = self.patterns[n].reflection(legs) if b is active else 1.0
        motivation = m.PatternMotivation(
            tick=tick, stamp=stamp, walking=walking, direction=direction, pattern=name,  # type: ignore[arg-type]
            speed=drive.speed if drive else 1.0,
            legs=[m.LegMotivation(swing=sw, stance=st, step_width=round(w, 6))
                  for (sw, st), w in zip(requests, self.step_widths, strict=True)])
        state = m.PatternState(tick=tick, stamp=stamp, active=name if active is not None else None,  # type: ignore[arg-type]
                               walking=walking, patterns={n: b.trace() for n, b in self.behaviours.items()})
        return motivation, state
