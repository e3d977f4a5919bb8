"""Where the legs in front found footing (rule 4 on this body): the legs' odometry, the touch-downs
remembered, and a swing behind them landing at the height they stood on, kept in its stance."""

from __future__ import annotations

import numpy as np
import pytest

from phasmid.services.legs.local.body_posture import LIFT_M, PostureBehaviours
from phasmid.services.legs.local.footing import Footing, stroke_line
from phasmid.services.legs.local.kinematics import feet_in_body_frame
from phasmid.services.legs.local.layer import LocalLayer
from phasmid.services.legs.local.params import PostureParams as PostureConfig
from phasmid.shared.schema import messages as m
from phasmid.shared.settings.config import Config
from phasmid.shared.world import robot as R

DT = 0.01
STANDING_FEET = feet_in_body_frame([list(R.STANDING_POSE)] * R.LEG_COUNT)
ON = PostureConfig(footing=True)


def _footing(cfg: PostureConfig = ON) -> Footing:
    g = Config().gait
    return Footing(cfg, *stroke_line(g.protraction, g.straight_stroke))


def _contacts(down: set[int] | None = None) -> m.FootContacts:
    on = set(range(R.LEG_COUNT)) if down is None else down
    return m.FootContacts(tick=0, stamp=0.0, contact=[i in on for i in range(R.LEG_COUNT)],
                          force=[100.0 if i in on else 0.0 for i in range(R.LEG_COUNT)], body_contact=False)


def _messages(swinging: dict[int, float] | None = None) -> dict[int, m.LegBehaviour]:
    """Every leg's behaviour message: stance, but the legs in ``swinging`` (leg: u)."""
    t = m.BehaviourTrace(motivation=1.0, activity=1.0, reflection=0.0)
    swinging = swinging or {}
    return {i: m.LegBehaviour(tick=0, stamp=0.0, leg=i, swing=t, stance=t, walking=True,  # type: ignore[arg-type]
                              phase="swing" if i in swinging else "stance", u=swinging.get(i, 0.5))
            for i in range(R.LEG_COUNT)}


def _walk(f: Footing, feet: np.ndarray, metres: float, speed: float = 0.1) -> np.ndarray:
    """The stance feet moved back by ``metres`` (the body walked on at ``speed``, m/s)."""
    ticks = max(1, round(metres / speed / DT))
    for _ in range(ticks):
        feet = feet.copy()
        feet[:, 0] -= metres / ticks
        f.step(feet, _contacts(), None, _messages(), True, frozenset())
    return feet


def test_the_body_s_travel_is_how_far_its_stance_feet_moved_back():
    f = _footing()
    f.step(STANDING_FEET, _contacts(), None, _messages(), True, frozenset())
    _walk(f, STANDING_FEET, 0.3)
    assert f.travel == pytest.approx(0.3)
    assert f.speed == pytest.approx(0.1, rel=0.01)
    assert f.body_z == pytest.approx(0.0, abs=1e-12)  # level ground: the body kept its height


def _step_to(f: Footing, feet: np.ndarray, leg: int, along: float, dz: float = 0.0) -> np.ndarray:
    """``leg`` swings and touches down at ``along`` (m on the path walked), ``dz`` higher than standing."""
    feet = feet.copy()
    f.step(feet, _contacts(set(range(R.LEG_COUNT)) - {leg}), None, _messages({leg: 0.5}), True, frozenset())
    feet[leg, 0] = along - f.travel
    feet[leg, 2] = STANDING_FEET[leg, 2] + dz
    f.step(feet, _contacts(), None, _messages(), True, frozenset())
    return feet


def _box_ahead_of_leg_2(dz: float = 0.06, beyond: float = 0.0, edge: bool = False) -> tuple[Footing, np.ndarray, float]:
    """The left front leg (0) stood on the ground at a place, then ``dz`` higher a step further
    (a box); the left middle leg (2) stood where leg 0 first did; the body then walked on until leg
    2's swing comes down where leg 0 stood higher (``beyond`` m further). ``edge``: leg 0 also found
    the ground 3 cm past that footing (the box's far edge)."""
    f = _footing()
    feet = STANDING_FEET.copy()
    f.step(feet, _contacts(), None, _messages(), True, frozenset())
    low = f.travel + STANDING_FEET[0, 0] + 0.05
    feet = _step_to(f, feet, 0, low)
    feet = _step_to(f, feet, 0, low + 0.1, dz)
    if edge:
        feet = _step_to(f, feet, 0, low + 0.13)
    feet = _walk(f, feet, 0.4)
    feet = _step_to(f, feet, 2, low)
    # the swing's end (stroke +1: step width 1, no centre), and the body's walk until then from mid-swing
    lands = f.mid_x[2] + f.per_stroke_x[2] + 0.1 * 0.5 * Config().gait.swing_time
    return f, _walk(f, feet, low + 0.1 + beyond - lands - f.travel), low


