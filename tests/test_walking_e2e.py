"""The robot walks: spiking primitives, leg behaviours, CPG tripod, control interface, through
real processes in lockstep (``phasmid run``) and interactively (``phasmid up`` + ``phasmid cmd``)."""

from __future__ import annotations

import itertools
import json
import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import command_forward, free_port, phasmid_up

from phasmid.evaluation.metrics import load_series
from phasmid.evaluation.reader import Recording
from phasmid.services.legs.motor.network import base_trajectories, lift_value
from phasmid.shared.settings.config import GaitConfig
from phasmid.shared.world import robot as R

pytestmark = pytest.mark.e2e
GAIT = GaitConfig()


def phasmid_run(tmp_path, name: str, *extra: str) -> tuple[int, dict, str]:
    """``phasmid run`` (camera off) on a bus of its own: (exit code, metrics.json, output)."""
    run_dir = tmp_path / Path(name).stem
    r = subprocess.run([sys.executable, "-m", "phasmid.cli.main", "run", name, "--run-dir", str(run_dir),
                        "--set", "sim.camera.enabled=false", *extra],
                       capture_output=True, text=True, timeout=600)
    result = json.loads((run_dir / "metrics.json").read_text()) if (run_dir / "metrics.json").exists() else {}
    return r.returncode, result, r.stdout + r.stderr


def packed_run(tmp_path, name: str, *extra: str) -> tuple[int, dict, str]:
    """``phasmid run`` in the packed deployment: the behaviour tests' runs record the same payloads as
    one process per layer (tests/test_deployments_e2e.py) and finish sooner."""
    return phasmid_run(tmp_path, name, "--deployment", "packed", *extra)


@pytest.fixture(scope="module")
def forward_run(tmp_path_factory):
    rc, result, out = phasmid_run(tmp_path_factory.mktemp("fwd"), "forward")
    assert result, out
    return rc, result, out


def test_forward_walks_fast_straight_level_and_upright(forward_run):
    rc, result, out = forward_run
    assert rc == 0, out
    mt = result["metrics"]
    assert mt["speed_last20"] >= 0.08
    assert mt["lateral_ratio"] < 0.10
    assert mt["roll_abs_max"] <= 10 and mt["pitch_abs_max"] <= 10
    assert mt["height_dev_max"] <= 0.04 and mt["body_contact_ticks"] == 0


def test_forward_is_a_tripod_gait_with_the_groups_in_antiphase(forward_run):
    _rc, result, _out = forward_run
    mt = result["metrics"]
    assert mt["tripod_sync"] > 0.85
    for i in R.TRIPOD_A[1:]:  # legs 3 and 4 step with leg 0
        assert min(mt[f"phase_{i}"], 1 - mt[f"phase_{i}"]) < 0.08
    for i in R.TRIPOD_B:  # legs 1, 2, 5 half a cycle later
        assert abs(mt[f"phase_{i}"] - 0.5) < 0.08
    for i in range(6):
        assert 0.35 < mt[f"duty_factor_{i}"] < 0.65


def test_joint_commands_come_from_spikes_that_follow_the_primitive_input(forward_run):
    _rc, result, _out = forward_run
    with Recording(result["recording"]) as rec:
        phase_u: dict[int, tuple[str, float, float]] = {}
        for _s, b, _ in rec.messages("legs/0/behaviour"):
            phase_u[b.tick] = (b.phase, b.u, b.elevate, b.height)
        lift_rate, b_lift, stance_g = [], [], []
        rates_all = []
        for _s, sp, _ in rec.messages("legs/0/spikes"):
            rates = {p.name: p.rate for p in sp.populations}
            rates_all.append(sum(rates.values()))
            prev = phase_u.get(sp.tick - 1)  # the motor layer runs on the behaviour of the previous tick
            if prev is None:
                continue
            phase, u, elevate, height = prev
            if phase == "swing":
                # what g_lift represents: the lift trajectory plus its lift input (the posture's height, the
                # reflex's extra lift or the search's reach); its encoders point both ways, so the
                # population's mean rate follows the represented value's magnitude
                lift_input = height + (GAIT.elevator_lift * elevate if elevate > 0 else GAIT.search_depth * elevate)
                lift_rate.append(rates["swing.lift"])
                b_lift.append(abs(lift_value("swing", base_trajectories(u), GAIT) + lift_input))
            else:
                stance_g.append(rates["swing.lift"] + rates["swing.plus"] + rates["swing.minus"])
    assert min(rates_all) > 0  # the network is always spiking
    # the swing lift population follows b(2u) and its input: its mean rate rises with each quartile of
    # the represented magnitude (its correlation is lower than with the lift alone, 0.45 against 0.6,
    # since the search's negative values and the hand-over's inhibited ticks share the low quartile)
    rate, value = np.asarray(lift_rate), np.asarray(b_lift)
    edges = np.quantile(value, [0.0, 0.25, 0.5, 0.75, 1.0])
    means = [rate[(value >= lo) & (value <= hi)].mean() for lo, hi in itertools.pairwise(edges)]
    assert all(b > a for a, b in itertools.pairwise(means)), means
    assert np.corrcoef(rate, value)[0, 1] > 0.4
    assert np.median(stance_g) < 1.0  # in stance the swing primitive's g populations are inhibited


def test_maneuvers_forward_stop_backward_turns_in_lockstep(tmp_path):
    rc, result, out = phasmid_run(tmp_path, "maneuvers")
    assert rc == 0, out
    with Recording(result["recording"]) as rec:
        s = load_series(rec)
        last = {}
        for _s, c, _ in rec.messages(*[f"legs/{i}/command" for i in range(6)]):
            last[c.leg] = c

    def seg(a: float, b: float) -> tuple[float, float, float]:
        i, j = np.searchsorted(s.t, a), min(np.searchsorted(s.t, b), len(s.t) - 1)
        d = s.xyz[j, :2] - s.xyz[i, :2]
        return float(d[0]), float(d[1]), math.degrees(s.rpy[j, 2] - s.rpy[i, 2])

    fwd, stop, back, left, right = seg(0.5, 8.5), seg(9.5, 10.5), seg(10.5, 18.5), seg(18.5, 25.5), seg(25.5, 32.5)
    assert fwd[0] > 0.6
    assert abs(stop[0]) < 0.02  # stopped: standing still
    assert back[0] < -0.4
    assert left[2] > 45 and abs(left[0]) < 0.3  # on the spot
    assert right[2] < -45 and abs(right[0]) < 0.3
    for i in range(6):  # stopped again at the end: the standing pose, not walking
        assert not last[i].walking
        assert np.abs(np.array(last[i].q) - R.STANDING_POSE).max() < 0.01


def test_phasmid_cmd_steers_a_running_robot(tmp_path):
    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    up, _banner = phasmid_up(tmp_path, port)
    try:

        def pose_x() -> float:
            e = subprocess.run([sys.executable, "-m", "phasmid.cli.main", "echo", "sim/pose", "--count", "1", "--router", ep],
                               capture_output=True, text=True, timeout=60)
            return json.loads(e.stdout.splitlines()[0])["value"]["pose"]["position"]["x"]

        x0 = pose_x()
        command_forward(ep, 6)
        time.sleep(6.5)
        x1 = pose_x()
        assert x1 - x0 > 0.2, f"walked {x1 - x0:.3f} m"
        time.sleep(1.5)  # the hold expired: the deadman stopped the robot
        x2 = pose_x()
        time.sleep(1.0)
        assert abs(pose_x() - x2) < 0.01
    finally:
        up.send_signal(signal.SIGINT)
        up.wait(timeout=60)
