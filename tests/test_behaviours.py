"""The behaviour formalism, the leg-local swing/stance behaviours, the CPG tripod, steering and
the control interface's arbitration: plain functions of ticks, tested without a network."""

from __future__ import annotations

import math
from dataclasses import replace

import msgspec
import pytest

from phasmid.services.control.arbiter import Arbiter
from phasmid.services.legs.local.cruse import CruseRules, across_senders, lifting_first
from phasmid.services.legs.local.leg import LegBehaviours, LegSense, stroke_of, u_of
from phasmid.services.legs.local.pattern_behaviours import CruseLegBehaviour, LegContext
from phasmid.services.legs.local.posture import gap_centre
from phasmid.services.patterns.coordinator import Coordinator
from phasmid.services.patterns.cpg import CpgTripod
from phasmid.services.patterns.odometry import LegOdometry
from phasmid.services.patterns.steering import approach, heading_correction, target_step_widths
from phasmid.shared.model.behaviour import Behaviour, complementary, step_complementary
from phasmid.shared.model.stroke_rate import STROKE_CHANGE_TIME
from phasmid.shared.model.stroke_rate import approach as approach_one
from phasmid.shared.schema import messages as m
from phasmid.shared.settings.config import ControlConfig, GaitConfig, PatternsConfig
from phasmid.shared.world import robot as R
from phasmid.shared.world.statics import centre_of_mass, convex_hull, standing_feet, support_margin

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


def _step(leg: LegBehaviours, want: tuple[float, float], stroke: float | None = None, contact: bool = False,
          speed: float = 1.0, width: float = 1.0):
    """One tick; the foot follows the primitive perfectly unless ``stroke`` says where it is."""
    at = stroke if stroke is not None else stroke_of(leg.phase, leg.u) * width
    return leg.step(*want, sense=LegSense(stroke=at, contact=contact), width=width, speed=speed, walking=True)


def _run_leg(leg: LegBehaviours, want: tuple[float, float], ticks: int, **kw) -> None:
    for _ in range(ticks):
        _step(leg, want, **kw)


def test_swing_runs_its_primitive_input_from_0_to_1_and_touchdown_ends_it():
    leg = LegBehaviours(0, GAIT, DT)
    _run_leg(leg, (0.0, 1.0), 80, contact=True)
    assert leg.phase == "stance" and leg.done("stance")
    us = []
    for _ in range(30):
        us.append(_step(leg, (1.0, 0.0), contact=False).u)
    assert leg.phase == "swing"
    assert us[-1] > us[5] > 0  # u rises through the swing (1 - r)
    _run_leg(leg, (1.0, 0.0), 10, contact=False)
    out = _step(leg, (1.0, 0.0), contact=True)  # touch-down after 70 %
    assert leg.swing.reflection == 0.0 and leg.done("swing") and out.u == 1.0


def test_a_phase_starts_where_the_last_one_left_the_foot():
    leg = LegBehaviours(0, GAIT, DT)
    _run_leg(leg, (1.0, 0.0), 4, stroke=-0.4)  # nothing ran before: a swing starts at the sensed foot
    assert leg.phase == "swing" and u_of("swing", -0.4) <= leg.u <= u_of("swing", -0.4) + GAIT.sensed_lead + 1e-9
    leg = LegBehaviours(0, GAIT, DT)
    while stroke_of("stance", leg.u) > -0.4:  # a stance ended early, at -0.4 (a shifted PEP)
        _step(leg, (0.0, 1.0), contact=True)
    left_at = stroke_of("stance", leg.u)
    while leg.phase == "stance":  # the cross-fade's dip (sensed mid-stroke) does not move where the swing begins
        _step(leg, (1.0, 0.0), stroke=0.0)
    assert leg.u == pytest.approx(u_of("swing", left_at), abs=0.03)


def test_a_foot_that_does_not_move_makes_no_progress():
    leg = LegBehaviours(2, GAIT, DT)
    _run_leg(leg, (0.0, 1.0), 200, stroke=-0.2, contact=True)  # the foot is stuck
    assert leg.u == pytest.approx(u_of("stance", -0.2 - GAIT.sensed_lead_stroke), abs=1e-9) and not leg.done("stance")
    _run_leg(leg, (0.0, 1.0), 200, contact=True)  # the foot follows: the stance reaches its goal
    assert leg.done("stance")


