"""The pattern class of SPEC §4: the coordination patterns as complementary behaviours, and the
walking state. Plain functions of ticks, no networking.

Walking = a direction is given and a pattern is active. The active pattern decides, per leg,
the swing and stance motivation; the drive decides the step widths (direction, turn) and speed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from phasmid.shared import messages as m
from phasmid.shared import robot as R
from phasmid.shared.behaviour import Behaviour, step_complementary
from phasmid.shared.config import GaitConfig, PatternsConfig

from .cpg import CpgTripod
from .cruse import CruseRules
from .steering import approach, heading_correction, target_step_widths

PATTERNS = ("cpg", "cpg-local", "cruse")
TRIPOD_START = [(1.0, 0.0) if i in R.TRIPOD_A else (0.0, 1.0) for i in range(R.LEG_COUNT)]


def body_yaw(pose: m.BodyPose) -> float:
    q = pose.pose.orientation
    return math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))


def wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


@dataclass
class Coordinator:
    gait: GaitConfig
    dt: float
    patterns_cfg: PatternsConfig = field(default_factory=PatternsConfig)
    behaviours: dict[str, Behaviour] = field(default_factory=lambda: {n: Behaviour(n) for n in PATTERNS})
    walking: bool = False
    step_widths: list[float] = field(default_factory=lambda: [1.0] * R.LEG_COUNT)
    pattern_in_use: str = ""  # the pattern that decided the legs' motivation last tick
    held_heading: float | None = None  # the heading straight walking holds
    held_origin: tuple[float, float] = (0.0, 0.0)  # where the held line starts (world x, y)
    heading_error_sum: float = 0.0  # rad·s, the integral part of the heading hold
    last_direction: str = "stop"

    def __post_init__(self) -> None:
        self.cpg = CpgTripod(self.gait.done_below)
        self.cruse = CruseRules(self.patterns_cfg, self.gait)
        self.alpha = min(1.0, self.dt / self.gait.activity_tau)

    def line_heading(self, pose: m.BodyPose, direction: str) -> float:
        """The heading to hold now: the held one, turned towards a point ``line_lookahead`` metres
        along the line the straight walk began on, so a sideways drift is steered back."""
        held = self.held_heading or 0.0
        lookahead = self.patterns_cfg.line_lookahead
        if lookahead <= 0:
            return held
        dx, dy = pose.pose.position.x - self.held_origin[0], pose.pose.position.y - self.held_origin[1]
        offset = -dx * math.sin(held) + dy * math.cos(held)  # left of the line > 0
        # walking backwards the body's heading moves the robot the other way across the line
        sign = 1.0 if direction == "forward" else -1.0
        return held - sign * math.atan2(offset, lookahead)

    def step(self, tick: int, stamp: float, drive: m.Drive | None, legs: list[m.LegBehaviour | None],
             pose: m.BodyPose | None = None) -> tuple[m.PatternMotivation, m.PatternState]:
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
        if not straight or direction != self.last_direction:
            self.held_heading = body_yaw(pose) if (straight and pose is not None) else None
            self.held_origin = (pose.pose.position.x, pose.pose.position.y) if pose is not None else (0.0, 0.0)
            self.heading_error_sum = 0.0
        self.last_direction = direction
        pc = self.patterns_cfg
        if straight and self.held_heading is not None and pose is not None and pc.heading_hold:
            error = wrap(self.line_heading(pose, direction) - body_yaw(pose))
            limit = pc.heading_max / max(pc.heading_integral, 1e-9)  # no wind-up beyond what it may correct
            self.heading_error_sum = max(-limit, min(limit, self.heading_error_sum + error * self.dt))
            correction = pc.heading_gain * error + pc.heading_integral * self.heading_error_sum
            targets = heading_correction(targets, correction, 1.0, pc.heading_max)
        if walking and not self.walking:
            self.cpg.reset()
            self.cruse.reset()
            self.step_widths = list(targets)  # the feet stand mid-stroke: any width fits them
        elif walking:
            self.step_widths = approach(self.step_widths, targets, self.dt)
        self.walking = walking
        name = active.name if active is not None else pattern
        if walking and self.pattern_in_use and name != self.pattern_in_use:
            # hand-over between patterns: the new one starts from the legs' present phases
            self.cpg.adopt(legs)
            self.cruse.adopt(legs, stamp)
        self.pattern_in_use = name if walking else ""
        peps = [-1.0] * R.LEG_COUNT
        if not walking:
            requests = [(0.0, 0.0)] * R.LEG_COUNT
        elif name == "cpg":
            requests = self.cpg.requests(legs)
        elif name == "cruse":
            requests, peps = self.cruse.requests(legs, stamp)
        else:
            requests = TRIPOD_START  # cpg-local: the tripod start; the legs alternate on their own after it
        for b in self.behaviours.values():
            b.reflection = self.cpg.reflection(legs) if b is active else 1.0
        motivation = m.PatternMotivation(
            tick=tick, stamp=stamp, walking=walking, direction=direction, pattern=name,  # type: ignore[arg-type]
            speed=drive.speed if drive else 1.0,
            legs=[m.LegMotivation(swing=sw, stance=st, step_width=round(w, 6), pep=round(p, 4))
                  for (sw, st), w, p in zip(requests, self.step_widths, peps, strict=True)])
        state = m.PatternState(tick=tick, stamp=stamp, active=name if active is not None else None,  # type: ignore[arg-type]
                               walking=walking, patterns={n: b.trace() for n, b in self.behaviours.items()})
        return motivation, state
