"""legs-local: the low-level control layer, the leg-local behaviours of SPEC §3.

Consumes sim/joints and sim/contacts (lag 0) and patterns/motivation (lag 1); publishes
legs/<i>/behaviour every tick for its legs (all six, or ``--legs 0,3,4``).
Delays: the pattern's motivation of tick k - 1 acts at tick k.
"""

from __future__ import annotations

import math
import sys

import numpy as np

from phasmid.shared import messages as m
from phasmid.shared import robot as R
from phasmid.shared.behaviour import step_complementary
from phasmid.shared.lockstep import Input, Participant
from phasmid.shared.process_args import parse_service_args
from phasmid.shared.service import Service

from .kinematics import feet_in_body_frame
from .leg import LegBehaviours
from .pattern_behaviours import make_pattern_behaviours

_IDLE = m.LegMotivation(swing=0.0, stance=0.0, step_width=1.0)
HELD_LIFTED_U = 0.5  # a disabled leg holds its swing primitive here: the top of the lift


class LocalLayer:
    """The behaviours of the legs one process runs (no networking)."""

    def __init__(self, legs: tuple[int, ...], gait, dt: float, disabled: int | None = None) -> None:
        self.legs = legs
        self.disabled = disabled
        self.leg = {i: LegBehaviours(i, gait, dt) for i in legs}
        self.patterns = {i: make_pattern_behaviours() for i in legs}
        self.alpha = min(1.0, dt / gait.activity_tau)
        self.walking = False

    def step(self, tick: int, stamp: float, joints: m.JointState, contacts: m.FootContacts,
             motivation: m.PatternMotivation | None) -> list[m.LegBehaviour]:
        walking = bool(motivation and motivation.walking)
        starting = walking and not self.walking
        self.walking = walking
        speed = motivation.speed if motivation else 1.0
        feet = np.round(feet_in_body_frame(joints.position), 5).tolist()
        out = []
        for i in self.legs:
            asked = motivation.legs[i] if motivation else _IDLE
            pbs = self.patterns[i]
            for name, pb in pbs.items():
                pb.behaviour.motivation = 1.0 if (walking and motivation and motivation.pattern == name) else 0.0
            active = step_complementary([pb.behaviour for pb in pbs.values()], self.alpha)
            if walking and active is not None:
                want = pbs[active.name].request(self.leg[i], asked, starting)
                want = (want[0] * active.activity, want[1] * active.activity)
            else:
                want = (0.0, 0.0)
            leg = self.leg[i]
            if i == self.disabled:
                out.append(held_lifted(tick, stamp, i, contacts.contact[i], feet[i], walking))
                continue
            res = leg.step(want[0], want[1], contacts.contact[i], speed, walking)
            b_fa = (1.0 - math.cos(math.pi * res.u)) / 2.0
            stroke = 2.0 * b_fa - 1.0 if res.phase == "swing" else 1.0 - 2.0 * b_fa
            out.append(m.LegBehaviour(
                tick=tick, stamp=stamp, leg=i, swing=res.swing.trace(), stance=res.stance.trace(), phase=res.phase,  # type: ignore[arg-type]
                u=round(min(1.0, max(0.0, res.u)), 6), step_width=asked.step_width, walking=walking,
                contact=contacts.contact[i], foot=feet[i], stroke=round(stroke, 6)))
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
    with Service(args.name, cfg) as svc:
        k = svc.keys
        part = Participant(svc, [Input(k.sim_joints, m.JointState, 0), Input(k.sim_contacts, m.FootContacts, 0),
                                 Input(k.pattern_motivation, m.PatternMotivation, 1)])
        for i in legs:
            part.output(k.leg_behaviour(i))
        layer = LocalLayer(legs, cfg.gait, cfg.time.control_dt, args.disable_leg)
        svc.status.update(legs=list(legs))
        svc.announce()
        for tick, inputs in part.ticks():
            joints = inputs[k.sim_joints]
            for msg in layer.step(tick, joints.stamp, joints, inputs[k.sim_contacts], inputs[k.pattern_motivation]):
                part.publish(tick, k.leg_behaviour(msg.leg), msg)
            svc.status["tick"] = tick
    return 0


if __name__ == "__main__":
    sys.exit(main())