def test_stance_slows_with_the_speed_and_the_swing_does_not():
    def ticks_to_done(phase: str, speed: float) -> int:
        leg = LegBehaviours(3, GAIT, DT)
        want = (1.0, 0.0) if phase == "swing" else (0.0, 1.0)
        if phase == "swing":
            _run_leg(leg, (0.0, 1.0), 100, contact=True)
        for n in range(1, 1000):
            _step(leg, want, contact=phase == "stance" or leg.u >= 0.95, speed=speed)
            if leg.done(phase) and n > 3:
                return n
        return 1000

    assert ticks_to_done("stance", 0.3) > 2.5 * ticks_to_done("stance", 1.0)
    assert ticks_to_done("swing", 0.3) == ticks_to_done("swing", 1.0)


def test_a_swing_without_contact_never_reports_done_before_its_search_has_ended():
    """The edge of a platform: no ground under the foot. Every tick of the approach, of the swing's
    end and of the search, the swing is not done; only the search's end makes it a missed step."""
    leg = LegBehaviours(1, GAIT, DT)
    _run_leg(leg, (0.0, 1.0), 80, contact=True)
    reaches = []
    search_ticks = math.ceil(GAIT.search_time / DT)
    for _ in range(int(GAIT.swing_time / DT) + search_ticks + 20):
        out = _step(leg, (1.0, 0.0), contact=False)
        if leg.done("swing"):
            break
        assert leg.swing.reflection > GAIT.done_below  # never "done" on the clock, at u 0.98 … 1 neither
        reaches.append(out.elevate)
    assert leg.done("swing") and leg.missed and leg.missed_steps == 1
    assert leg.search >= 1.0  # the search ran to the leg's reach first
    searching = [e for e in reaches if e < 0]
    assert len(searching) >= search_ticks - 1  # the foot reached lower, tick by tick, down to the reach
    assert searching == sorted(searching, reverse=True) and searching[-1] <= -0.95
    _run_leg(leg, (0.0, 1.0), 60, contact=True)  # the next swing begins afresh
    _run_leg(leg, (1.0, 0.0), 3, contact=False)
    assert leg.phase == "swing" and leg.search == 0.0 and not leg.missed and leg.missed_steps == 1


def test_a_swing_ends_where_the_ground_is_found_higher_or_lower_than_expected():
    def swing_until_contact(contact_at_u: float | None, search_fraction: float = 0.0) -> LegBehaviours:
        leg = LegBehaviours(2, GAIT, DT)
        _run_leg(leg, (0.0, 1.0), 80, contact=True)
        for _ in range(200):
            found = contact_at_u is not None and leg.u >= contact_at_u and leg.search >= search_fraction
            _step(leg, (1.0, 0.0), contact=found)
            if leg.done("swing"):
                return leg
        raise AssertionError("the swing never ended")

    higher = swing_until_contact(0.8)  # ground higher than expected: touch-down before the swing's end
    assert higher.touched_down and higher.u < 1.0 and higher.search == 0.0 and not higher.missed
    lower = swing_until_contact(1.0, search_fraction=0.5)  # a step down: found half-way down the search
    assert lower.touched_down and not lower.missed and lower.missed_steps == 0
    # the search's command had led the foot by the servo's lag: it goes back to where the foot touched
    lag = GAIT.search_lag / GAIT.search_time
    assert 0.5 - lag <= lower.search < 0.6 - lag and lower._lift_input() == pytest.approx(-lower.search)
    flat = swing_until_contact(1.0, search_fraction=0.05)  # flat ground, met early in the search
    assert flat.touched_down and flat.search == 0.0  # no reach kept: the ground was where expected


