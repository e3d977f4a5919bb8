"""Fixtures: a private zenoh router per test and helpers that start real phasmid processes."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from phasmid.cli.orchestration.cpu_latency import CpuLatencyHold
from phasmid.cli.orchestration.launcher import _die_with_parent, free_port, wait_listening
from phasmid.shared.runtime.bus import alive_names, open_session
from phasmid.shared.schema.keys import Keys
from phasmid.shared.settings.config import Config, build_config


class Processes:
    """Real OS processes of one test, all on the test's own router; killed at teardown."""

    def __init__(self, tmp: Path) -> None:
        self.tmp = tmp
        self.port = free_port()
        self.endpoint = f"tcp/127.0.0.1:{self.port}"
        self.base = [f"bus.connect={json.dumps([self.endpoint])}"]
        self.procs: dict[str, subprocess.Popen] = {}
        self.logs: dict[str, Path] = {}

    def config(self, *overrides: str) -> Config:
        return build_config(overrides=[*self.base, *overrides])

    def start(self, name: str, module: str, *args: str, overrides: tuple[str, ...] = (),
              env: dict[str, str] | None = None) -> subprocess.Popen:
        log = self.tmp / f"{name}.log"
        cmd = [sys.executable, "-u", "-m", module, "--name", name, *args]
        for o in [*self.base, *overrides]:
            cmd += ["--set", o]
        f = open(log, "ab")  # noqa: SIM115 - the child owns it
        p = subprocess.Popen(cmd, stdout=f, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                             preexec_fn=_die_with_parent, env={**os.environ, **(env or {})})
        self.procs[name] = p
        self.logs[name] = log
        return p

    def router(self) -> None:
        self.start("router", "phasmid.cli.orchestration.router")
        assert wait_listening(self.endpoint, 10), self.log("router")

    def log(self, name: str) -> str:
        return self.logs[name].read_text(errors="replace") if name in self.logs else ""

    def wait_alive(self, *names: str, timeout: float = 30.0) -> None:
        cfg = self.config()
        deadline = time.monotonic() + timeout
        with open_session(cfg.bus) as s:
            while time.monotonic() < deadline:
                up = alive_names(s, Keys(cfg.bus.robot), timeout=0.3)
                if set(names) <= up:
                    return
                for n in names:
                    p = self.procs.get(n)
                    if p is not None and p.poll() is not None:
                        pytest.fail(f"{n} exited with {p.returncode}:\n{self.log(n)}")
                time.sleep(0.1)
        pytest.fail(f"not alive after {timeout} s: {set(names)}; logs:\n" + "\n".join(self.log(n)[-2000:] for n in names))

    def wait_exit(self, name: str, timeout: float = 60.0) -> int:
        try:
            return self.procs[name].wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            pytest.fail(f"{name} still running after {timeout} s:\n{self.log(name)[-3000:]}")

    def stop(self, name: str, sig: int = signal.SIGTERM, timeout: float = 15.0) -> int:
        p = self.procs[name]
        if p.poll() is None:
            p.send_signal(sig)
        return self.wait_exit(name, timeout)

    def kill_all(self) -> None:
        for p in self.procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + 5
        for p in self.procs.values():
            with contextlib.suppress(subprocess.TimeoutExpired):
                p.wait(timeout=max(0.1, deadline - time.monotonic()))
            if p.poll() is None:
                p.kill()
                p.wait()


@pytest.fixture(scope="session", autouse=True)
def cpu_latency_hold() -> Iterator[None]:
    """The wake-up latency request `phasmid up` holds, for processes the tests start themselves:
    the loops then run at the speed users see (no verdict depends on it)."""
    with CpuLatencyHold(build_config().run.cpu_latency_us):
        yield


EXPERIMENT_RUNS = ("forward", "circle", "zigzag", "obstacle", "braitenberg")


@pytest.fixture(scope="session")
def experiment_runs(tmp_path_factory) -> dict[str, dict]:
    """Short runs of the five experiments (12 s each; the Braitenberg one with its camera): their
    metrics.json by name, shared by the evaluation, rendering and export tests."""
    from test_walking_e2e import phasmid_run

    base = tmp_path_factory.mktemp("runs")
    out = {}
    for name in EXPERIMENT_RUNS:
        extra = ["--duration", "12"] + (["--set", "sim.camera.enabled=true"] if name == "braitenberg" else [])
        _rc, result, log = phasmid_run(base, name, *extra)
        assert result, log
        out[name] = result
    return out


