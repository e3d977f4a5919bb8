"""The body on uneven ground through real processes: stairs climbed and an 8 cm step walked down
with the posture behaviours (the stairs' report shows them in its behaviour plot; the legs
behind land at the height the front legs found, the front legs at the height their antennae
felt), and both middle legs lost.
The rest of the terrain set (ramp, rough, both patterns each) is the longer
``make terrain`` profile (tests/terrain_profile.py), measured in docs/experiments.md."""

from __future__ import annotations

import itertools

import matplotlib.pyplot as plt
import numpy as np
import pytest
from test_eval_e2e import phasmid_eval
from test_walking_e2e import packed_run

from phasmid.evaluation import figures as F
from phasmid.evaluation.reader import Recording
from phasmid.evaluation.rundata import POSTURE_NAMES, load

pytestmark = pytest.mark.e2e

BOUND_DEG = 15.0  # the terrain experiments' roll and pitch bound (experiments/*.toml)


@pytest.fixture(scope="module")
def stairs_run(tmp_path_factory):
    rc, result, out = packed_run(tmp_path_factory.mktemp("stairs"), "stairs", "--pattern", "cruse")
    assert result, out
    return rc, result, out


def test_cruse_climbs_the_stairs_within_the_roll_and_pitch_bound(stairs_run):
    rc, result, out = stairs_run
    assert rc == 0 and result["pass"], out
    mt = result["metrics"]
    assert mt["height_gain"] >= 0.12 and mt["body_rear_x_final"] >= 1.6
    assert mt["roll_abs_max"] <= BOUND_DEG and mt["pitch_abs_max"] <= BOUND_DEG


def test_the_stairs_posture_behaviours_act_and_the_report_plots_them(stairs_run):
    _rc, result, _out = stairs_run
    with Recording(result["recording"]) as rec:
        data = load(rec)
        heights = [b.height for _s, b, _ in rec.messages("legs/0/behaviour") if b.walking]
    assert len(data.posture_t) > 100 and data.posture.shape[1] == 2 * len(POSTURE_NAMES)
    activity = data.posture[:, : len(POSTURE_NAMES)]
    assert np.all(activity.max(axis=0) > 0.9)  # every posture behaviour woke while walking
    # climbing, the body height behaviour had something to do: its reflection left its goal
    assert data.posture[:, len(POSTURE_NAMES)].max() > 0.3
    assert max(abs(h) for h in heights) > 0.05  # lift units: leg 0's height was corrected on the way
    fig = F.behaviours(data)  # the report's behaviour plot: the posture rows below the leg's
    labels = {t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()}
    assert {f"{n} activity" for n in POSTURE_NAMES} <= labels and {f"{n} reflection" for n in POSTURE_NAMES} <= labels
    assert any(ax.get_ylabel() == "leg height (cm)" for ax in fig.axes)
    plt.close(fig)


def _swing_rises(rec: Recording, leg: int) -> list[float]:
    """How much higher (lift units) each of the leg's walking swings ended than it began."""
    msgs = [b for _s, b, _ in rec.messages(f"legs/{leg}/behaviour") if b.walking]
    rises, start = [], None
    for a, b in itertools.pairwise(msgs):
        if a.phase == "stance" and b.phase == "swing":
            start = a.height
        elif a.phase == "swing" and b.phase == "stance" and start is not None:
            rises.append(a.height - start)
            start = None
    return rises


def test_on_the_stairs_the_legs_behind_land_at_the_height_the_front_legs_found(stairs_run):
    _rc, result, _out = stairs_run
    with Recording(result["recording"]) as rec:
        rises = {i: _swing_rises(rec, i) for i in range(6)}
    step = 0.05 / 0.12  # a 5 cm rise in lift units
    # the middle and hind legs' swings took a rise on: they came down higher than they lifted off
    # (seeds 0-2: 9, 6 and 6 swings over 0.6 of a rise; none without the footing, whose swings
    # rose by 0.14 units at most); the front legs have nobody in front of them (the next test)
    behind = [r for i in (2, 3, 4, 5) for r in rises[i] if r > step * 0.6]
    assert len(behind) >= 4, rises


def test_on_the_stairs_the_front_legs_land_on_the_steps_their_antennae_felt(stairs_run):
    _rc, result, _out = stairs_run
    with Recording(result["recording"]) as rec:
        rises = {i: _swing_rises(rec, i) for i in (0, 1)}
        profiles = sum(1 for _ in rec.messages("ground/profile"))
    step = 0.05 / 0.12  # a 5 cm rise in lift units
    # the front legs have nobody in front of them: their swings took steps from the sensed
    # profile, coming down higher than they lifted off (seed 21: 3 with Cruse, 2 with the CPG; with
    # antennae that touch nothing, none: a landing near a step's face is left to the reflexes)
    front = [r for i in (0, 1) for r in rises[i] if r > step * 0.6]
    assert len(front) >= 1, rises
    assert profiles > 1000 and result["metrics"]["ground_profile_error_median"] < 0.02


def test_the_stairs_report_shows_the_sensed_ground_against_the_ground_met(stairs_run, tmp_path):
    _rc, result, _out = stairs_run
    mt = result["metrics"]
    assert mt["ground_profile_confident_share"] > 0.5 and mt["ground_profile_steps_missed"] < 0.05
    r = phasmid_eval(result["recording"], "--out", str(tmp_path / "eval"))
    assert r.returncode == 0, r.stdout + r.stderr
    assert "The ground ahead as the ground-sensing node reported it" in (tmp_path / "eval" / "report.html").read_text()


def test_the_cpg_walks_off_a_platform_onto_lower_ground(tmp_path):
    rc, result, out = packed_run(tmp_path, "step_down", "--pattern", "cpg")
    assert rc == 0 and result["pass"], out
    mt = result["metrics"]
    assert mt["roll_abs_max"] <= BOUND_DEG and mt["pitch_abs_max"] <= BOUND_DEG


def test_cruse_walks_on_four_legs_with_both_middle_legs_lost(tmp_path):
    _rc, result, out = packed_run(tmp_path, "forward", "--pattern", "cruse", "--disable-leg", "2,3")
    mt = result["metrics"]
    assert mt["distance"] >= 1.0, out
    assert mt["roll_abs_max"] <= BOUND_DEG and mt["pitch_abs_max"] <= BOUND_DEG
    assert abs(mt["heading_change"]) <= 20 and mt["body_contact_ticks"] == 0
    assert mt["duty_factor_2"] == 0.0 and mt["duty_factor_3"] == 0.0  # both held up the whole run
