"""The body's posture and the legs kept: the posture behaviours (body height, levelling, load), a
search's reach handed on to its leg, any set of lost legs and whether the rest can stand."""

from __future__ import annotations

import itertools
import math

import msgspec
import numpy as np
import pytest

from phasmid.services.legs.local.body_posture import LIFT_M, PostureBehaviours
from phasmid.services.legs.local.kinematics import feet_in_body_frame
from phasmid.services.legs.local.layer import LocalLayer
from phasmid.services.legs.local.params import PostureParams as PostureConfig
from phasmid.shared.schema import messages as m
from phasmid.shared.settings.config import Config, GaitConfig
from phasmid.shared.world import robot as R
from phasmid.shared.world.statics import (
    STABLE_MARGIN,
    centre_of_mass_of,
    standing_margin_without,
    static_shares,
)

DT = 0.01
STANDING = [list(R.STANDING_POSE)] * R.LEG_COUNT


def _joints(q: list[list[float]] = STANDING) -> m.JointState:
    z = [[0.0] * 4] * R.LEG_COUNT
    return m.JointState(tick=0, stamp=0.0, position=q, velocity=z, effort=z, target=q, head=[0.0, 0.0])


def _contacts(force: list[float] | None = None) -> m.FootContacts:
    f = force or [100.0] * R.LEG_COUNT
    return m.FootContacts(tick=0, stamp=0.0, contact=[x > 1.0 for x in f], force=f, body_contact=False)


def _imu(roll: float = 0.0, pitch: float = 0.0) -> m.ImuReading:
    # Z-Y-X: q = qy(pitch) * qx(roll)
    cr, sr, cp, sp = math.cos(roll / 2), math.sin(roll / 2), math.cos(pitch / 2), math.sin(pitch / 2)
    q = m.Quaternion(x=cp * sr, y=sp * cr, z=-sp * sr, w=cp * cr)
    zero = m.Vector3(x=0.0, y=0.0, z=0.0)
    g = 9.81  # the accelerometer at rest: gravity, turned into the tilted body's frame
    down = m.Vector3(x=-g * math.sin(pitch), y=g * math.sin(roll) * math.cos(pitch), z=g * math.cos(roll) * math.cos(pitch))
    return m.ImuReading(tick=0, stamp=0.0, orientation=q, angular_velocity=zero, linear_acceleration=down)


def _run(p: PostureBehaviours, seconds: float, **kw) -> np.ndarray:
    for _ in range(int(seconds / DT)):
        h = p.step(kw.get("joints", _joints()), kw.get("contacts", _contacts()), kw.get("imu", _imu()), True)
    return h


def test_standing_level_and_evenly_loaded_asks_for_nothing():
    p = PostureBehaviours(PostureConfig(), DT)
    h = _run(p, 2.0)
    assert np.allclose(h, 0.0, atol=1e-9)
    assert all(b.activity > 0.9 and b.reflection < 0.01 for b in p.behaviours.values())


def test_levelling_extends_the_low_side_and_shortens_the_high_one():
    p = PostureBehaviours(PostureConfig(), DT)
    h = _run(p, 0.5, imu=_imu(pitch=math.radians(8)))  # nose down
    front, hind = [h[i] for i in (0, 1)], [h[i] for i in (4, 5)]
    assert max(front) < -0.05 and min(hind) > 0.05  # the front legs extend, the hind legs shorten
    p = PostureBehaviours(PostureConfig(), DT)
    h = _run(p, 0.5, imu=_imu(roll=math.radians(8)))  # left side up
    left, right = [h[g.index] for g in R.LEGS if g.is_left], [h[g.index] for g in R.LEGS if not g.is_left]
    assert min(left) > 0.05 and max(right) < -0.05
    assert p.behaviours["levelling"].reflection > 0.5  # far from level: the rating says so


def test_body_height_lowers_a_body_that_stands_too_high_over_its_feet():
    low = [[d, a, b - 0.3, g + 0.3] for d, a, b, g in STANDING]  # every leg extended: the body higher
    p = PostureBehaviours(PostureConfig(), DT)
    h = _run(p, 1.0, joints=_joints(low))
    assert np.all(h > 0.05)  # every supporting leg shortens (lift units)
    assert np.allclose(h, h[0])  # alike: the height is the body's, not one leg's


def test_load_extends_a_foot_that_carries_too_little_where_it_may_correct():
    force = [120.0, 120.0, 10.0, 120.0, 120.0, 120.0]  # leg 2 barely touches
    p = PostureBehaviours(PostureConfig(load_rate=0.3), DT)
    h = _run(p, 1.0, contacts=_contacts(force))
    assert h[2] < -0.1 and all(abs(h[i]) < 0.05 for i in (0, 1, 3, 4, 5))
    rating = PostureBehaviours(PostureConfig(), DT)  # the default: it rates the load, corrects nothing
    assert np.allclose(_run(rating, 1.0, contacts=_contacts(force)), 0.0)
    # leg 2 carries 1.6 % of the weight where the polygon gives it ~16.6 %: 0.9 of an even share
    # short, 0.4 beyond the band
    assert rating.behaviours["load"].reflection == pytest.approx(0.4, abs=0.01)