def test_a_swing_behind_a_leg_that_stood_higher_lands_higher_and_keeps_it():
    f, feet, _ = _box_ahead_of_leg_2()
    all_down = set(range(R.LEG_COUNT))
    f.step(feet, _contacts(all_down - {2}), None, _messages({2: 0.25}), True, frozenset())
    assert f.anticipated[2] == pytest.approx(0.5 * 0.06 / LIFT_M)  # half-way through the ramp (0.5 of u)
    f.step(feet, _contacts(all_down - {2}), None, _messages({2: 0.8}), True, frozenset())
    assert f.anticipated[2] == pytest.approx(0.06 / LIFT_M)
    # the right middle leg (3) swings too, but nothing was found on its side: flat ground expected
    f.step(feet, _contacts(all_down - {2, 3}), None, _messages({2: 0.8, 3: 0.8}), True, frozenset())
    assert f.anticipated[3] == 0.0
    # leg 2 touches down: its stance keeps what its swing anticipated
    kept = f.step(feet, _contacts(), None, _messages(), True, frozenset())
    assert kept == {2: pytest.approx(0.06 / LIFT_M)}
    assert f.anticipated[2] == 0.0


def test_no_footing_is_anticipated_far_from_where_it_was_found_at_an_edge_or_for_a_small_step():
    for case in ({"beyond": 0.2}, {"edge": True}, {"dz": 0.01}):
        f, feet, _ = _box_ahead_of_leg_2(**case)  # type: ignore[arg-type]
        f.step(feet, _contacts(), None, _messages({2: 0.8}), True, frozenset())
        assert f.anticipated[2] == 0.0, case
    # a front leg has nobody ahead of it: its own touch-downs do not count
    f, feet, _ = _box_ahead_of_leg_2()
    f.step(feet, _contacts(), None, _messages({0: 0.8}), True, frozenset())
    assert f.anticipated[0] == 0.0


def test_a_lost_leg_is_bridged_the_hind_leg_takes_the_front_leg_s_footing():
    f, feet, low = _box_ahead_of_leg_2()
    f.found[4].append((low, STANDING_FEET[4, 2]))  # the hind leg stood where the front leg first did
    f.step(feet, _contacts(), None, _messages({4: 0.8}), True, frozenset({2}))
    assert f.anticipated[4] == 0.0  # its landing is elsewhere: the front leg's box is far ahead of it
    f.found[4].clear()
    f.found[4].append((low, STANDING_FEET[4, 2]))
    f.travel += f.mid_x[2] - f.mid_x[4] + f.per_stroke_x[2] - f.per_stroke_x[4]  # the body walked on to it
    f.step(feet, _contacts(), None, _messages({4: 0.8}), True, frozenset({2}))
    assert f.anticipated[4] == pytest.approx(0.06 / LIFT_M)
    f.step(feet, _contacts(), None, _messages({4: 0.8}), True, frozenset())  # with leg 2 there: its footing
    assert f.anticipated[4] == 0.0


def test_a_leg_s_posture_height_carries_its_swing_s_anticipation_and_keeps_it_after_touch_down():
    p = PostureBehaviours(ON, DT, footing=_footing())
    joints = m.JointState(tick=0, stamp=0.0, position=[list(R.STANDING_POSE)] * R.LEG_COUNT,
                          velocity=[[0.0] * 4] * R.LEG_COUNT, effort=[[0.0] * 4] * R.LEG_COUNT,
                          target=[list(R.STANDING_POSE)] * R.LEG_COUNT, head=[0.0, 0.0])
    p.step(joints, _contacts(), None, True, previous=_messages())
    assert p.footing is not None
    p.footing.anticipated[4] = 0.4  # as a swing of leg 4 had found it (lift units)
    p.footing._phase[4] = "swing"
    swinging = p.height[4]
    h = p.step(joints, _contacts(), None, True, previous=_messages())  # leg 4 stands
    assert swinging == pytest.approx(0.4, abs=1e-6)
    assert h[4] == pytest.approx(0.4, abs=0.02)  # no jump back at the hand-over
    assert p.corrections["body_height"][4] == pytest.approx(0.4, abs=0.02)
    # the layer has it by default, and nothing of it where it is switched off
    assert LocalLayer(tuple(range(R.LEG_COUNT)), Config()).posture.footing is not None
    assert LocalLayer(tuple(range(R.LEG_COUNT)), Config(), PostureConfig(footing=False)).posture.footing is None
