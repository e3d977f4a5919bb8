"""Faults: a service that dies, or hangs, is restarted by ``phasmid up`` and rejoins the loop; a
router that dies is restarted and every session reconnects."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import msgspec
import pytest
from bus_client import BusClient
from conftest import assert_nothing_left, body_x, command_forward, free_port, phasmid_up, pid_of, processes_mentioning, stop_up

from phasmid.cli.orchestration.launcher import wait_listening
from phasmid.shared.schema import messages as m
from phasmid.shared.settings.config import build_config

pytestmark = pytest.mark.e2e


@pytest.mark.parametrize("mode, process, deployment", [("--lockstep", "legs-motor", "layers"),
                                                       ("realtime", "legs-motor", "layers"),
                                                       ("--lockstep", "brain", "packed")])
def test_a_killed_service_is_restarted_and_the_loop_goes_on(tmp_path, mode, process, deployment):
    # packed: the brain process with all its nodes restarts, joins at the tick the sim waits at
    # and its nodes catch up (their own messages before that tick are empty, as before tick 0)
    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    up, _banner = phasmid_up(tmp_path, port, "--set", "time.stall_timeout=1.0", "--deployment", deployment,
                             *([mode] if mode.startswith("--") else []))
    bus = None
    try:
        bus = BusClient(build_config(overrides=[f'bus.connect=["{ep}"]']))
        assert bus.wait_for(lambda: bus.count("legs/0/command") > 20, timeout=30)
        os.kill(pid_of(process, f"127.0.0.1:{port}"), signal.SIGKILL)
        killed_at = bus.count("sim/clock")
        assert bus.wait_for(lambda: any(e.event == "restart" and e.value == process for e in bus.logs("launcher")),
                            timeout=30)
        # the restarted motor layer commands the legs again and the clock moves on past the fault
        before = bus.count("legs/0/command")
        assert bus.wait_for(lambda: bus.count("legs/0/command") > before + 50, timeout=60)
        assert bus.count("sim/clock") > killed_at + 50
        ticks = [msgspec.json.decode(b, type=m.SimClock).tick for b in bus.samples["sim/clock"][-20:]]
        assert ticks == sorted(ticks)
        assert up.poll() is None
    finally:
        stop_up(up, bus)
    assert_nothing_left(port)


@pytest.mark.parametrize("mode", ["realtime", "--lockstep"])
def test_a_killed_sim_resumes_the_run_at_the_others_tick_and_the_robot_walks_again(tmp_path, mode):
    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    up, _banner = phasmid_up(tmp_path, port, "--deployment", "packed", *([mode] if mode.startswith("--") else []))
    bus = BusClient(build_config(overrides=[f'bus.connect=["{ep}"]']))
    try:
        def clock() -> int:
            return bus.last("sim/clock", m.SimClock).tick


        assert bus.wait_for(lambda: bus.count("sim/clock") > 200, timeout=60)
        os.kill(pid_of("sim", ep), signal.SIGKILL)
        killed_at = clock()
        assert bus.wait_for(lambda: any(e.event == "restart" and e.value == "sim" for e in bus.logs("launcher")),
                            timeout=30)
        assert bus.wait_for(lambda: any(e.event == "resumed" for e in bus.logs("sim")), timeout=60), bus.logs("sim")
        resumed = next(e for e in bus.logs("sim") if e.event == "resumed")
        assert killed_at < resumed.tick <= killed_at + 200, (killed_at, resumed.tick)  # on from where the run was
        command_forward(ep, 8)
        assert bus.wait_for(lambda: clock() > resumed.tick + 100, timeout=30), "the clock did not go on"
        x0 = body_x(bus)
        time.sleep(4.0)
        assert body_x(bus) - x0 > 0.1, f"walked {body_x(bus) - x0:.3f} m after the sim's restart"
        assert up.poll() is None
    finally:
        stop_up(up, bus)
    assert_nothing_left(port)


def test_a_stopped_process_is_named_killed_and_restarted_and_the_robot_walks_again(tmp_path):
    # SIGSTOP: the process is alive (no exit to see) but answers nothing; the watchdog names it
    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    up, _banner = phasmid_up(tmp_path, port, "--deployment", "packed", "--set", "supervise.hang_after=3")
    bus = BusClient(build_config(overrides=[f'bus.connect=["{ep}"]']))
    try:
        assert bus.wait_for(lambda: bus.count("sim/clock") > 100, timeout=60)
        stopped = pid_of("brain", ep)
        os.kill(stopped, signal.SIGSTOP)
        t0 = time.monotonic()
        assert bus.wait_for(lambda: any(e.event == "hung" and e.value == "brain" for e in bus.logs("launcher")),
                            timeout=30), "the launcher never named the stopped brain"
        assert time.monotonic() - t0 < 3 + 10, "named too late for a 3 s hang_after"
        hung = next(e for e in bus.logs("launcher") if e.event == "hung")
        assert "no status answer" in hung.message and str(stopped) in hung.message
        assert bus.wait_for(lambda: any(e.event == "restart" and e.value == "brain" for e in bus.logs("launcher")),
                            timeout=30)
        assert pid_of("brain", ep) != stopped
        before = bus.count("legs/0/command")
        assert bus.wait_for(lambda: bus.count("legs/0/command") > before + 50, timeout=60), "the new brain never commanded"
        command_forward(ep, 10)
        time.sleep(2.0)  # the gait starts
        x0 = body_x(bus)
        time.sleep(4.0)
        assert body_x(bus) - x0 > 0.1, f"walked {body_x(bus) - x0:.3f} m after the brain's restart"
        assert up.poll() is None
    finally:
        out = stop_up(up, bus)
    assert_nothing_left(port)
    assert "brain hung: no status answer" in out and "restarting it in 0.5 s" in out


def test_a_killed_router_is_restarted_and_the_pose_reaches_an_outside_subscriber_again(tmp_path):
    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    up, _banner = phasmid_up(tmp_path, port, "--services", "sim,recorder")
    bus = None
    # zenoh's own CLI as a second outside subscriber (what a user would run)
    cli = subprocess.Popen([str(Path(sys.executable).with_name("zenoh")), "--mode", "client", "--connect", ep,
                            "subscribe", "-k", "phasmid/lauron/sim/pose", "--decoder", "text"],
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                           env={**os.environ, "PYTHONUNBUFFERED": "1"})
    cli_lines: list[str] = []
    threading.Thread(target=lambda: cli_lines.extend(iter(cli.stdout.readline, "")), daemon=True).start()
    try:
        bus = BusClient(build_config(overrides=[f'bus.connect=["{ep}"]']))
        assert bus.wait_for(lambda: bus.count("sim/pose") > 20, timeout=30)
        assert bus.wait_for(lambda: sum('"pose"' in x for x in cli_lines) > 20, timeout=30)
        router = [p for p in processes_mentioning(f"127.0.0.1:{port}")
                  if b"phasmid.cli.orchestration.router" in Path(f"/proc/{p}/cmdline").read_bytes()]
        assert len(router) == 1
        os.kill(router[0], signal.SIGKILL)
        killed = time.monotonic()
        time.sleep(0.5)
        before = bus.count("sim/pose")
        assert wait_listening(ep, 10), "the launcher did not start the router again"
        restarted = time.monotonic()
        cli_before = sum('"pose"' in x for x in cli_lines)
        assert bus.wait_for(lambda: sum('"pose"' in x for x in cli_lines) > cli_before + 5, timeout=10), \
            "zenoh's CLI got no pose within 10 s of the router's restart"
        assert time.monotonic() - restarted < 10
        # the launcher starts the router again; the sim and this outside session reconnect to it
        assert bus.wait_for(lambda: bus.count("sim/pose") > before + 20, timeout=20), \
            f"no pose after the router's restart; launcher output so far: {up.poll()}"
        assert time.monotonic() - killed < 20
        assert bus.wait_for(lambda: any(e.event == "restart" and e.value == "router" for e in bus.logs("launcher")),
                            timeout=10)
        assert up.poll() is None
    finally:
        cli.terminate()
        cli.wait(timeout=10)
        out = stop_up(up, bus)
    assert_nothing_left(port)
    assert "router exited" in out and "restarting it" in out


def test_a_run_that_stalls_fails_naming_what_was_waited_for(tmp_path):
    # control is told to pace on a command source nobody runs: the loop can never close
    run_dir = tmp_path / "stalled"
    t0 = time.monotonic()
    r = subprocess.run([sys.executable, "-m", "phasmid.cli.main", "run", "forward", "--run-dir", str(run_dir),
                        "--set", "sim.camera.enabled=false", "--set", 'control.lockstep_sources=["nobody"]',
                        "--set", "run.stall_abort=5", "--set", "time.stall_timeout=1.0"],
                       capture_output=True, text=True, timeout=300)
    out = r.stdout + r.stderr
    assert r.returncode == 1, out
    assert "the run stalled: no new tick for 5 s" in out
    assert "control: waited" in out and "control/cmd/nobody (tick 0) from nobody" in out
    assert time.monotonic() - t0 < 120, "the runner did not give up by itself"
    assert not processes_mentioning(str(run_dir)), "a process of the stalled run is left over"


WALKING_BRAIN = ["ground", "legs-local", "legs-motor", "patterns", "control"]


def test_a_braitenberg_vehicle_that_joins_a_waiting_lockstep_loop_closes_it(procs):
    """The far end of the loop: control waits for braitenberg's commands, so the sim stops a few
    ticks ahead; the sim must still hold (and re-send) every tick braitenberg needs, camera
    frames included, or the run never moves again."""
    over = ('control.lockstep_sources=["braitenberg"]', "time.stall_timeout=1.0", "sim.camera.enabled=true")
    procs.router()
    bus = BusClient(procs.config())
    try:
        for name in WALKING_BRAIN:
            procs.start(name, "phasmid.services", "--nodes", name, overrides=over)
        procs.start("sim", "phasmid.services", "--nodes", "sim", overrides=over)
        # the loop waits for the missing vehicle (control starts with its sources' first command)...
        assert bus.wait_for(lambda: any(e.event == "stall" and "control/drive (tick 0)" in e.message
                                        for e in bus.logs("patterns")), timeout=90), procs.log("sim")[-2000:]
        stuck = bus.last("sim/clock", m.SimClock).tick
        assert stuck < 10
        time.sleep(1.0)
        assert bus.last("sim/clock", m.SimClock).tick == stuck
        # ...and goes on once it has joined, from tick 0
        procs.start("braitenberg", "phasmid.services", "--nodes", "braitenberg", overrides=over)
        assert bus.wait_for(lambda: bus.last("sim/clock", m.SimClock).tick > stuck + 300, timeout=90), \
            procs.log("braitenberg")[-2000:]
        ticks = [msgspec.json.decode(b, type=m.ControlCommand).tick for b in bus.samples["control/cmd/braitenberg"]]
        assert min(t for t in ticks if t is not None) == 0
    finally:
        bus.close()
