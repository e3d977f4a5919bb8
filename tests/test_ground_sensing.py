"""The ground sensed before it is touched: the antennae's rays in a real SAPIEN scene, the profile
the ground node makes of them, the front legs' swings anticipating from it where it is sure, and
the dataflow that removes the node."""

from __future__ import annotations

import math

import numpy as np
import pytest

from phasmid.services.ground.params import GroundParams
from phasmid.services.ground.profile import GroundProfile
from phasmid.services.legs.local.body_posture import LIFT_M
from phasmid.services.legs.local.footing import Footing, stroke_line
from phasmid.services.legs.local.kinematics import feet_in_body_frame
from phasmid.services.legs.local.params import PostureParams
from phasmid.shared.schema import dataflow
from phasmid.shared.schema import messages as m
from phasmid.shared.schema.keys import Keys
from phasmid.shared.settings.config import AntennaConfig, Config, build_config
from phasmid.shared.world import robot as R
from phasmid.shared.world.antennae import antenna_rays

DT = 0.01
K = Keys("lauron")
STANDING_FEET = feet_in_body_frame([list(R.STANDING_POSE)] * R.LEG_COUNT)
BOX_TOP = 0.12


def _sim(objects: list[dict]):
    from phasmid.services.sim.simulation import Simulation
    from phasmid.shared.world.world import load_world

    cfg = build_config(overrides=["sim.camera.enabled=false"], base={"sim": {"objects": objects}})
    return Simulation(cfg, load_world(cfg.sim.world), lambda *_a: None)


def _profile_of(sim, ticks: int = 40) -> GroundProfile:
    profile = GroundProfile(GroundParams(), AntennaConfig(), DT)
    for _ in range(ticks):
        sim.step()
        profile.update(sim.antenna_ranges().range, (0.0, 0.0))
    return profile


def test_the_rays_point_down_ahead_of_each_front_leg_on_its_side():
    origins, directions, sides = antenna_rays(AntennaConfig())
    assert len(origins) == 2 * len(AntennaConfig().ahead)
    assert np.all(directions[:, 2] < 0) and np.all(directions[:, 0] > 0)  # down and forward
    assert np.all(np.sign(directions[:, 1]) == sides)  # the left antenna's rays to the left


def test_on_flat_ground_the_profile_is_the_ground_under_the_body_and_sure_of_it():
    sim = _sim([])
    p = _profile_of(sim)
    body_z = float(sim.robot.root_pose().p[2])
    for side in (1.0, -1.0):
        sure = [h for h, c in zip(p.height[side], p.confidence[side], strict=True) if c > 0.6]
        assert len(sure) >= 6
        assert np.allclose(np.array(sure) + body_z, 0.0, atol=0.01)  # the ground plane, through the robot's own legs


def test_a_box_ahead_shows_as_its_top_past_its_face_on_the_side_it_is():
    # a 12 cm box before the left legs only, its near face 0.6 m ahead of the body
    sim = _sim([{"name": "box", "shape": "box", "size": [0.6, 0.3, BOX_TOP], "position": [0.9, 0.3, BOX_TOP / 2]}])
    p = _profile_of(sim)
    body_z = float(sim.robot.root_pose().p[2])
    left = {round(x, 2): (h + body_z, c) for x, h, c in zip(p.x, p.height[1.0], p.confidence[1.0], strict=True)}
    right = [h + body_z for h, c in zip(p.height[-1.0], p.confidence[-1.0], strict=True) if c > 0.6]
    on_top = [h for x, (h, c) in left.items() if x >= 0.66 and c > 0.6]
    before = [h for x, (h, c) in left.items() if x <= 0.54 and c > 0.6]
    assert on_top and np.allclose(on_top, BOX_TOP, atol=0.015)
    assert before and np.allclose(before, 0.0, atol=0.015)
    assert right and np.allclose(right, 0.0, atol=0.015)  # the right side saw no box


def _profile_message(left: list[float], confidence: float = 1.0) -> m.GroundProfile:
    p = GroundParams()
    x = [p.first + i * p.bin_width for i in range(p.bins)]
    flat = [-R.standing_height()] * p.bins
    return m.GroundProfile(tick=0, stamp=0.0, x=x, left=left, right=flat, left_confidence=[confidence] * p.bins,
                           right_confidence=[1.0] * p.bins)


def _front_swing(profile: m.GroundProfile | None, u: float = 0.8) -> float:
    """Leg 0's anticipation in its swing (at ``u``) over ``profile``, the body standing."""
    g = Config().gait
    f = Footing(PostureParams(), *stroke_line(g.protraction, g.straight_stroke))
    t = m.BehaviourTrace(motivation=1.0, activity=1.0, reflection=0.0)

    def msgs(phase: str) -> dict[int, m.LegBehaviour]:
        return {i: m.LegBehaviour(tick=0, stamp=0.0, leg=i, swing=t, stance=t, walking=True,  # type: ignore[arg-type]
                                  phase=phase if i == 0 else "stance", u=u) for i in range(R.LEG_COUNT)}

    down = m.FootContacts(tick=0, stamp=0.0, contact=[True] * 6, force=[100.0] * 6, body_contact=False)
    for _ in range(3):  # standing: each foot's ground known
        f.step(STANDING_FEET, down, (0.0, 0.0), msgs("stance"), True, frozenset())
    f.profile = profile
    f.step(STANDING_FEET, down, (0.0, 0.0), msgs("swing"), True, frozenset())
    return float(f.anticipated[0])


