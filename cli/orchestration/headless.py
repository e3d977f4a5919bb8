"""A headless lockstep run: router + services + recorder until the sim has run its ticks.

The run has a bus of its own: its router listens on a free 127.0.0.1 port (``run.isolated``),
so commands on the shared bus (``phasmid up``, ``phasmid cmd``) cannot reach it and two runs can
go side by side. With ``run.isolated`` false (``--router``) it joins ``bus.connect`` instead.
"""

from __future__ import annotations

import dataclasses
import json
import math
import resource
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any, TextIO

import msgspec
import zenoh

from phasmid.shared.recording.segments import base_path, segments_of
from phasmid.shared.runtime import bundle
from phasmid.shared.runtime.codec import Decoder, decode_untyped
from phasmid.shared.schema import messages as m
from phasmid.shared.schema.keys import Keys
from phasmid.shared.settings.config import Config
from phasmid.shared.settings.run_config import FETCH_OPTIONAL_WITHIN, ConfigMismatch, fetch

from .launcher import Launcher, ServiceSpec, free_port, recorder_first, tail

# s for every service to come up: a cold start builds the motor network and compiles kernels, and
# runs of a sweep start side by side (a sim took over 60 s to come up beside two other runs).
STARTUP_TIMEOUT = 180.0


@dataclasses.dataclass
class HeadlessRun:
    """What a headless run did: its recording's segments, the wall seconds from all processes
    up to the end, the ticks it ran, and the signal that stopped it early (None: it ran out)."""

    segments: list[Path]
    wall: float
    ticks: int
    stopped_by: signal.Signals | None = None

    @property
    def exit_code(self) -> int | None:
        """128 + the signal's number for a run stopped by one, as a shell reports it."""
        return None if self.stopped_by is None else 128 + int(self.stopped_by)


class StopSignals:
    """SIGINT, SIGTERM and SIGHUP stop a run in order (recording closed, metrics computed)
    instead of ending the runner on the spot; the first one received is kept."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)

    def __init__(self) -> None:
        self.received: signal.Signals | None = None
        self._previous: dict[signal.Signals, Any] = {}

    def __enter__(self) -> StopSignals:
        if threading.current_thread() is threading.main_thread():  # only the main thread may
            for sig in self.SIGNALS:
                self._previous[sig] = signal.signal(sig, self._on)
        return self

    def _on(self, signum: int, _frame: object) -> None:
        if self.received is None:
            self.received = signal.Signals(signum)
            print(f"\n{self.received.name}: stopping the run in order (the recording is closed and measured)",
                  file=sys.stderr, flush=True)

    def __exit__(self, *exc: object) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)


class RunFailed(Exception):
    """A process did not come up or died during the run."""


def children_cpu() -> float:
    """CPU seconds (user + system) of every child process this process has reaped."""
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


PROGRESS_EVERY = 5.0  # s of wall time between progress lines (not a terminal)
PROGRESS_EVERY_TTY = 0.5  # s between updates of the one progress line on a terminal


class Progress:
    """How far the run has got: simulated time, real-time factor, distance walked from the start
    pose (``sim/clock`` and ``sim/pose``; the runner, like the recorder, may read the ground truth).
    On a terminal one line is rewritten in place; otherwise a plain line every ``PROGRESS_EVERY`` s.

    Only the newest message of each is kept (zenoh ring channels, read when asked): a Python
    callback per tick cost the runner ~0.3 ms of the loop's CPU per tick for two lines a second."""

    def __init__(self, session: zenoh.Session, cfg: Config, ticks: int, stream: TextIO | None = None) -> None:
        self.ticks, self.dt = ticks, cfg.tick_dt
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self.tick = 0
        self.start = (cfg.sim.start_position[0], cfg.sim.start_position[1])
        self.distance = 0.0
        self.t0 = self.last = self.advanced = time.monotonic()
        keys = Keys(cfg.bus.robot)
        self._clock = session.declare_subscriber(keys.key("sim/clock"), zenoh.handlers.RingChannel(1))
        self._pose = session.declare_subscriber(keys.key("sim/pose"), zenoh.handlers.RingChannel(1))
        # both also come inside the sim's bundles (shared/runtime/bundle.py)
        self._bundles = [session.declare_subscriber(c, zenoh.handlers.RingChannel(1))
                         for c in bundle.carriers(keys, keys.key("sim/clock"))]
        self._unpacker = bundle.Unpacker(keys, cfg.bus.max_payload)
        self._clock_key, self._pose_key = keys.key("sim/clock"), keys.key("sim/pose")
        self._clock_decoder = Decoder(m.SimClock, cfg.bus.max_payload)
        self._pose_decoder = Decoder(m.BodyPose, cfg.bus.max_payload)

    def poll(self) -> None:
        """Take in the newest clock and pose."""
        clock = self._clock.try_recv()
        pose = self._pose.try_recv()
        clock_data = clock.payload.to_bytes() if clock is not None else None
        pose_data = pose.payload.to_bytes() if pose is not None else None
        for sub in self._bundles:
            if (sample := sub.try_recv()) is not None:
                items = dict(self._unpacker.expand(str(sample.key_expr), sample.payload.to_bytes(),
                                                   lambda *_bad: None))  # a progress line: nothing to report
                clock_data = items.get(self._clock_key, clock_data)
                pose_data = items.get(self._pose_key, pose_data)
        clock_msg = self._clock_decoder.decode(clock_data)[0] if clock_data is not None else None
        if clock_msg is not None and clock_msg.tick > self.tick:
            self.tick, self.advanced = clock_msg.tick, time.monotonic()
        pose_msg = self._pose_decoder.decode(pose_data)[0] if pose_data is not None else None
        if pose_msg is not None:
            p = pose_msg.pose.position
            self.distance = math.hypot(p.x - self.start[0], p.y - self.start[1])

    def line(self, now: float) -> str:
        """The progress text now."""
        done = self.tick * self.dt
        return (f"  {done:.1f} of {self.ticks * self.dt:.1f} s simulated ({done / max(now - self.t0, 1e-9):.2f}x real "
                f"time), {self.distance:.2f} m from the start")

    def show(self) -> bool:
        """Print or update the line when it is time; never asks to stop (``Launcher.wait``'s stop callable)."""
        self.poll()
        now = time.monotonic()
        if now - self.last >= (PROGRESS_EVERY_TTY if self.tty else PROGRESS_EVERY):
            self.last = now
            if self.tty:
                print("\r" + self.line(now), end="", file=self.stream, flush=True)
            else:
                print(self.line(now), file=self.stream, flush=True)
        return False

    def close(self) -> None:
        """End the terminal's progress line."""
        if self.tty:
            print(file=self.stream, flush=True)


