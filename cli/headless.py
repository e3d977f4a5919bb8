"""A headless lockstep run: router + services + recorder until the sim has run its ticks."""

from __future__ import annotations

import json
import resource
import sys
import time
from pathlib import Path

import msgspec

from phasmid.shared.config import Config

from .launcher import Launcher, ServiceSpec, tail


class RunFailed(Exception):
    """A process did not come up or died during the run."""


def children_cpu() -> float:
    """CPU seconds (user + system) of every child process this process has reaped."""
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def run_headless(cfg: Config, run_dir: Path, services: list[ServiceSpec], ticks: int,
                 extra_finished: set[str] | None = None) -> tuple[Path, float]:
    """Run ``ticks`` control ticks in lockstep and return (recording path, wall seconds)."""

    cfg = msgspec.structs.replace(cfg, time=msgspec.structs.replace(cfg.time, mode="lockstep", max_ticks=ticks))
    out = run_dir / "run.mcap"
    specs = [s if s.name != "recorder" else ServiceSpec(s.name, s.module, [*s.args, "--out", str(out)], s.stop_order)
             for s in services]
    launcher = Launcher(cfg, run_dir, out=lambda s: print(s, file=sys.stderr))
    cpu0 = children_cpu()
    t0 = time.monotonic()
    try:
        if not launcher.start_router():
            raise RunFailed("the router did not start")
        if not launcher.start(specs):
            raise RunFailed("not every service came up")
        t0 = time.monotonic()
        cpu_start = launcher.cpu_seconds()
        reason = launcher.wait(lambda: False, finished={"sim", *(extra_finished or set())})
        wall = time.monotonic() - t0
        if reason != "finished":
            name = reason.split()[0]
            child = next(c for c in launcher.children if c.spec.name == name)
            raise RunFailed(f"{reason}; end of its log:\n{tail(child.log_path)}")
    finally:
        launcher.shutdown()
    cpu = children_cpu() - cpu0
    print(f"cpu: {cpu:.1f} s in all processes (start-up included), {cpu / max(ticks, 1) * 1e3:.2f} ms per tick; "
          f"wake-up latency {launcher.cpu_latency.status}", file=sys.stderr)
    # per process, from the start of the sim's first tick to the stop (start-up excluded); the sim
    # has exited by then, so its share is what it used until its last /proc reading
    per = {n: round(launcher.cpu_at_stop.get(n, cpu_start.get(n, 0.0)) - cpu_start.get(n, 0.0), 3)
           for n in cpu_start}
    (run_dir / "cpu.json").write_text(json.dumps({"ticks": ticks, "wall_s": wall, "cpu_s_by_process": per}, indent=2))
    return out, wall