def test_a_swing_that_meets_an_obstacle_retracts_and_lifts_higher_at_each_try():
    leg = LegBehaviours(0, GAIT, DT)
    _run_leg(leg, (0.0, 1.0), 80, contact=True)
    _run_leg(leg, (1.0, 0.0), 25, contact=False)  # lifted, on its way forward
    lifts = []
    for _ in range(GAIT.elevator_tries):
        before = leg.u
        assert GAIT.elevator_from < before < GAIT.touchdown_after
        out = _step(leg, (1.0, 0.0), contact=True)  # the foot hits something mid-swing
        assert leg.u == pytest.approx(max(0.0, before - GAIT.elevator_retract))
        assert leg.phase == "swing" and not leg.done("swing")
        lifts.append(out.elevate)
        while leg.u <= GAIT.elevator_from + 0.05:  # on its way forward again, higher
            _step(leg, (1.0, 0.0), contact=False)
    assert lifts == sorted(lifts) and len(set(lifts)) == len(lifts) and lifts[-1] == 1.0  # grows to the full range
    _step(leg, (1.0, 0.0), contact=True)  # the last try meets it again: the foot stands on what it found
    assert leg.done("swing") and leg.touched_down and not leg.missed
    leg2 = LegBehaviours(0, GAIT, DT)
    _run_leg(leg2, (0.0, 1.0), 80, contact=True)
    _run_leg(leg2, (1.0, 0.0), 12, contact=False)
    stuck = stroke_of("swing", leg2.u)
    outs = [_step(leg2, (1.0, 0.0), stroke=stuck, contact=False) for _ in range(200)]
    assert max(o.elevate for o in outs) == 1.0  # held back: the same reflex, to the full range
    assert leg2.done("swing") and leg2.missed and leg2.missed_steps == 1  # held back after the last try: given up


def _behaviour(leg: int, phase: str, stroke: float = 0.0, disabled: bool = False) -> m.LegBehaviour:
    t = m.BehaviourTrace(motivation=1.0, activity=1.0, reflection=0.5)
    return m.LegBehaviour(tick=0, stamp=0.0, leg=leg, swing=t, stance=t, phase=phase, u=0.5,  # type: ignore[arg-type]
                          walking=True, stroke=stroke, disabled=disabled)


PC = PatternsConfig()


def _pep(receiver: int, *senders: m.LegBehaviour, t: float = 1.0, rules: CruseRules | None = None) -> float:
    rules = rules or CruseRules(receiver, PC)
    return rules.pep({b.leg: b for b in senders}, t)


@pytest.mark.parametrize(("receiver", "sender", "drop"), [
    (2, 4, PC.cruse_rule1_same), (0, 2, PC.cruse_rule1_same),  # posterior swing -> anterior
    (4, 2, PC.cruse_rule1_backward), (2, 0, PC.cruse_rule1_backward),  # anterior swing -> posterior
    (2, 3, PC.cruse_rule1_across_middle), (3, 2, PC.cruse_rule1_across_middle),  # across, both ways
    (0, 1, PC.cruse_rule1_across), (5, 4, PC.cruse_rule1_across),
])
def test_rule1_a_swinging_neighbour_moves_the_pep_back(receiver, sender, drop):
    assert _pep(receiver, _behaviour(sender, "stance", 0.5)) == pytest.approx(PC.cruse_pep)
    assert _pep(receiver, _behaviour(sender, "swing")) == pytest.approx(PC.cruse_pep - drop)


@pytest.mark.parametrize(("receiver", "sender", "rise"), [
    (2, 4, PC.cruse_rule2_same), (0, 2, PC.cruse_rule2_same), (1, 0, PC.cruse_rule2_across), (0, 1, PC.cruse_rule2_across),
])
def test_rule2_a_touchdown_moves_the_pep_forward_for_a_window(receiver, sender, rise):
    rules = CruseRules(receiver, PC)
    rules.observe({sender: _behaviour(sender, "swing")}, 1.0)
    down = _behaviour(sender, "stance", 0.9)
    rules.observe({sender: down}, 1.01)
    opens = 1.01 + PC.cruse_rule2_delay
    assert _pep(receiver, down, t=opens + PC.cruse_rule2_window / 2, rules=rules) == pytest.approx(PC.cruse_pep + rise)
    assert _pep(receiver, down, t=opens + 0.01 + PC.cruse_rule2_window, rules=rules) == pytest.approx(PC.cruse_pep)


def test_rule2_opens_its_window_after_its_delay():
    pc = msgspec.structs.replace(PC, cruse_rule2_delay=0.37, cruse_rule2_window=0.05)  # Walknet's 0.37-0.42 s
    rules = CruseRules(2, pc)
    rules.observe({4: _behaviour(4, "swing")}, 1.0)
    down = _behaviour(4, "stance", 0.9)
    rules.observe({4: down}, 1.0)
    before, inside, after = (_pep(2, down, t=1.0 + dt, rules=rules) for dt in (0.2, 0.4, 0.45))
    assert before == pytest.approx(pc.cruse_pep) and after == pytest.approx(pc.cruse_pep)
    assert inside == pytest.approx(pc.cruse_pep + pc.cruse_rule2_same)


