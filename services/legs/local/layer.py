"""The low-level control layer's domain: the leg-local behaviours of the legs one node runs
(docs/behaviours.md). No networking: services/legs/local/node.py steps it once per tick.
"""

from __future__ import annotations

import numpy as np

from phasmid.shared.model.behaviour import step_complementary
from phasmid.shared.model.stroke_rate import approach
from phasmid.shared.schema import messages as m
from phasmid.shared.settings import seeds
from phasmid.shared.settings.config import Config

from .body_posture import PostureBehaviours
from .cruse import Neighbours
from .footing import Footing, stroke_line
from .kinematics import feet_in_body_frame, sensed_strokes, stroke_scales
from .leg import LegBehaviours, LegSense, normalised, stroke_of, u_of
from .params import PostureParams
from .pattern_behaviours import LegContext, make_pattern_behaviours
from .posture import gap_centre

_IDLE = m.LegMotivation(swing=0.0, stance=0.0, step_width=1.0)
HELD_LIFTED_U = 0.5  # a disabled leg holds its swing primitive here: the top of the lift


def random_start_positions(seed: int, legs: tuple[int, ...], spread: float) -> dict[int, float]:
    """Each leg's normalised stroke position before walking (the random start), seeded per leg,
    so it does not depend on which process runs the leg."""
    return {i: float(seeds.random_start(seed, i).uniform(-spread, spread)) for i in legs}


