"""``phasmid up`` starts everything, reports it, and leaves no process behind however it ends."""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import sys
import time

import pytest
from conftest import free_port, phasmid_up, processes_mentioning

from phasmid.cli.orchestration.launcher import Launcher, wait_listening
from phasmid.shared.settings.config import build_config

pytestmark = pytest.mark.e2e


def _up(tmp_path, port: int, *extra: str) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "phasmid.cli.main", "up", "--services", "sim,sweep,recorder",
           "--run-dir", str(tmp_path / "run"), "--set", f"bus.connect={json.dumps([f'tcp/127.0.0.1:{port}'])}",
           "--set", "sim.camera.enabled=false", *extra]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _ready(tmp_path, port: int) -> tuple[subprocess.Popen, str]:
    return phasmid_up(tmp_path, port, "--services", "sim,sweep,recorder")


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGKILL], ids=["SIGINT", "SIGTERM", "SIGKILL"])
def test_up_leaves_no_process_behind(tmp_path, sig):
    port = free_port()
    p, banner = _ready(tmp_path, port)
    for name in ("router", "sim", "sweep", "recorder"):
        assert name in banner
    marker = f"127.0.0.1:{port}"
    assert len(processes_mentioning(marker)) >= 4
    p.send_signal(sig)
    p.wait(timeout=30)
    deadline = time.monotonic() + 10
    while processes_mentioning(marker) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert processes_mentioning(marker) == [], "orphans left behind"
    if sig != signal.SIGKILL:
        rest = p.stdout.read()
        assert "messages in" in rest  # the recorder's stop report
        assert (tmp_path / "run" / "run.mcap").stat().st_size > 0


def test_up_names_the_service_that_did_not_come_up(tmp_path):
    port = free_port()
    p = _up(tmp_path, port, "--set", "sim.world=/nonexistent/world.toml", "--timeout", "30")
    out, _ = p.communicate(timeout=90)
    assert p.returncode == 1
    assert "sim exited with" in out and "world" in out
    assert processes_mentioning(f"127.0.0.1:{port}") == []


def test_up_refuses_a_port_another_program_listens_on(tmp_path):
    # before: any listener on the port counted as the router, and the services waited on it for ever
    with socket.socket() as other:
        other.bind(("127.0.0.1", 0))
        other.listen()
        port = other.getsockname()[1]
        p = _up(tmp_path, port, "--timeout", "30")
        out, _ = p.communicate(timeout=90)
    assert p.returncode == 1, out
    assert f"router did not start listening on tcp/127.0.0.1:{port}" in out and "Address already in use" in out
    assert processes_mentioning(f"127.0.0.1:{port}") == []


def test_a_run_s_own_router_takes_another_port_when_its_pick_was_taken(tmp_path):
    with socket.socket() as other:
        other.bind(("127.0.0.1", 0))
        other.listen()
        taken = f"tcp/127.0.0.1:{other.getsockname()[1]}"
        cfg = build_config(overrides=[f'bus.connect=["{taken}"]', "run.cpu_latency_us=-1"])
        said: list[str] = []
        launcher = Launcher(cfg, tmp_path / "run", out=said.append)
        try:
            assert launcher.start_router(other_port_if_taken=True), said
            assert launcher.cfg.bus.connect != [taken]
            assert wait_listening(launcher.cfg.bus.connect[0], 5)
            assert any("was taken" in s for s in said)
        finally:
            launcher.shutdown()


def test_status_lists_the_live_processes(tmp_path):
    port = free_port()
    p, _banner = _ready(tmp_path, port)
    try:
        r = subprocess.run([sys.executable, "-m", "phasmid.cli.main", "status", "--router", f"tcp/127.0.0.1:{port}"],
                           capture_output=True, text=True, timeout=30)
        assert r.returncode == 0, r.stdout + r.stderr
        for name in ("sim", "sweep", "recorder"):
            assert name in r.stdout
        e = subprocess.run([sys.executable, "-m", "phasmid.cli.main", "echo", "sim/clock", "--count", "3",
                            "--router", f"tcp/127.0.0.1:{port}"], capture_output=True, text=True, timeout=30)
        lines = [json.loads(x) for x in e.stdout.splitlines()]
        assert len(lines) == 3 and lines[0]["key"] == "phasmid/lauron/sim/clock" and "tick" in lines[0]["value"]
    finally:
        p.send_signal(signal.SIGINT)
        p.wait(timeout=30)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP], ids=["SIGTERM", "SIGHUP"])
def test_run_stopped_by_a_signal_closes_the_recording_and_judges_what_ran(tmp_path, sig):
    """`phasmid run` sent SIGTERM or SIGHUP half-way stops as on Ctrl-C: the recording has its
    footer, metrics.json has the verdict of the ticks that ran, the exit code is 128 + signal."""
    from mcap.reader import make_reader

    run_dir = tmp_path / "run"
    log = tmp_path / "run.log"
    with open(log, "w") as out:
        p = subprocess.Popen([sys.executable, "-m", "phasmid.cli.main", "run", "forward", "--duration", "30",
                              "--deployment", "packed", "--run-dir", str(run_dir), "--set", "sim.camera.enabled=false"],
                             stdout=out, stderr=subprocess.STDOUT, text=True)
        try:
            deadline = time.monotonic() + 180
            while "processes up" not in log.read_text() and time.monotonic() < deadline and p.poll() is None:
                time.sleep(0.2)
            assert "processes up" in log.read_text(), log.read_text()
            # some ticks, far from the 3000 asked for: lockstep ran up to 4.3x realtime here, so
            # 1.5 s are at most ~7 s simulated, well short of the 2 m the criteria ask
            time.sleep(1.5)
            p.send_signal(sig)
            rc = p.wait(timeout=120)
        finally:
            if p.poll() is None:
                p.kill()
    text = log.read_text()
    assert rc == 128 + sig, text
    assert f"stopped by {sig.name}" in text
    result = json.loads((run_dir / "metrics.json").read_text())
    assert result["stopped_by"] == sig.name
    assert 0 < result["ticks"] < 3000
    assert result["pass"] is False  # a few s of walking do not meet a 30 s forward walk's criteria
    with open(result["recording"], "rb") as f:
        summary = make_reader(f).get_summary()  # read from the footer: the recorder closed the file
    assert summary is not None and summary.statistics.message_count > 0
    assert processes_mentioning(str(run_dir)) == []


def test_a_launcher_s_child_asks_again_for_a_configuration_its_first_ask_did_not_get(procs):
    """A first ask can find the owner's queryable and still get no answer (a loaded host): a
    process told that a configuration is served asks until one comes; one started by hand does not."""
    import msgspec

    from phasmid.shared.runtime.bus import open_session
    from phasmid.shared.schema.keys import Keys
    from phasmid.shared.settings.run_config import fetch_with, served

    cfg = procs.config()
    body = msgspec.json.encode(served(cfg))
    key = Keys(cfg.bus.robot).run_config
    asks = []

    def answer_from_the_second_ask(q) -> None:
        asks.append(time.monotonic())
        if len(asks) > 1:
            q.reply(key, body)

    with open_session(cfg.bus) as owner, open_session(cfg.bus) as child:
        owner.declare_queryable(key, answer_from_the_second_ask)
        assert fetch_with(child, cfg.bus.robot, within=3.0) is None  # asked once, unanswered
        asks.clear()
        found = fetch_with(child, cfg.bus.robot, within=30.0, persist=True)
        assert found is not None and found.config == cfg
        assert len(asks) == 2