class RunEvents:
    """What the runner reads of the processes' log events: the ``timing`` each publishes when
    it stops (shared/runtime/timing.py), the latest ``stall`` of each (shared/runtime/lockstep.py) and the sim's
    last tick (its ``finished``: an experiment may end the run before its last tick)."""

    def __init__(self, session: zenoh.Session, cfg: Config) -> None:
        self.by_process: dict[str, dict[str, float]] = {}
        self.stalls: dict[str, str] = {}
        self.last_tick: int | None = None
        self._decoder = Decoder(m.LogEvent, cfg.bus.max_payload)
        self._sub = session.declare_subscriber(Keys(cfg.bus.robot).key("log/*"), self._on)

    def _on(self, sample: zenoh.Sample) -> None:
        ev = self._decoder.decode(sample.payload.to_bytes())[0]
        if ev is not None:
            if ev.event == "timing":
                timing = decode_untyped(ev.message.encode(), len(ev.message) + 1)[0]
                if isinstance(timing, dict) and isinstance(timing.get("ms_per_tick"), dict):
                    self.by_process[ev.process] = timing["ms_per_tick"]
            elif ev.event == "stall":  # a node of a packed process is named beside it
                self.stalls[ev.process if ev.node in ("", ev.process) else f"{ev.process}/{ev.node}"] = ev.message
            elif ev.event == "finished" and (ev.node or ev.process) == "sim":
                self.last_tick = ev.tick

    def stall_text(self) -> str:
        """The latest stall of each process, one per line ("" when none was reported)."""
        return "\n".join(f"  {p}: {msg}" for p, msg in sorted(self.stalls.items()))


def clock_processes(services: list[ServiceSpec]) -> set[str]:
    """The processes that host the sim: the run is over when they have exited."""
    return {s.name for s in services if "sim" in (s.nodes or [s.name])}


def stalled(progress: Progress, limit: float) -> bool:
    """True once the sim's tick has not moved for ``limit`` s (progress lines go on meanwhile)."""
    progress.show()
    return time.monotonic() - progress.advanced > limit


def own_bus(cfg: Config, listen: list[str] | None = None) -> Config:
    """``cfg`` on a bus of its own: its router on ``listen`` (for processes on other hosts) or on a
    free loopback port, and every process of the run connecting there."""
    endpoints = listen or [f"tcp/127.0.0.1:{free_port()}"]
    mode = cfg.bus.mode if listen else cfg.run.own_bus_mode  # processes elsewhere reach it through the router
    return msgspec.structs.replace(cfg, bus=msgspec.structs.replace(cfg.bus, connect=endpoints, listen=[], mode=mode))


def run_headless(cfg: Config, run_dir: Path, services: list[ServiceSpec], ticks: int,
                 extra_finished: set[str] | None = None, out: Path | None = None,
                 listen: list[str] | None = None) -> HeadlessRun:
    """Run ``ticks`` control ticks in lockstep and return what ran. ``out`` names the recording
    (default ``run_dir/run.mcap``); ``listen`` puts the run's own router on those endpoints
    (processes elsewhere join it there). SIGINT, SIGTERM or SIGHUP stop it in order: the
    processes stop, the recording is closed, and what ran is returned with the signal."""
    with StopSignals() as signals:
        return _run_headless(cfg, run_dir, services, ticks, extra_finished, out, listen, signals)