class LocalLayer:
    """The behaviours of the legs one process runs (no networking).

    Each leg sees the other legs as their behaviour messages of the previous tick, whether they
    run in this process or another: the one-process and the split runs see the same."""

    def __init__(self, legs: tuple[int, ...], cfg: Config, posture: PostureParams | None = None) -> None:
        """``posture``: the node's parameters (its defaults when None)."""
        posture = posture or PostureParams()
        gait, dt = cfg.gait, cfg.time.control_dt
        self.legs = legs
        self.disabled = frozenset(gait.disabled_legs)
        self.leg = {i: LegBehaviours(i, gait, dt) for i in legs}
        self.patterns = {i: make_pattern_behaviours(i, gait, cfg.patterns) for i in legs}
        self.alpha = min(1.0, dt / cfg.patterns.switch_tau)  # the per-pattern behaviours hand over like the patterns
        self.walking = False
        self.has_walked = False
        self.random_start = gait.random_start
        if gait.random_start:
            for i, x in random_start_positions(cfg.run.seed, legs, gait.random_start_range).items():
                self.leg[i].stance_u0 = u_of("stance", x)
        self.scales = stroke_scales(gait.protraction, gait.straight_stroke)
        self.gap_shift, self.gap_shift_hind, self.dt = gait.gap_shift, gait.gap_shift_hind, dt
        self.centre = dict.fromkeys(legs, 0.0)  # each leg's stroke centre (posture.py)
        self.support_needs_ground = cfg.patterns.cruse_support_needs_ground
        self.posture = PostureBehaviours(posture, dt, gait.search_depth,
                                         count_air=self.support_needs_ground or posture.ground_rate > 0.0)
        if posture.footing:
            self.posture.footing = Footing(posture, *stroke_line(gait.protraction, gait.straight_stroke),
                                           swing_time=gait.swing_time, dt=dt)
        self.previous: dict[int, m.LegBehaviour] = {}
        self.in_use: dict[int, str] = {}  # the pattern that drove each leg last tick

    def step(self, tick: int, stamp: float, joints: m.JointState, contacts: m.FootContacts,
             motivation: m.PatternMotivation | None, others: Neighbours | None = None,
             imu: m.ImuReading | None = None, profile: m.GroundProfile | None = None) -> list[m.LegBehaviour]:
        """One tick of every leg of this layer; ``others``: the other processes' legs of tick - 1;
        ``imu``: the body's rates and specific force for the levelling; ``profile``: the sensed
        ground ahead of tick - 1 (None in a run without a ground-sensing node)."""
        walking = bool(motivation and motivation.walking)
        starting = walking and not self.walking
        self.walking = walking
        first_walk = starting and not self.has_walked
        self.has_walked = self.has_walked or walking
        speed = motivation.speed if motivation else 1.0
        feet_array = feet_in_body_frame(joints.position)
        strokes = sensed_strokes(feet_array, self.scales)
        feet = np.round(feet_array, 5).tolist()
        neighbours: Neighbours = {**(others or {}), **self.previous}
        placing = self.random_start and not self.has_walked  # hold the random start's posture
        # the elevator reflexes of tick - 1, of every leg, as every node of this layer sees them
        rise = max((b.elevate for b in neighbours.values() if b is not None and b.phase == "swing"), default=0.0)
        heights = self.posture.step(joints, contacts, imu, walking, self.disabled, max(0.0, rise), neighbours,
                                    feet=feet_array, profile=profile)
        posture = self.posture.traces()
        airborne = self.posture.airborne() if self.support_needs_ground else frozenset()
        out = []
        for i in self.legs:
            asked = motivation.legs[i] if motivation else _IDLE
            if i in self.disabled:
                out.append(held_lifted(tick, stamp, i, contacts.contact[i], feet[i], walking))
                continue
            leg, pbs = self.leg[i], self.patterns[i]
            width = asked.step_width
            goal = gap_centre(i, neighbours, self.gap_shift, self.gap_shift_hind)
            centre = self.centre[i] = approach(self.centre[i], goal, self.dt)
            sense = LegSense(stroke=float(strokes[i]) - centre, contact=contacts.contact[i])
            for name, pb in pbs.items():
                pb.behaviour.motivation = 1.0 if (walking and motivation and motivation.pattern == name) else 0.0
            active = step_complementary([pb.behaviour for pb in pbs.values()], self.alpha)
            pep = -1.0
            if walking and active is not None:
                pb = pbs[active.name]
                sensed = normalised(sense.stroke, width)
                position = sensed if sensed is not None else stroke_of(leg.phase, leg.u)
                handover = not starting and self.in_use.get(i, active.name) != active.name
                ctx = LegContext(t=stamp, starting=starting, position=position, neighbours=neighbours,
                                 stance_start=self.random_start and first_walk, handover=handover,
                                 airborne=airborne)
                self.in_use[i] = active.name
                sw, st = pb.request(leg, asked, ctx)
                want = (sw * active.activity, st * active.activity)
                pep = pb.pep
                pace = pb.stance_speed(ctx)
                swing_pace = pb.swing_pace(ctx) if leg.phase == "swing" else 1.0
            else:
                want = (0.0, 1.0) if placing else (0.0, 0.0)
                self.in_use.pop(i, None)
                pace = swing_pace = 1.0
            res = leg.step(want[0], want[1], sense, width, speed * pace, walking, swing_pace)
            out.append(m.LegBehaviour(
                tick=tick, stamp=stamp, leg=i, swing=res.swing.trace(), stance=res.stance.trace(), phase=res.phase,  # type: ignore[arg-type]
                u=round(min(1.0, max(0.0, res.u)), 6), step_width=width, walking=walking,
                contact=contacts.contact[i], foot=feet[i], stroke=round(res.position, 5),
                pep=round(max(-10.0, min(1.0, pep)), 4), elevate=res.elevate, centre=round(centre, 6),
                height=round(float(heights[i]), 5), posture=posture, missed_steps=leg.missed_steps))
        self.previous = {b.leg: b for b in out}
        return out


def held_lifted(tick: int, stamp: float, leg: int, contact: bool, foot: list[float], walking: bool) -> m.LegBehaviour:
    """A disabled leg (``gait.disabled_legs``): its swing primitive held at mid-swing, the foot up."""
    up = m.BehaviourTrace(motivation=1.0, activity=1.0, reflection=1.0 - HELD_LIFTED_U)
    down = m.BehaviourTrace(motivation=0.0, activity=0.0, reflection=1.0)
    return m.LegBehaviour(tick=tick, stamp=stamp, leg=leg, swing=up, stance=down, phase="swing", u=HELD_LIFTED_U,
                          walking=walking, contact=contact, foot=foot, stroke=0.0, disabled=True)