@pytest.mark.parametrize(("receiver", "sender", "weight"), [
    (2, 0, PC.cruse_rule3_same_front), (4, 2, PC.cruse_rule3_same_hind),  # anterior -> posterior
    (1, 0, PC.cruse_rule3_across_front), (0, 1, PC.cruse_rule3_across_front),  # across, both ways
])
def test_rule3_a_neighbour_far_back_in_stance_moves_the_pep_forward(receiver, sender, weight):
    assert _pep(receiver, _behaviour(sender, "stance", 0.5)) == pytest.approx(PC.cruse_pep)  # not far back yet
    far = _pep(receiver, _behaviour(sender, "stance", -1.0))
    half = _pep(receiver, _behaviour(sender, "stance", -0.5))
    assert far == pytest.approx(PC.cruse_pep + weight) and PC.cruse_pep < half < far
    assert _pep(2, _behaviour(4, "stance", -1.0)) == pytest.approx(PC.cruse_pep)  # rule 3 runs front to back only


@pytest.mark.parametrize(("lost", "centres"), [
    (5, {3: -1.0}),  # hind right lost: the middle right leg steps further back (by gap_shift_hind)
    (4, {2: -1.0}),
    (2, {0: -1.0, 4: 1.0}),  # middle left lost: front left steps back, hind left forward
    (3, {1: -1.0, 5: 1.0}),
    (0, {2: 1.0}),  # front left lost: the middle left leg steps further forward
    (1, {3: 1.0}),
])
def test_the_legs_beside_a_lost_leg_step_towards_the_gap(lost, centres):
    shift, hind = 0.4, 0.25  # the middle leg in front of a lost hind leg has its own shift
    states = {j: _behaviour(j, "stance", disabled=(j == lost)) for j in range(6)}
    for leg in range(6):
        if leg != lost:
            expected = centres.get(leg, 0.0) * (hind if lost in (4, 5) else shift)
            assert gap_centre(leg, states, shift, hind) == pytest.approx(expected), leg
    # with all legs there (or nothing heard yet) every leg steps around the standing pose
    assert all(gap_centre(leg, {}, shift, hind) == 0.0 for leg in range(6))
    assert all(gap_centre(leg, {j: _behaviour(j, "swing") for j in range(6)}, shift, hind) == 0.0 for leg in range(6))


def test_a_stroke_centre_moves_at_the_step_widths_rate():
    c, ticks = 0.0, 0
    while c > -0.4:
        c = approach_one(c, -0.4, DT)
        ticks += 1
    assert c == pytest.approx(-0.4) and ticks == math.ceil(0.4 * STROKE_CHANGE_TIME / DT - 1e-9)
    assert approach_one(-0.4, -0.4, DT) == -0.4


def test_a_disabled_leg_is_bridged_so_front_and_hind_legs_couple():
    lost = _behaviour(2, "swing", disabled=True)
    assert _pep(0, lost) == pytest.approx(PC.cruse_pep)  # a leg held up inhibits nobody
    assert _pep(0, lost, _behaviour(4, "swing")) == pytest.approx(PC.cruse_pep - PC.cruse_rule1_same)
    assert _pep(4, lost, _behaviour(0, "stance", -1.0)) == pytest.approx(PC.cruse_pep + PC.cruse_rule3_same_front)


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


def test_straight_walking_steers_back_to_the_line_it_began_on():
    c = Coordinator(GAIT, DT)
    c.held_heading = 0.0
    assert c.line_heading((1.0, 0.0), "forward") == 0.0  # on the line: the held heading
    assert c.line_heading((1.0, -0.2), "forward") > 0.0  # drifted right: aim left of it
    assert c.line_heading((-1.0, -0.2), "backward") < 0.0  # backwards the body turns the other way


def test_leg_odometry_follows_the_stance_feet():
    odo = LegOdometry()
    for k in range(11):
        legs = [_behaviour(i, "stance") for i in range(6)]
        for b in legs:
            b.contact, b.foot = True, [0.3 - 0.01 * k, 0.1 * (b.leg - 3), -0.4]  # feet move back 1 cm a tick
        x, y = odo.update(legs, heading=math.pi / 2)  # facing +y
    assert x == pytest.approx(0.0, abs=1e-9) and y == pytest.approx(0.1)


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