def _run_headless(cfg: Config, run_dir: Path, services: list[ServiceSpec], ticks: int,
                  extra_finished: set[str] | None, out: Path | None, listen: list[str] | None,
                  signals: StopSignals) -> HeadlessRun:

    cfg = msgspec.structs.replace(cfg, time=msgspec.structs.replace(cfg.time, mode="lockstep", max_ticks=ticks))
    if cfg.run.isolated:
        cfg = own_bus(cfg, listen)
    cfg = recorder_first(cfg, [s.name for s in services])
    base = base_path(out or run_dir / "run.mcap")
    before = set(segments_of(base))  # a reused run folder keeps its older runs' segments
    specs = [s if s.name != "recorder" else dataclasses.replace(s, args=[*s.args, "--out", str(base)]) for s in services]
    launcher = Launcher(cfg, run_dir, out=lambda s: print(s, file=sys.stderr))
    print(f"bus: {'own router on' if cfg.run.isolated else 'joining'} {', '.join(cfg.bus.connect)} ({cfg.bus.mode} mode)",
          file=sys.stderr)
    cpu0 = children_cpu()
    t0 = time.monotonic()
    events: RunEvents | None = None
    try:
        if cfg.run.isolated:
            if not launcher.start_router(other_port_if_taken=not listen):
                raise RunFailed("the router did not start")
            cfg = launcher.cfg  # on another port if the chosen one was taken meanwhile
        if not cfg.run.isolated:
            try:
                found = fetch(cfg.bus, FETCH_OPTIONAL_WITHIN)
            except ConfigMismatch as e:
                raise RunFailed(str(e)) from e
            if found is not None:
                raise RunFailed(f"the bus on {', '.join(cfg.bus.connect)} already has a run ({found.owner}, "
                                f"configuration {found.digest}); a headless run needs a bus of its own")
        launcher.serve_config()
        if not launcher.start(specs, timeout=STARTUP_TIMEOUT):
            raise RunFailed("not every service came up")
        if signals.received is not None:
            raise RunFailed(f"stopped by {signals.received.name} before the run started")
        print(f"all {len(specs)} processes up in {time.monotonic() - t0:.1f} s; running {ticks} ticks", file=sys.stderr,
              flush=True)
        t0 = time.monotonic()
        cpu_start = launcher.cpu_seconds()
        progress = Progress(launcher.serving_session, cfg, ticks)
        events = RunEvents(launcher.serving_session, cfg)
        reason = launcher.wait(lambda: signals.received is not None or stalled(progress, cfg.run.stall_abort),
                               finished={*clock_processes(specs), *(extra_finished or set())})
        progress.poll()
        progress.close()
        wall = time.monotonic() - t0
        if signals.received is not None:
            print(f"stopped by {signals.received.name} at tick {progress.tick} of {ticks}", file=sys.stderr)
            ticks = progress.tick
        elif reason == "stopped":
            raise RunFailed(f"the run stalled: no new tick for {cfg.run.stall_abort:g} s (run.stall_abort), at "
                            f"tick {progress.tick} of {ticks}; what the processes last waited for:\n"
                            f"{events.stall_text() or '  (no process reported a stall)'}")
        elif reason != "finished":
            name = reason.split()[0]
            child = next(c for c in launcher.children if c.spec.name == name)
            raise RunFailed(f"{reason}; end of its log:\n{tail(child.log_path)}")
    finally:
        launcher.shutdown()
    if signals.received is None and events is not None and events.last_tick is not None and events.last_tick < ticks:
        print(f"the experiment ended the run after {events.last_tick} of {ticks} ticks (end_after)", file=sys.stderr)
        ticks = events.last_tick
    cpu = children_cpu() - cpu0
    print(f"cpu: {cpu:.1f} s in all processes (start-up included), {cpu / max(ticks, 1) * 1e3:.2f} ms per tick; "
          f"wake-up latency {launcher.cpu_latency.status}", file=sys.stderr)
    # per process, from the start of the sim's first tick to the stop (start-up excluded); the sim
    # has exited by then, so its share is what it used until its last /proc reading
    per = {n: round(launcher.cpu_at_stop.get(n, cpu_start.get(n, 0.0)) - cpu_start.get(n, 0.0), 3)
           for n in cpu_start}
    rss = {n: round(mb, 1) for n, mb in launcher.rss_peak_mb.items()}
    pss = {n: round(mb, 1) for n, mb in launcher.pss_peak_mb.items()}
    print(f"memory: {sum(pss.values()):.0f} MB in all processes together (peak proportional set sizes; "
          f"{sum(rss.values()):.0f} MB counting shared libraries once per process): "
          f"{', '.join(f'{n} {mb:.0f}' for n, mb in sorted(pss.items(), key=lambda x: -x[1]))}", file=sys.stderr)
    (run_dir / "cpu.json").write_text(json.dumps({"ticks": ticks, "wall_s": wall, "cpu_s_by_process": per,
                                                  "rss_peak_mb_by_process": rss, "pss_peak_mb_by_process": pss,
                                                  "ms_per_tick_by_process": events.by_process if events else {}},
                                                 indent=2))
    segments = [p for p in segments_of(base) if p not in before]
    if not segments:
        raise RunFailed(f"the recorder wrote no segment of {base}")
    return HeadlessRun(segments, wall, ticks, signals.received)