@pytest.fixture
def procs(tmp_path: Path) -> Iterator[Processes]:
    ps = Processes(tmp_path)
    ps.router()
    try:
        yield ps
    finally:
        ps.kill_all()


def phasmid_up(tmp_path: Path, port: int, *extra: str) -> tuple[subprocess.Popen, str]:
    """``phasmid up`` on its own router port (camera off), once it says it is ready: the process
    and what it printed until then. Fails the test with that output if it never gets ready."""
    cmd = [sys.executable, "-m", "phasmid.cli.main", "up", "--run-dir", str(tmp_path / "run"),
           "--router", f"tcp/127.0.0.1:{port}", "--set", "sim.camera.enabled=false", *extra]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    seen = []
    while True:
        line = p.stdout.readline()  # the launcher gives up by itself after its --timeout
        seen.append(line)
        if "Ctrl-C stops" in line:
            return p, "".join(seen)
        if not line:
            p.kill()
            pytest.fail("phasmid up did not get ready:\n" + "".join(seen))


def stop_up(up: subprocess.Popen, bus=None) -> str:
    """Close the test's bus client, stop ``phasmid up`` with Ctrl-C, and return the rest of its output."""
    if bus is not None:
        bus.close()
    up.send_signal(signal.SIGINT)
    out, _ = up.communicate(timeout=60)
    return out or ""


def assert_nothing_left(port: int) -> None:
    """No process mentioning the test's router port is left (after a moment to exit)."""
    time.sleep(0.5)
    assert processes_mentioning(f"127.0.0.1:{port}") == []


def pid_of(name: str, marker: str) -> int:
    """PID of the live process started with ``--name NAME`` whose command line contains ``marker``."""
    for pid in processes_mentioning(marker):
        cmd = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
        if f"--name {name}" in cmd:
            return pid
    raise AssertionError(f"no {name} process")


def processes_mentioning(text: str) -> list[int]:
    """PIDs of live processes whose command line contains ``text`` (orphan checks)."""
    pids = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit() or int(d.name) == os.getpid():
            continue
        try:
            cmdline = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            state = (d / "stat").read_text().split()[2]
        except OSError:
            continue
        if text in cmdline and state != "Z":
            pids.append(int(d.name))
    return pids


def command_forward(endpoint: str, hold: float) -> None:
    """``phasmid cmd forward --hold HOLD`` on the router at ``endpoint`` (fails the test if it fails)."""
    subprocess.run([sys.executable, "-m", "phasmid.cli.main", "cmd", "forward", "--hold", f"{hold:g}", "--router",
                    endpoint], check=True, timeout=30, capture_output=True)


def body_x(bus) -> float:
    """The body's x (m) in the newest ``sim/pose`` a test's bus client received."""
    from phasmid.shared.schema import messages as m

    return bus.last("sim/pose", m.BodyPose).pose.position.x


@pytest.fixture
def user_dataflow(tmp_path: Path) -> Iterator:
    """Write a user's folder outside the package (``dataflow.toml`` and modules) and make its
    dataflow this process's; phasmid's own again afterwards."""
    import sys as _sys

    from phasmid.shared.schema import dataflow

    folder = tmp_path / "mine"
    written: list[str] = []

    def make(text: str, **modules: str) -> dataflow.Dataflow:
        folder.mkdir(exist_ok=True)
        (folder / "dataflow.toml").write_text(text)
        for name, source in modules.items():
            (folder / f"{name}.py").write_text(source)
            written.append(name)
            _sys.modules.pop(name, None)
        return dataflow.use(dataflow.Dataflow(dataflow.load(folder / "dataflow.toml")))

    make.folder = folder  # type: ignore[attr-defined]
    try:
        yield make
    finally:
        dataflow.use(dataflow.shipped_dataflow())
        for name in written:
            _sys.modules.pop(name, None)
        if str(folder) in _sys.path:
            _sys.path.remove(str(folder))
