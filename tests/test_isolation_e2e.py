"""Headless runs have a bus of their own: a command on the shared bus cannot steer them, two runs
of the same robot go side by side without hearing each other, and ``--router`` joins on purpose.

The "shared bus" here is the test's own router (the ``procs`` fixture, a free port) named in
``bus.connect``, where the default 127.0.0.1:7447 would be: a run that honoured ``bus.connect``
would meet the ``phasmid cmd forward`` sending there."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import msgspec
import pytest
from bus_client import BusClient

from phasmid.evaluation.reader import Recording

pytestmark = pytest.mark.e2e

DURATION = 3.0  # s simulated: each run costs ~18 s here, mostly start-up

EXPERIMENT = """name = "{name}"
description = "walk forward briefly (isolation test)"
duration = {duration}
world = "flat"

[[schedule]]
at = 0.5
command = {{ direction = "forward" }}

[criteria]
distance = {{ min = 0.05 }}
body_contact_ticks = {{ max = 0 }}
"""


def _run(tmp_path, name: str, *extra: str) -> subprocess.Popen:
    exp = tmp_path / f"{name}.toml"
    exp.write_text(EXPERIMENT.format(name=name, duration=DURATION))
    cmd = [sys.executable, "-m", "phasmid.cli.main", "run", str(exp), "--run-dir", str(tmp_path / name),
           "--set", "sim.camera.enabled=false", *extra]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _experiments_in(rec: Recording) -> set[str]:
    """The experiment names whose start events the recording holds."""
    return {e.detail.get("experiment", "") for _s, e, _t in rec.messages("experiment/events") if e.event == "start"}


def test_runs_do_not_join_the_shared_bus_nor_each_other_unless_told(procs, tmp_path):
    shared = json.dumps([procs.endpoint])
    outside = BusClient(procs.config())
    sender = subprocess.Popen([sys.executable, "-m", "phasmid.cli.main", "cmd", "forward", "--router", procs.endpoint],
                              stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    try:
        assert outside.wait_for(lambda: outside.count("control/cmd/cli") > 0, timeout=30), "the sender sends nothing"
        t0 = time.monotonic()
        # a and b as `phasmid run` is used (the shared bus configured, isolated anyway); c joins it with --router
        runs = {n: _run(tmp_path, n, "--set", f"bus.connect={shared}") for n in ("iso_a", "iso_b")}
        runs["joined"] = _run(tmp_path, "joined", "--router", procs.endpoint)
        outputs = {n: p.communicate(timeout=240)[0] for n, p in runs.items()}
        wall = time.monotonic() - t0
        sent = outside.count("control/cmd/cli")
    finally:
        sender.send_signal(signal.SIGINT)
        sender.wait(timeout=10)
        outside.close()
    print(f"three concurrent {DURATION:g} s runs: {wall:.1f} s wall; {sent} commands sent on the shared bus meanwhile")

    for n, p in runs.items():
        assert p.returncode == 0, f"{n}:\n{outputs[n]}"
        assert "verdict: PASS" in outputs[n]
    for n in ("iso_a", "iso_b"):
        assert "bus: own router on tcp/127.0.0.1:" in outputs[n] and procs.endpoint not in outputs[n]
        with Recording(tmp_path / n) as rec:
            assert not rec.has("control/cmd/cli"), f"{n} heard the shared bus"
            # the same robot name and the same ticks (a second sim's clock would be dropped as re-sends):
            # the experiment's start event (not a per-tick topic, never dropped) tells whose run it is
            assert _experiments_in(rec) == {n}, f"{n} heard another run"
            assert rec.channels["sim/clock"].count == round(DURATION / 0.01) + 1
            assert {c.topic.split("/")[1] for c in rec.channels.values()} == {"lauron"}  # the same robot name
    # the control: joined on purpose, the run hears the shared bus's command (and no isolated run)
    with Recording(tmp_path / "joined") as rec:
        assert rec.has("control/cmd/cli")
        assert _experiments_in(rec) == {"joined"}


def test_two_robots_on_one_router_walk_at_once_and_record_only_their_own_topics(tmp_path):
    from conftest import free_port, phasmid_up
    from mcap.reader import make_reader

    from phasmid.shared.recording.segments import segments_of
    from phasmid.shared.schema import messages as m

    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    up_a, _ = phasmid_up(tmp_path / "a", port, "--robot", "a")  # starts the router
    up_b, banner_b = phasmid_up(tmp_path / "b", port, "--robot", "b", "--no-router")
    assert "this launcher serves its own" in banner_b  # robot b's run is its own, not robot a's
    cmds = [subprocess.Popen([sys.executable, "-m", "phasmid.cli.main", "cmd", direction, "--router", ep, "--robot", robot],
                             stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
            for robot, direction in (("a", "forward"), ("b", "backward"))]
    # until each robot has walked its way (a loaded machine takes its time to carry the commands)
    from phasmid.shared.settings.config import build_config

    buses = {r: BusClient(build_config(overrides=[f'bus.connect=["{ep}"]', f"bus.robot={r}"])) for r in ("a", "b")}
    try:
        def walked(robot: str, sign: float) -> bool:
            bus = buses[robot]
            if bus.count("sim/pose") < 2:
                return False
            first = msgspec.json.decode(bus.samples["sim/pose"][0], type=m.BodyPose).pose.position.x
            return sign * (bus.last("sim/pose", m.BodyPose).pose.position.x - first) > 0.1

        assert buses["a"].wait_for(lambda: walked("a", 1.0), timeout=120)
        assert buses["b"].wait_for(lambda: walked("b", -1.0), timeout=120)
    finally:
        for bus in buses.values():
            bus.close()
    for p in (*cmds, up_a, up_b):
        p.send_signal(signal.SIGINT)
    for p in (*cmds, up_b, up_a):
        p.wait(timeout=60)
    moved = {}
    for robot in ("a", "b"):
        segments = segments_of(tmp_path / robot / "run" / "run.mcap")
        topics = set()
        for seg in segments:
            with open(seg, "rb") as f:
                topics |= {ch.topic for ch in make_reader(f).get_summary().channels.values()}
        assert topics and all(t.startswith(f"phasmid/{robot}/") for t in topics), topics
        with Recording(segments) as rec:
            xs = [p.pose.position.x for _s, p, _t in rec.messages("sim/pose") if isinstance(p, m.BodyPose)]
            moved[robot] = xs[-1] - xs[0]
    assert moved["a"] > 0.05 and moved["b"] < -0.05, moved  # each walked its own way at the same time
