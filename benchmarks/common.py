"""Helpers shared by the benchmarks: a private router and child processes."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

from phasmid.cli.orchestration.cpu_latency import CpuLatencyHold
from phasmid.cli.orchestration.launcher import _die_with_parent, free_port, wait_listening
from phasmid.shared.settings.config import Config, build_config


class Bench:
    """A router on a free port and the processes of one benchmark."""

    def __init__(self, tmp: Path, *overrides: str) -> None:
        # held like `phasmid up` holds it, so these figures are what a launched run gets
        self.cpu_latency = CpuLatencyHold(build_config(overrides=list(overrides)).run.cpu_latency_us)
        self.tmp = tmp
        tmp.mkdir(parents=True, exist_ok=True)
        self.port = free_port()
        self.overrides = [f"bus.connect={json.dumps([f'tcp/127.0.0.1:{self.port}'])}", *overrides]
        self.procs: list[subprocess.Popen] = []
        self.start("router", "phasmid.cli.orchestration.router")
        if not wait_listening(f"tcp/127.0.0.1:{self.port}", 10):
            raise RuntimeError("router did not start")

    def config(self) -> Config:
        return build_config(overrides=self.overrides)

    def start(self, name: str, module: str, *args: str) -> subprocess.Popen:
        cmd = [sys.executable, "-u", "-m", module, "--name", name, *args]
        for o in self.overrides:
            cmd += ["--set", o]
        log = open(self.tmp / f"{name}.log", "ab")  # noqa: SIM115
        p = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, preexec_fn=_die_with_parent)
        self.procs.append(p)
        return p

    def close(self) -> None:
        for p in reversed(self.procs):
            if p.poll() is None:
                p.terminate()
        for p in self.procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
        self.cpu_latency.release()


def wait_exit(p: subprocess.Popen, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while p.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
