"""legs-local: the low-level control layer, the leg-local behaviours (docs/behaviours.md).

Consumes sim/joints and sim/contacts (lag 0), patterns/motivation (lag 1) and the behaviours of
the legs other processes run (lag 1); publishes legs/<i>/behaviour every tick for its legs (all
six, or ``--legs 0,3,4``).
Delays: the pattern's motivation of tick k - 1 acts at tick k; a leg sees its neighbours' states
of tick k - 1 at tick k, in one process as across several.
"""

from __future__ import annotations

import sys

import numpy as np

from phasmid.shared.model.behaviour import step_complementary
from phasmid.shared.model.stroke_rate import approach
from phasmid.shared.runtime.node import run_lockstep
from phasmid.shared.runtime.process_args import parse_service_args
from phasmid.shared.runtime.service import Service
from phasmid.shared.schema import messages as m
from phasmid.shared.settings.config import Config
from phasmid.shared.world import robot as R

from .cruse import Neighbours
from .kinematics import feet_in_body_frame, sensed_strokes, stroke_scales
from .leg import LegBehaviours, LegSense, normalised, stroke_of, u_of
from .pattern_behaviours import LegContext, make_pattern_behaviours
from .posture import gap_centre

_IDLE = m.LegMotivation(swing=0.0, stance=0.0, step_width=1.0)
HELD_LIFTED_U = 0.5  # a disabled leg holds its swing primitive here: the top of the lift
RANDOM_START_STREAM = 11  # the random start's own stream of the run's seed


def random_start_positions(seed: int, legs: tuple[int, ...], spread: float) -> dict[int, float]:
    """Each leg's normalised stroke position before walking (the random start), seeded per leg,
    so it does not depend on which process runs the leg."""
    return {i: float(np.random.default_rng([seed, RANDOM_START_STREAM, i]).uniform(-spread, spread)) for i in legs}


class LocalLayer:
    """The behaviours of the legs one process runs (no networking).

    Each leg sees the other legs as their behaviour messages of the previous tick, whether they
    run in this process or another: the one-process and the split runs see the same."""

    def __init__(self, legs: tuple[int, ...], cfg: Config, disabled: int | None = None) -> None:
        gait, dt = cfg.gait, cfg.time.control_dt
        self.legs = legs
        self.disabled = disabled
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
        self.previous: dict[int, m.LegBehaviour] = {}
        self.in_use: dict[int, str] = {}  # the pattern that drove each leg last tick

    def step(self, tick: int, stamp: float, joints: m.JointState, contacts: m.FootContacts,
             motivation: m.PatternMotivation | None, others: Neighbours | None = None) -> list[m.LegBehaviour]:
        """One tick of every leg of this layer; ``others``: the other processes' legs of tick - 1."""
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
        out = []
        for i in self.legs:
            asked = motivation.legs[i] if motivation else _IDLE
            if i == self.disabled:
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
                                 stance_start=self.random_start and first_walk, handover=handover)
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
                pep=round(max(-10.0, min(1.0, pep)), 4), elevate=res.elevate, centre=round(centre, 6)))
        self.previous = {b.leg: b for b in out}
        return out


def held_lifted(tick: int, stamp: float, leg: int, contact: bool, foot: list[float], walking: bool) -> m.LegBehaviour:
    """A disabled leg (``--disable-leg``): its swing primitive held at mid-swing, the foot up."""
    up = m.BehaviourTrace(motivation=1.0, activity=1.0, reflection=1.0 - HELD_LIFTED_U)
    down = m.BehaviourTrace(motivation=0.0, activity=0.0, reflection=1.0)
    return m.LegBehaviour(tick=tick, stamp=stamp, leg=leg, swing=up, stance=down, phase="swing", u=HELD_LIFTED_U,
                          walking=walking, contact=contact, foot=foot, stroke=0.0, disabled=True)


def main(argv: list[str] | None = None) -> int:
    def extra(p):
        p.add_argument("--legs", default="0,1,2,3,4,5", help="the legs this process runs")
        p.add_argument("--disable-leg", type=int, choices=range(6), help="hold this leg lifted, out of the gait")

    cfg, args = parse_service_args("legs-local", argv, extra)
    legs = R.parse_leg_subset(args.legs)
    others = [j for j in range(R.LEG_COUNT) if j not in legs]
    with Service(args.name, cfg) as svc:
        k = svc.keys
        layer = LocalLayer(legs, cfg, args.disable_leg)
        svc.status.update(legs=list(legs))

        def step(tick: int, _stamp: float, inputs: dict) -> list:
            joints = inputs[k.sim_joints]
            seen = {j: inputs[k.leg_behaviour(j)] for j in others}
            with svc.sections.time("behaviours"):  # forward kinematics, the behaviours, the Cruse rules
                out = layer.step(tick, joints.stamp, joints, inputs[k.sim_contacts], inputs[k.pattern_motivation], seen)
            return [(k.leg_behaviour(msg.leg), msg) for msg in out]

        return run_lockstep(svc, "legs-local", [k.leg_behaviour(i) for i in legs], step, legs=legs)


if __name__ == "__main__":
    sys.exit(main())
