"""The body's posture and the legs kept: the posture behaviours (body height, levelling, load), a
search's reach handed on to its leg, any set of lost legs and whether the rest can stand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from phasmid.services.legs.local.body_posture import LIFT_M, PostureBehaviours
from phasmid.services.legs.local.kinematics import feet_in_body_frame
from phasmid.services.legs.local.layer import LocalLayer
from phasmid.services.legs.local.stability import (
    STABLE_MARGIN,
    centre_of_mass_of,
    standing_margin_without,
    static_shares,
)
from phasmid.shared.schema import messages as m
from phasmid.shared.settings.config import Config, GaitConfig, PostureConfig
from phasmid.shared.world import robot as R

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
    return m.ImuReading(tick=0, stamp=0.0, orientation=q, angular_velocity=zero, linear_acceleration=zero)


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
