"""The behaviour formalism, the leg-local swing/stance behaviours, the CPG tripod, steering and
the control interface's arbitration: plain functions of ticks, tested without a network."""

from __future__ import annotations

import pytest

from phasmid.services.control.arbiter import Arbiter
from phasmid.services.legs.local.leg import WAITING_FOR_CONTACT, LegBehaviours
from phasmid.services.patterns.coordinator import Coordinator
from phasmid.services.patterns.cpg import CpgTripod
from phasmid.services.patterns.steering import approach, heading_correction, target_step_widths
from phasmid.shared import messages as m
from phasmid.shared import robot as R
from phasmid.shared.behaviour import Behaviour, complementary, step_complementary
from phasmid.shared.config import ControlConfig, GaitConfig

DT = 0.01
GAIT = GaitConfig()


def test_activation_is_motivation_times_one_minus_inhibition_and_bounds_activity():
    b = Behaviour("x", motivation=0.8, inhibition=0.25)
    assert b.activation == pytest.approx(0.6)
    for _ in range(200):
        b.follow(0.5)
    assert b.activity == pytest.approx(0.6)
    b.motivation = 0.1
    b.follow(0.01)
    assert b.activity <= b.activation + 1e-12  # activity never exceeds activation


def test_complementary_behaviours_leave_one_active():
    a, b = Behaviour("a", motivation=1.0), Behaviour("b", motivation=0.0)
    for _ in range(50):
        step_complementary((a, b), 0.5)
    assert a.activity > 0.99 and b.activity == 0.0
    b.motivation, a.motivation = 1.0, 0.0
    for _ in range(50):
        winner = step_complementary((a, b), 0.5)
    assert winner is b and a.activity == 0.0
    complementary((a, b))
    assert a.inhibition == pytest.approx(b.activity)


def _run_leg(leg: LegBehaviours, want: tuple[float, float], ticks: int, contact: bool = False) -> None:
    for _ in range(ticks):
        leg.step(*want, contact=contact, speed=1.0, walking=True)


def test_swing_runs_its_primitive_input_from_0_to_1_and_touchdown_ends_it():
    leg = LegBehaviours(0, GAIT, DT)
    _run_leg(leg, (0.0, 1.0), 40, contact=True)  # first phase: stance from mid-stroke
    assert leg.phase == "stance"
    us = []
    for _ in range(30):
        out = leg.step(1.0, 0.0, contact=False, speed=1.0, walking=True)
        us.append(out.u)
    assert leg.phase == "swing"
    assert us[-1] > us[5] > 0  # u rises through the swing (1 - r)
    _run_leg(leg, (1.0, 0.0), 10, contact=False)
    out = leg.step(1.0, 0.0, contact=True, speed=1.0, walking=True)  # touch-down after 70 %
    assert leg.swing.reflection == 0.0 and leg.done("swing") and out.u == 1.0


def test_swing_without_touchdown_waits_then_ends_late():
    leg = LegBehaviours(1, GAIT, DT)
    _run_leg(leg, (0.0, 1.0), 40, contact=True)
    _run_leg(leg, (1.0, 0.0), int(GAIT.swing_time / DT) + 5, contact=False)
    assert leg.swing.reflection == WAITING_FOR_CONTACT and not leg.done("swing")  # the late touch-down
    _run_leg(leg, (1.0, 0.0), int(GAIT.swing_extension * GAIT.swing_time / DT) + 2, contact=False)
    assert leg.done("swing")  # extension over: ends anyway


def test_cpg_tripod_flips_only_when_both_groups_finished():
    cpg = CpgTripod(done_below=0.02)

    def beh(phase: str, r: float) -> m.LegBehaviour:
        t = m.BehaviourTrace(motivation=1.0, activity=1.0, reflection=r)
        return m.LegBehaviour(tick=0, stamp=0.0, leg=0, swing=t, stance=t, phase=phase, u=1 - r)  # type: ignore[arg-type]

    legs = [beh("swing", 0.0) if i in R.TRIPOD_A else beh("stance", 0.3) for i in range(6)]
    req = cpg.requests(legs)
    assert [req[i] for i in R.TRIPOD_A] == [(1.0, 0.0)] * 3  # stance group not done: no flip
    legs = [beh("swing", 0.0) if i in R.TRIPOD_A else beh("stance", 0.0) for i in range(6)]
    req = cpg.requests(legs)
    assert [req[i] for i in R.TRIPOD_B] == [(1.0, 0.0)] * 3 and cpg.flips == 1
    assert cpg.requests(legs) == req  # the legs still report the old phases: no second flip


def test_turning_narrows_the_inner_side_and_backward_swaps_the_stroke():
    left = target_step_widths("left", 1.0)
    assert [left[i] for i in (0, 2, 4)] == [-1.0] * 3 and [left[i] for i in (1, 3, 5)] == [1.0] * 3
    arc = target_step_widths("right", 0.25)
    assert [arc[i] for i in (1, 3, 5)] == [0.5] * 3 and [arc[i] for i in (0, 2, 4)] == [1.0] * 3
    assert target_step_widths("backward", 1.0) == [-1.0] * 6
    assert approach([1.0] * 6, [-1.0] * 6, DT)[0] == pytest.approx(1.0 - DT / 0.5)


def test_heading_correction_turns_towards_the_held_heading():
    pointing_right = heading_correction([1.0] * 6, error=0.1, gain=2.0, limit=0.3)
    assert pointing_right[0] < 1.0 and pointing_right[1] == 1.0  # left legs shorter: turn left
    backward = heading_correction([-1.0] * 6, error=0.1, gain=2.0, limit=0.3)
    assert backward[1] > -1.0 and backward[0] == -1.0  # walking backwards the right legs shorten


def _pose(x: float, y: float) -> m.BodyPose:
    zero = m.Vector3(x=0.0, y=0.0, z=0.0)
    return m.BodyPose(tick=0, stamp=0.0, timestamp=m.Time(sec=0, nsec=0),
                      pose=m.Pose(position=m.Vector3(x=x, y=y, z=0.0), orientation=m.Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)),
                      linear_velocity=zero, angular_velocity=zero)


def test_straight_walking_steers_back_to_the_line_it_began_on():
    c = Coordinator(GAIT, DT)
    c.held_heading, c.held_origin = 0.0, (0.0, 0.0)
    assert c.line_heading(_pose(1.0, 0.0), "forward") == 0.0  # on the line: the held heading
    assert c.line_heading(_pose(1.0, -0.2), "forward") > 0.0  # drifted right: aim left of it
    assert c.line_heading(_pose(-1.0, -0.2), "backward") < 0.0  # backwards the body turns the other way


def test_arbiter_priority_handover_deadman_and_sticky_pattern():
    arb = Arbiter(ControlConfig())
    arb.offer("braitenberg", m.ControlCommand(direction="left", hold=10.0), 0.0)
    assert arb.resolve(0, 0.0).source == "braitenberg"
    arb.offer("cli", m.ControlCommand(direction="forward", pattern="cruse", hold=2.0), 1.0)
    d = arb.resolve(100, 1.0)
    assert (d.source, d.direction, d.pattern) == ("cli", "forward", "cruse")  # higher priority wins
    d = arb.resolve(400, 4.0)
    assert (d.source, d.direction, d.pattern) == ("braitenberg", "left", "cruse")  # cli silent: hands back
    d = arb.resolve(1200, 12.0)
    assert (d.source, d.direction) == ("none", "stop")  # every source silent: the deadman stops