def test_load_expects_the_feet_beside_a_lost_leg_to_carry_more():
    feet = feet_in_body_frame(STANDING)
    kept = [0, 1, 2, 3, 4]  # the right hind leg lost
    com = centre_of_mass_of({i: (float(feet[i, 0]), float(feet[i, 1])) for i in range(R.LEG_COUNT)})
    shares = static_shares([(float(feet[i, 0]), float(feet[i, 1])) for i in kept], com)
    assert sum(shares) == pytest.approx(1.0)
    assert shares[3] > 0.25 and shares[4] > 0.25 and shares[0] < 0.1  # the diagonal beside the gap carries it
    # feet loaded as the statics says are not corrected, even at a rate that corrects
    force = [600.0 * x for x in shares] + [0.0]
    p = PostureBehaviours(PostureConfig(load_rate=0.3), DT)
    h = _run(p, 1.0, contacts=_contacts(force))
    assert np.allclose(h, 0.0, atol=1e-9) and p.behaviours["load"].reflection < 0.05
    # loaded evenly instead, the front foot across the gap carries too much and is shortened
    even = [120.0] * 5 + [0.0]
    p = PostureBehaviours(PostureConfig(load_rate=0.3), DT)
    h = _run(p, 1.0, contacts=_contacts(even))
    assert h[0] > 0.03


def test_a_swing_that_found_lower_ground_hands_its_reach_to_its_leg():
    p = PostureBehaviours(PostureConfig(enabled=False), DT, search_depth=0.8)
    t = m.BehaviourTrace(motivation=1.0, activity=1.0, reflection=0.0)

    def msg(phase: str, elevate: float) -> dict[int, m.LegBehaviour]:
        return {3: m.LegBehaviour(tick=0, stamp=0.0, leg=3, swing=t, stance=t, phase=phase, u=1.0,  # type: ignore[arg-type]
                                  elevate=elevate)}

    p.step(_joints(), _contacts(), _imu(), True, previous=msg("swing", -0.5))  # half-way down its search
    h = p.step(_joints(), _contacts(), _imu(), True, previous=msg("stance", 0.0))  # and stands there
    assert h[3] == pytest.approx(-0.4)  # extended by what it reached (lift units): no jump back
    assert h[3] * LIFT_M == pytest.approx(-0.048)


def _stance_messages(phase: str = "stance") -> dict[int, m.LegBehaviour]:
    t = m.BehaviourTrace(motivation=1.0, activity=1.0, reflection=0.0)
    return {i: m.LegBehaviour(tick=0, stamp=0.0, leg=i, swing=t, stance=t, phase=phase, u=0.5)  # type: ignore[arg-type]
            for i in range(R.LEG_COUNT)}


def test_a_stance_foot_off_the_ground_reaches_down_until_it_finds_it_where_it_may():
    cfg = PostureConfig(ground_rate=1.0)  # the default is 0: counted as in the air, not reached
    p = PostureBehaviours(cfg, DT)
    lifted = _contacts([120.0, 0.0, 120.0, 120.0, 120.0, 120.0])  # leg 1 stands in the air
    tilted = _imu(roll=math.radians(-6))  # left side down: the levelling would shorten the right legs
    waited = round(cfg.ground_after / DT)
    heights = [p.step(_joints(), lifted, _imu(), True, previous=_stance_messages())[1] for _ in range(waited)]
    assert p.airborne() == frozenset() and all(abs(h) < 1e-6 for h in heights)  # a contact's flicker costs nothing
    heights = [p.step(_joints(), lifted, tilted, True, previous=_stance_messages())[1] for _ in range(40)]
    assert p.airborne() == {1}
    assert -heights[-1] == pytest.approx(cfg.ground_rate * 40 * DT, rel=0.15)  # extended (lift units)
    assert all(b <= a + 1e-9 for a, b in itertools.pairwise(heights))  # never shortened while it seeks
    # found: it stops there, and the other right legs still follow the levelling
    h_found = p.step(_joints(), _contacts(), tilted, True, previous=_stance_messages())
    assert p.airborne() == frozenset() and h_found[1] == pytest.approx(heights[-1], abs=0.02)
    # a swing's foot in the air is no stance foot: nothing reaches
    q = PostureBehaviours(cfg, DT)
    for _ in range(50):
        h = q.step(_joints(), lifted, _imu(), True, previous=_stance_messages("swing"))
    assert q.airborne() == frozenset() and abs(h[1]) < 1e-6
    # a missed step: the swing's search found nothing, so its stance is in the air from its start
    searching = {i: msgspec.structs.replace(b, elevate=-0.5) for i, b in _stance_messages("swing").items()}
    for _ in range(round(cfg.ground_after / DT) + 1):
        q.step(_joints(), lifted, _imu(), True, previous=searching)
    q.step(_joints(), lifted, _imu(), True, previous=_stance_messages())
    assert q.airborne() == {1}
    # by default the foot counts as in the air, and its leg is left as it is
    d = PostureBehaviours(PostureConfig(), DT)
    for _ in range(50):
        h = d.step(_joints(), lifted, _imu(), True, previous=_stance_messages())
    assert d.airborne() == {1} and abs(h[1]) < 1e-6