def test_a_front_leg_s_swing_lands_on_the_step_its_antenna_felt():
    bins = GroundParams().bins
    top = [-R.standing_height() + BOX_TOP] * bins
    assert _front_swing(_profile_message(top)) == pytest.approx(BOX_TOP / LIFT_M, abs=0.05)
    assert _front_swing(_profile_message([-R.standing_height()] * bins)) == 0.0  # flat ahead: nothing to anticipate


def test_a_front_leg_meets_the_ground_by_its_reflexes_where_the_profile_is_unsure_at_an_edge_or_absent():
    bins = GroundParams().bins
    top = [-R.standing_height() + BOX_TOP] * bins
    assert _front_swing(_profile_message(top, confidence=0.3)) == 0.0
    edge = [-R.standing_height() + (BOX_TOP if i % 2 else 0.0) for i in range(bins)]  # a face in every window
    assert _front_swing(_profile_message(edge)) == 0.0
    assert _front_swing(None) == 0.0  # no sensing node in the run: today's reactive climb


def test_a_dataflow_without_the_ground_node_runs_the_legs_without_waiting_for_its_profile(tmp_path):
    f = tmp_path / "blind.toml"
    f.write_text('extends = "phasmid"\nremove = ["ground"]\n')
    df = dataflow.from_spec(dataflow.load(f))
    assert df.check() == []
    keys = [k for k, *_ in df.inputs("legs-local", K)]
    assert not any(k.endswith("ground/profile") for k in keys)
    shipped = dataflow.shipped_dataflow()
    assert any(k.endswith("ground/profile") for k, *_ in shipped.inputs("legs-local", K))


def test_an_optional_input_must_have_a_lag(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text('extends = "phasmid"\n[nodes.patterns]\ninputs = { "ground/profile" = { lag = "as-it-comes", optional = true } }\n')
    problems = dataflow.from_spec(dataflow.load(f)).check()
    assert any("input ground/profile: optional applies to an input with a lag" in p for p in problems), problems


def test_a_front_leg_s_swing_follows_a_ramp_its_antenna_felt():
    p = GroundParams()
    rise = math.tan(math.radians(15))
    x = [p.first + i * p.bin_width for i in range(p.bins)]
    ramp = [-R.standing_height() + rise * (xi - 0.3) for xi in x]  # a 15° ramp from 0.3 m ahead
    got = _front_swing(_profile_message(ramp))
    g = Config().gait
    f = Footing(PostureParams(), *stroke_line(g.protraction, g.straight_stroke))
    lands = f.mid_x[0] + f.per_stroke_x[0]  # the swing's end: stroke +1 (step width 1), the body standing
    assert got == pytest.approx(rise * (lands - 0.3) / LIFT_M, abs=0.03)  # on the line: a ramp is no edge


def test_a_profile_whose_bins_and_heights_disagree_is_rejected_by_its_type():
    import msgspec

    good = msgspec.json.encode(_profile_message([-0.4] * GroundParams().bins))
    assert msgspec.json.decode(good, type=m.GroundProfile).x
    short = msgspec.json.decode(good)
    short["left"] = short["left"][:3]
    with pytest.raises(msgspec.ValidationError, match="one height and one confidence per side"):
        msgspec.json.decode(msgspec.json.encode(short), type=m.GroundProfile)
    backwards = msgspec.json.decode(good)
    backwards["x"] = backwards["x"][::-1]
    with pytest.raises(msgspec.ValidationError, match="go forward"):
        msgspec.json.decode(msgspec.json.encode(backwards), type=m.GroundProfile)


def test_hostile_ranges_never_make_a_profile_its_own_type_rejects():
    import msgspec

    p = GroundProfile(GroundParams(), AntennaConfig(), DT)
    n = 2 * len(AntennaConfig().ahead)
    for ranges, attitude in (([99.0] * n, (-1.0, 0.22)), ([99.0] * n, (3.1, 0.0)), ([0.0] * n, (0.0, 0.0))):
        p.update(ranges, attitude)
        msg = msgspec.json.encode(p.message(0, 0.0))
        assert msgspec.json.decode(msg, type=m.GroundProfile)  # within its bounds: legs-local takes it


def test_an_optional_input_from_a_node_started_only_when_asked_is_not_waited_for(tmp_path):
    f = tmp_path / "asked.toml"
    f.write_text('extends = "phasmid"\n[nodes.ground]\nstart = "asked"\n')
    df = dataflow.from_spec(dataflow.load(f))
    assert not any(k.endswith("ground/profile") for k, *_ in df.inputs("legs-local", K))