def test_made_up_sources_never_hold_more_than_max_sources_nor_push_out_a_person():
    arb = Arbiter(ControlConfig(max_sources=4))
    arb.offer("cli", m.ControlCommand(direction="forward", hold=100.0), 0.0)
    for i in range(1000):  # each would otherwise be held for a day
        arb.offer(f"made-up-{i}", m.ControlCommand(direction="left", hold=86400.0), 0.0)
    assert len(arb.held) == 4 and "cli" in arb.held
    assert arb.resolve(1, 0.01).source == "cli"
    arb.offer("experiment", m.ControlCommand(direction="backward", hold=1.0), 0.0)  # ranks above every one held
    assert "experiment" in arb.held and len(arb.held) == 4

def test_a_hold_longer_than_its_source_may_hold_is_cut():
    arb = Arbiter(ControlConfig(max_holds={"cli": 600.0}, default_max_hold=60.0))
    assert arb.offer("cli", m.ControlCommand(direction="forward", hold=86400.0), 0.0) == 86400.0
    assert arb.offer("gamepad", m.ControlCommand(direction="left", hold=10.0), 0.0) is None
    assert arb.resolve(1, 599.0).source == "cli"
    assert arb.resolve(2, 601.0).source == "none"  # released after 600 s, not a day


def test_a_lost_middle_leg_passes_its_across_coupling_to_its_front_and_hind_neighbours():
    lost = _behaviour(2, "swing", disabled=True)
    assert across_senders(3, {2: lost}) == [(0, True), (4, True)]  # across from the gap: both of its neighbours
    assert across_senders(4, {2: lost}) == [(5, False), (3, True)]  # beside the gap: also the leg across from it
    assert across_senders(3, {}) == [(2, False)]
    # the bridged coupling inhibits with the front and hind pairs' strength, not the weak middle one
    assert _pep(3, lost, _behaviour(4, "swing")) == pytest.approx(PC.cruse_pep - PC.cruse_rule1_across)


def _ready(leg: int, stroke: float, pep: float) -> m.LegBehaviour:
    b = _behaviour(leg, "stance", stroke)
    b.pep = pep
    return b


def test_of_two_legs_released_in_one_tick_the_one_further_back_lifts_first():
    back, front = _ready(4, -0.9, -0.3), _ready(3, -0.1, 0.8)  # both past their PEP
    assert lifting_first(4, back, 3, -0.1, GAIT.done_below)
    assert not lifting_first(3, front, 4, -0.9, GAIT.done_below)
    rules = CruseRules(3, PC, GAIT.done_below)
    lost = _behaviour(2, "swing", disabled=True)
    # the middle leg counts the hind leg across the gap as swinging already: its PEP goes back
    states = {2: lost, 4: back}
    assert rules.pep(states, 1.0) - rules.pep(states, 1.0, stroke=-0.1) == pytest.approx(PC.cruse_rule1_across)
    hind = CruseRules(4, PC, GAIT.done_below)
    assert hind.pep({2: lost, 3: front}, 1.0, stroke=-0.9) == pytest.approx(hind.pep({2: lost, 3: front}, 1.0))