def test_a_leg_beyond_its_range_lowers_the_body_instead_of_tipping_it_where_asked():
    off = PostureBehaviours(PostureConfig(), DT)  # the default: the leg is clipped alone
    off.corrections["body_height"][:] = -0.5
    off.corrections["levelling"][0] = -0.6
    _run(off, 0.5)
    assert off.shift == 0.0
    cfg = PostureConfig(level_first=True)
    p = PostureBehaviours(cfg, DT)
    p.corrections["levelling"][:] = [-0.6, -0.6, -0.2, -0.2, 0.2, 0.2]  # nose up: the front legs extended
    p.corrections["body_height"][:] = -0.5  # ...and the body raised: the front legs 0.3 beyond the range
    clipped = np.clip(sum(p.corrections.values()), -cfg.max_extend, cfg.max_shorten)
    for _ in range(300):
        p._follow_excess(frozenset())
    h = p.height
    assert p.shift == pytest.approx(0.3, abs=1e-3)
    assert h[0] == pytest.approx(-cfg.max_extend, abs=1e-3)
    # every leg shortened by the excess: the attitude the levelling asks for is kept
    assert h[0] - h[4] == pytest.approx(-0.8, abs=1e-3) and clipped[0] - clipped[4] == pytest.approx(-0.5)
    # a lost leg's corrections do not lower the body
    q = PostureBehaviours(cfg, DT)
    q.corrections["body_height"][:] = -0.5
    q.corrections["levelling"][3] = -0.9
    for _ in range(300):
        q._follow_excess(frozenset({3}))
    assert q.shift == pytest.approx(0.0)


def test_a_leg_set_is_parsed_and_checked_for_a_stable_stance():
    assert R.leg_list("0,5") == (0, 5) and R.leg_list("3") == (3,) and R.leg_list("5,0,5") == (0, 5)
    for bad in ("6", "a", ""):
        with pytest.raises(ValueError, match="0-5"):
            R.leg_list(bad)
    assert standing_margin_without(set()) > 0.3
    for lost in ({2, 3}, {0, 5}, {1, 4}):  # both middle legs, a diagonal pair
        assert standing_margin_without(lost) >= STABLE_MARGIN
    assert standing_margin_without({4, 5}) < 0  # both hind legs: the body tips backwards


def test_every_lost_leg_of_a_set_is_held_up_out_of_the_gait():
    cfg = Config(gait=GaitConfig(disabled_legs=[0, 5]))
    layer = LocalLayer(tuple(range(R.LEG_COUNT)), cfg)
    out = layer.step(1, 0.01, _joints(), _contacts(), None, imu=_imu())
    assert [b.disabled for b in out] == [True, False, False, False, False, True]
    assert all(b.phase == "swing" and b.u == 0.5 for b in out if b.disabled)


def test_the_levelling_pitches_the_body_with_a_slope_beyond_what_the_legs_level():
    rise = math.tan(math.radians(15))  # the feet stand on a 15° slope up ahead, the body level
    feet = feet_in_body_frame(STANDING)
    feet[:, 2] += rise * feet[:, 0]
    p = PostureBehaviours(PostureConfig(), DT)
    for _ in range(int(3.0 / DT)):
        h = p.step(_joints(), _contacts(), _imu(), True, feet=feet)
    reach = math.degrees(PostureConfig().level_reach)
    assert math.degrees(p.slope) == pytest.approx(-(15.0 - reach), abs=0.3)  # nose up by the slope beyond it
    assert max(h[i] for i in (0, 1)) < -0.05 and min(h[i] for i in (4, 5)) > 0.05  # front legs extend, hind shorten
    for cfg in (PostureConfig(follow_slope=0.0), PostureConfig(level_reach=math.radians(16))):
        level = PostureBehaviours(cfg, DT)
        for _ in range(int(3.0 / DT)):
            level.step(_joints(), _contacts(), _imu(), True, feet=feet)
        assert level.slope == 0.0  # level to gravity: not following, or the legs level it
