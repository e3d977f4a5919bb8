"""Coordination that emerges from the legs (real processes, lockstep): Cruse at slow and fast
speed, from a random start, on five legs, with the legs split over six processes; and no
controller that reads the simulator's ground truth."""

from __future__ import annotations

import ast
import json
from pathlib import Path

import pytest
from test_walking_e2e import packed_run, phasmid_run

from phasmid.evaluation.reader import Recording

pytestmark = pytest.mark.e2e
ROOT = Path(__file__).resolve().parent.parent
UPRIGHT_DEG = 20.0  # |roll| and |pitch| at most this: the robot stays up


@pytest.fixture(scope="module")
def speed_runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("speeds")
    slow = packed_run(tmp / "slow", "forward", "--pattern", "cruse", "--speed", "0.3")
    return {0.3: slow, 1.0: packed_run(tmp / "fast", "forward", "--pattern", "cruse")}  # 1.0: the default


def test_cruse_walks_forward_within_the_criteria(speed_runs):
    rc, result, out = speed_runs[1.0]
    assert rc == 0 and result["pass"], out


def test_cruse_stands_on_more_legs_when_slow_and_walks_further_when_fast(speed_runs):
    slow, fast = speed_runs[0.3][1]["metrics"], speed_runs[1.0][1]["metrics"]
    assert slow["legs_in_stance_mean"] >= 4.0 and slow["duty_factor_mean"] >= 0.65, speed_runs[0.3][2]
    assert fast["legs_in_stance_mean"] <= 3.8 and fast["duty_factor_mean"] <= 0.6, speed_runs[1.0][2]
    assert fast["distance"] >= 2 * slow["distance"]
    for mt in (slow, fast):
        assert mt["roll_abs_max"] < UPRIGHT_DEG and mt["pitch_abs_max"] < UPRIGHT_DEG and mt["body_contact_ticks"] == 0


def test_cruse_settles_from_a_random_start(tmp_path):
    _rc, result, out = packed_run(tmp_path, "forward", "--pattern", "cruse", "--random-start", "--seed", "3")
    mt = result["metrics"]
    assert mt["distance"] >= 1.5, out
    assert mt["roll_abs_max"] < UPRIGHT_DEG and mt["pitch_abs_max"] < UPRIGHT_DEG and mt["body_contact_ticks"] == 0


@pytest.mark.parametrize("leg", range(6))
def test_cruse_walks_straight_on_five_legs(tmp_path, leg):
    _rc, result, out = packed_run(tmp_path, "forward", "--pattern", "cruse", "--disable-leg", str(leg))
    mt = result["metrics"]
    assert mt["distance"] >= 1.2, out
    assert mt["lateral_ratio"] <= 0.2 and abs(mt["heading_change"]) <= 20, out
    assert mt["roll_abs_max"] < UPRIGHT_DEG and mt["pitch_abs_max"] < UPRIGHT_DEG
    assert mt[f"duty_factor_{leg}"] == 0.0  # held up the whole run


def _joints(path: str) -> list[bytes]:
    """The sim/joints payloads of a recording in tick order, as recorded (bytes)."""
    got: list[tuple[int, bytes]] = []
    with Recording(path) as rec:
        rec.scan([("sim/joints", lambda _s, _m, r: got.append((json.loads(r.data)["tick"], bytes(r.data))), True)])
    return [data for _tick, data in sorted(got)]


@pytest.mark.parametrize("lost", [(), ("--disable-leg", "5")], ids=["six-legs", "hind-leg-lost"])
def test_split_legs_give_the_same_joints_as_one_process(tmp_path, lost):
    # with a leg lost, the legs beside it also learn of it from its message (their stroke centre)
    args = ("forward", "--pattern", "cruse", "--duration", "6", *lost)
    _rc, one, out1 = phasmid_run(tmp_path / "one", *args)
    _rc, split, out6 = phasmid_run(tmp_path / "six", *args, "--split-legs")
    logs = {p.stem for p in (tmp_path / "six" / "forward" / "logs").glob("*.log")}
    assert {f"legs-{layer}-{i}" for layer in ("local", "motor") for i in range(6)} <= logs, out6
    a, b = _joints(one["recording"]), _joints(split["recording"])
    assert len(a) == len(b) > 500, (out1, out6)
    assert a == b  # the gait emerged from the same messages, between processes


CONTROLLERS = ("services/legs", "services/patterns", "services/control", "services/braitenberg")


def test_no_controller_reads_the_ground_truth_pose():
    for folder in CONTROLLERS:
        for path in (ROOT / folder).rglob("*.py"):
            names = {n.attr for n in ast.walk(ast.parse(path.read_text())) if isinstance(n, ast.Attribute)}
            assert "sim_pose" not in names, f"{path} reads sim/pose"
            assert "sim/pose" not in path.read_text(), f"{path} reads sim/pose"