def test_support_margin_is_the_distance_to_the_nearest_edge_inside_and_negative_outside():
    square = [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0), (0.0, 0.5)]  # an inner point is ignored
    assert convex_hull(square) == [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
    assert support_margin(square) == pytest.approx(1.0)
    assert support_margin(square, (0.5, 0.0)) == pytest.approx(0.5)
    assert support_margin(square, (2.0, 0.0)) == pytest.approx(-1.0)
    assert support_margin([(0.0, 0.0), (1.0, 0.0)]) == -math.inf  # two feet carry nothing


def _standing(leg: int, phase: str = "stance") -> m.LegBehaviour:
    b = _behaviour(leg, phase)
    b.foot = [float(v) for v in R.foot_in_body_frame(R.LEGS[leg], R.STANDING_POSE)]
    return b


def test_the_centre_of_mass_lies_inside_a_tripod_and_on_the_edge_beside_a_lost_middle_leg():
    legs = {i: _standing(i) for i in range(6)}
    com = centre_of_mass(legs)
    assert abs(com[0]) < 0.02 and abs(com[1]) < 0.01
    tripod = standing_feet({i: b for i, b in legs.items() if i in (1, 2, 5)}, set())
    assert support_margin(tripod, com) > 0.1
    # middle left lost, front right and hind left in the air: front left, middle right and hind
    # right are left, and the diagonal between front left and hind right runs through the centre
    rest = standing_feet({i: b for i, b in legs.items() if i in (0, 3, 5)}, set())
    assert abs(support_margin(rest, com)) < 0.02


def _cruse(leg: int, patterns: PatternsConfig = PC) -> CruseLegBehaviour:
    return CruseLegBehaviour(leg, GAIT, patterns)


def _ctx(neighbours: dict[int, m.LegBehaviour], position: float = 0.0) -> LegContext:
    return LegContext(t=1.0, starting=False, position=position, neighbours=neighbours, stance_start=False)


def test_the_stance_legs_wait_while_one_of_them_stands_at_its_strokes_end_when_asked_to():
    waiting = _behaviour(3, "stance", -1.0)
    waiting.stance = m.BehaviourTrace(motivation=1.0, activity=1.0, reflection=0.0)
    wait = msgspec.structs.replace(PC, cruse_wait_for_legs=True)
    assert _cruse(0, wait).stance_speed(_ctx({3: waiting})) == 0.0
    assert _cruse(0, wait).stance_speed(_ctx({3: _behaviour(3, "stance", -0.5)})) == 1.0
    assert _cruse(3, wait).stance_speed(_ctx({3: waiting})) == 1.0  # its own end holds nobody but itself
    assert _cruse(0).stance_speed(_ctx({3: waiting})) == 1.0  # off by default


def test_a_swing_is_faster_the_less_the_others_support_the_body():
    legs = {i: _standing(i) for i in range(6)}
    tripod = {**legs, 0: _standing(0, "swing"), 4: _standing(4, "swing")}
    assert _cruse(3).swing_pace(_ctx(tripod)) == pytest.approx(1.0)  # a tripod carries it well
    lost = _standing(2, "swing")
    lost.disabled = True
    five = {**legs, 2: lost, 1: _standing(1, "swing")}
    assert _cruse(4).swing_pace(_ctx(five)) > 1.5  # on the edge: nearly twice as fast


def test_a_lift_off_waits_a_tick_and_for_support():
    leg = LegBehaviours(3, GAIT, DT)
    leg.phase = "stance"
    pb = _cruse(3)
    pb.stance_since, pb.pep = 0.0, PC.cruse_pep
    legs = {i: _standing(i) for i in range(6)}
    assert not pb.lift_off(leg, _ctx(legs, position=-0.9))  # ready, but the others have not seen it yet
    assert pb.lift_off(leg, _ctx(legs, position=-0.9))
    lost = _standing(2, "swing")
    lost.disabled = True
    unsupported = {**legs, 2: lost, 4: _standing(4, "swing"), 1: _standing(1, "swing")}
    pb.was_ready = True
    assert not pb.lift_off(leg, _ctx(unsupported, position=-0.9))  # two feet would be left



def test_a_lift_off_does_not_count_on_a_stance_foot_that_stands_in_the_air():
    leg = LegBehaviours(3, GAIT, DT)
    leg.phase = "stance"
    pb = _cruse(3)
    pb.stance_since, pb.pep, pb.was_ready = 0.0, PC.cruse_pep, True
    legs = {**{i: _standing(i) for i in range(6)}, 1: _standing(1, "swing"), 4: _standing(4, "swing")}
    assert pb.lift_off(leg, _ctx(legs, position=-0.9))  # 0, 2, 5 carry it
    pb.was_ready = True
    # the front left foot has had no ground contact for a while (posture.ground_after): 2 and 5 left
    assert not pb.lift_off(leg, replace(_ctx(legs, position=-0.9), airborne=frozenset({0})))


def test_a_swing_at_its_end_waits_for_its_foot_before_it_searches():
    g = GaitConfig(search_delay=0.1)
    leg = LegBehaviours(0, g, 0.01)
    leg.phase, leg.u, leg.was_active = "swing", 1.0, True
    for _ in range(9):  # 0.09 s at the end without contact: waiting, not yet reaching down
        leg._advance_swing(1.0, False, 1.0)
    assert leg.search == 0.0 and leg._lift_input() == 0.0
    for _ in range(5):
        leg._advance_swing(1.0, False, 1.0)
    assert leg.search > 0.0 and leg._lift_input() < 0.0
