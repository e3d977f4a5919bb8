"""Start a set of phasmid processes, watch them, and stop them in order (``phasmid up``).

Every child runs in its own session (so a terminal's Ctrl-C reaches only the launcher, which
then shuts down in order) with PR_SET_PDEATHSIG = SIGKILL (so no child outlives a launcher that
is itself killed). Each child writes one log file. Readiness is the child's liveliness token.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

import msgspec
import zenoh

from phasmid.shared.runtime.bus import AliveWatch, open_session, wait_connected
from phasmid.shared.runtime.host import RESTARTED_ENV
from phasmid.shared.schema.keys import Keys
from phasmid.shared.settings.config import Config, config_to_json
from phasmid.shared.settings.run_config import config_digest, serve

from .cpu_latency import CpuLatencyHold
from .router import READY_LINE as ROUTER_READY_LINE
from .supervision import RestartBudget, Watchdog

_PR_SET_PDEATHSIG = 1
LOG_TAIL_LINES = 15
ROUTER_LISTEN_WITHIN = 10.0  # s for a (re)started router to accept connections
RECONNECT_SETTLE = 1.0  # s after reconnecting for the others' subscriptions to reach the new router
CPU_SAMPLE_EVERY = 0.5  # s between readings of the children's CPU time while waiting
# s between readings of their memory (and once at the stop): walking a process's page tables
# for its Pss cost ~1 % of the walking loop's CPU at every 0.5 s (perf, 2026-12-17)
MEMORY_SAMPLE_EVERY = 5.0


def recorder_first(cfg: Config, names: list[str]) -> Config:
    """``cfg`` with the sim waiting for the recorder before its first tick when this launcher
    starts one (``sim.start_after``): the services come up side by side, in any order."""
    if "recorder" not in names or "recorder" in cfg.sim.start_after:
        return cfg
    sim = msgspec.structs.replace(cfg.sim, start_after=[*cfg.sim.start_after, "recorder"])
    return msgspec.structs.replace(cfg, sim=sim)


def _die_with_parent() -> None:
    """In the child, before exec: get SIGKILL when the launcher dies, however it dies."""
    libc = ctypes.CDLL("libc.so.6", use_errno=True)
    libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)


@dataclass
class ServiceSpec:
    """One process to launch: its liveliness name, module and extra arguments."""

    name: str
    module: str
    args: list[str] = field(default_factory=list)
    stop_order: int = 50  # lower stops first; the recorder stops after what it records
    nodes: list[str] = field(default_factory=list)  # the nodes it hosts (shared/settings/deployment.py)


@dataclass
class Child:
    spec: ServiceSpec
    proc: subprocess.Popen
    log_path: Path
    log_file: IO[bytes]
    log_start: int = 0  # the log's size when this process started (a restarted one appends)


def tail(path: Path, lines: int = LOG_TAIL_LINES) -> str:
    """The last lines of a log file."""
    try:
        text = path.read_text(errors="replace").splitlines()
    except OSError:
        return "(no log)"
    return "\n".join(text[-lines:]) or "(empty log)"


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port nobody listens on now (the kernel's pick for port 0)."""
    with socket.socket() as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def endpoint_port(endpoint: str) -> tuple[str, int] | None:
    """(host, port) of a tcp/host:port or tls/host:port endpoint (both TCP underneath), else None."""
    if not endpoint.startswith(("tcp/", "tls/")):
        return None
    host, _, port = endpoint[4:].rpartition(":")
    try:
        return host.strip("[]") or "127.0.0.1", int(port)
    except ValueError:
        return None


def wait_listening(endpoint: str, timeout: float) -> bool:
    """True once something accepts TCP connections on the endpoint."""
    hp = endpoint_port(endpoint)
    if hp is None:
        return True
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        with contextlib.suppress(OSError), socket.create_connection(hp, timeout=0.2):
            return True
        time.sleep(0.05)
    return False


class LaunchLog:
    """The launcher's own log topic (``log/launcher``): restarts are events a user must see,
    and they are recorded with everything else."""

    def __init__(self, cfg: Config) -> None:
        self.cfg = cfg
        self.keys = Keys(cfg.bus.robot)
        self.session: zenoh.Session | None = None
        self.pub = None

    def __enter__(self) -> LaunchLog:
        from phasmid.shared.runtime.bus import TypedPublisher

        self.session = open_session(self.cfg.bus)
        self.pub = TypedPublisher(self.session, self.keys.log("launcher"), self.cfg.run.id)
        return self

    def __exit__(self, *exc: object) -> None:
        if self.session is not None:
            self.session.close()

    def hung(self, name: str, why: str) -> None:
        """A process stopped answering or looping and is being killed (cli/orchestration/supervision.py)."""
        self._event("error", "hung", f"{name} hung: {why}; killed", name)

    def restart(self, name: str, rc: int, n: int) -> None:
        """A process exited and was started again (its ``n``-th restart)."""
        if name == "router" and self.session is not None:
            # this session and the recorder's reconnect on their own: give them that time, or
            # the event goes to a router nobody listens through yet
            wait_connected(self.session, ROUTER_LISTEN_WITHIN)
            time.sleep(RECONNECT_SETTLE)
        self._event("warning", "restart", f"{name} exited with {rc}; restarted ({n})", name)

    def _event(self, level: str, event: str, message: str, value: str) -> None:
        from phasmid.shared.schema import messages as m

        if self.pub is not None:
            self.pub.put(m.LogEvent(process="launcher", level=level, event=event, message=message, value=value,
                                    wall=time.time()))


class Launcher:
    """Owns the child processes of one ``phasmid up`` (or ``run``/``demo``)."""

    def __init__(self, cfg: Config, run_dir: Path, *, out: Callable[[str], None] = print,
                 router_zenoh_config: str = "") -> None:
        self.cfg = cfg
        # the router's own zenoh file when it differs from the services' (phasmid up --secure:
        # its listening certificate and the access list; cli/orchestration/security.py)
        self.router_zenoh_config = router_zenoh_config
        self.keys = Keys(cfg.bus.robot)
        self.run_dir = run_dir
        self.log_dir = run_dir / "logs"
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.children: list[Child] = []
        self.out = out
        self.command_line = " ".join(sys.argv)
        self.cpu_at_stop: dict[str, float] = {}
        self.cpu_last: dict[str, float] = {}
        self.rss_peak_mb: dict[str, float] = {}  # per child, sampled while waiting and at shutdown
        self.pss_peak_mb: dict[str, float] = {}
        self.cpu_latency = CpuLatencyHold(cfg.run.cpu_latency_us)
        self._serving: zenoh.Session | None = None
        self._served: list[object] = []
        if cfg.run.cpu_latency_us >= 0 and not self.cpu_latency.held:
            out(f"cpu wake-up latency {self.cpu_latency.status}")

    # --- starting ----------------------------------------------------------------------------

    def spawn(self, spec: ServiceSpec, restarted: bool = False) -> Child:
        """Start one child process with the run's configuration (``restarted``: again, the run
        going on; the process is told so, shared/runtime/host.py RESTARTED_ENV)."""
        log_path = self.log_dir / f"{spec.name}.log"
        log_start = log_path.stat().st_size if log_path.exists() else 0
        log_file = open(log_path, "ab")  # noqa: SIM115 - closed in _reap
        cmd = [sys.executable, "-u", "-m", spec.module]
        if spec.module == "phasmid.cli.orchestration.router":
            cmd += ["--config-json", config_to_json(self.cfg), *spec.args,
                    *(["--zenoh-config", self.router_zenoh_config] if self.router_zenoh_config else [])]
        else:  # a service fetches the run's configuration from the bus (shared/settings/run_config.py)
            cmd += ["--bus-json", msgspec.json.encode(self.cfg.bus).decode(),
                    "--expect-digest", config_digest(self.cfg), *spec.args, "--name", spec.name]
        env = dict(os.environ, PHASMID_COMMAND_LINE=self.command_line)
        if restarted:
            env[RESTARTED_ENV] = "1"
        proc = subprocess.Popen(cmd, stdout=log_file, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                start_new_session=True, preexec_fn=_die_with_parent, env=env)
        child = Child(spec, proc, log_path, log_file, log_start)
        self.children.append(child)
        return child

    def serve_config(self) -> None:
        """Own the run: serve its configuration on ``run/config`` and hold the ``run/owner`` token
        until shutdown (call once the router is up, before starting the services)."""
        self._serving = open_session(self.cfg.bus)
        self._served = [serve(self._serving, self.cfg), self._serving.liveliness().declare_token(self.keys.run_owner)]

    @property
    def serving_session(self) -> zenoh.Session:
        """The session that serves the run's configuration (``serve_config`` first)."""
        if self._serving is None:
            raise RuntimeError("serve_config() has not been called")
        return self._serving

    def start_router(self, other_port_if_taken: bool = False) -> bool:
        """Start ``phasmid router`` on the first configured endpoint; False if it did not listen.

        It counts as listening once it says so itself: something else may hold the port (a
        free port can be taken between choosing and binding it), and a bare connection test would
        take that for the router. ``other_port_if_taken``: then try another free loopback port
        (a bus of the run's own: ``self.cfg.bus.connect`` follows)."""
        for _attempt in range(3):
            child = self.spawn(ServiceSpec("router", "phasmid.cli.orchestration.router", stop_order=100))
            ep = self.cfg.bus.connect[0]
            if self._router_says_listening(child) and wait_listening(ep, ROUTER_LISTEN_WITHIN):
                return True
            taken = "Address already in use" in tail(child.log_path)
            self.children.remove(child)
            child.log_file.close()
            if not (taken and other_port_if_taken):
                self.out(f"router did not start listening on {ep}:\n{tail(child.log_path)}")
                return False
            self.out(f"{ep} was taken before the router could bind it; trying another port")
            bus = msgspec.structs.replace(self.cfg.bus, connect=[f"tcp/127.0.0.1:{free_port()}"])
            self.cfg = msgspec.structs.replace(self.cfg, bus=bus)
        return False

    def _router_says_listening(self, child: Child) -> bool:
        """Wait (up to ROUTER_LISTEN_WITHIN) for the router's "router listening on" line; False
        when it exits first or never says it."""
        deadline = time.monotonic() + ROUTER_LISTEN_WITHIN
        while time.monotonic() < deadline:
            with contextlib.suppress(OSError), open(child.log_path, "rb") as f:
                f.seek(child.log_start)
                if ROUTER_READY_LINE.encode() in f.read():
                    return True
            if child.proc.poll() is not None:
                child.proc.wait()
                return False
            time.sleep(0.05)
        child.proc.kill()
        child.proc.wait()
        return False

    def start(self, specs: list[ServiceSpec], timeout: float = 60.0) -> bool:
        """Start the services and wait for their liveliness tokens; False (after saying which one
        failed and showing the end of its log) if any did not come up."""
        for spec in specs:
            self.spawn(spec)
        wanted = {s.name for s in specs}
        deadline = time.monotonic() + timeout
        t0, seen = time.monotonic(), set()
        with open_session(self.cfg.bus) as session, AliveWatch(session, self.keys) as alive:
            up = alive.names()
            while True:
                for name in sorted((up & wanted) - seen):
                    self.out(f"  {name} up after {time.monotonic() - t0:.1f} s")
                seen |= up & wanted
                if wanted <= up:
                    return True
                dead = [c for c in self.children if c.spec.name in wanted - up and c.proc.poll() is not None]
                if dead or time.monotonic() > deadline:
                    for c in dead or [c for c in self.children if c.spec.name in wanted - up]:
                        state = f"exited with {c.proc.returncode}" if c.proc.poll() is not None else "never came up"
                        self.out(f"{c.spec.name} {state}; end of {c.log_path}:\n{tail(c.log_path)}")
                    return False
                up = alive.wait(0.1)  # at once when a token comes; a dead child is seen within 0.1 s

    # --- watching ----------------------------------------------------------------------------

    def status_table(self) -> str:
        """One line per child: name, pid, state, log file."""
        rows = [f"{'process':<16} {'pid':>7}  {'state':<12} {'log':<40} nodes"]
        for c in self.children:
            rc = c.proc.poll()
            state = "running" if rc is None else f"exited {rc}"
            nodes = ", ".join(c.spec.nodes) if c.spec.nodes and c.spec.nodes != [c.spec.name] else ""
            rows.append(f"{c.spec.name:<16} {c.proc.pid:>7}  {state:<12} {c.log_path!s:<40} {nodes}".rstrip())
        return "\n".join(rows)

    def restart(self, child: Child) -> Child:
        """Start a dead child again (same spec, its log file appended)."""
        child.log_file.close()
        self.children.remove(child)
        return self.spawn(child.spec, restarted=True)

    def wait(self, stop: Callable[[], bool], finished: set[str] | None = None, restarts: int = 0,
             on_restart: Callable[[str, int, int], None] | None = None,
             on_hung: Callable[[str, str], None] | None = None) -> str:
        """Block until ``stop()`` is true, a child dies for good, or all of ``finished`` have exited.

        A child that dies, or hangs (cli/orchestration/supervision.py: it is killed then), is started again up
        to ``restarts`` times in a row, each after a longer delay (``supervise``); a service
        rejoins at the tick the others are at (the lockstep re-sends), and after the router's
        restart every session reconnects to it by itself. Returns why it returned: "stopped",
        "finished", "<name> exited with <rc>" or "<name> hung: <why>"."""
        finished = finished or set()
        budget = RestartBudget(self.cfg.supervise, restarts)
        due: dict[str, tuple[float, int, int]] = {}  # name -> (when, which restart, rc)
        hung: dict[str, str] = {}  # name -> why it was killed
        last_sample = last_memory = 0.0
        with open_session(self.cfg.bus) as session:
            watchdog = Watchdog(session, self.keys, self.cfg.supervise)
            while not stop():
                now = time.monotonic()
                if now - last_sample > CPU_SAMPLE_EVERY:
                    self.cpu_last.update(self.cpu_seconds())  # a child's /proc entry goes when it is reaped
                    last_sample = now
                if now - last_memory > MEMORY_SAMPLE_EVERY:
                    self._sample_memory()
                    last_memory = now
                watchdog.poll(now)
                live = {c.proc.pid: c.spec.name for c in self.children if c.proc.poll() is None}
                for name, why in watchdog.hung(live, now).items():
                    child = next(c for c in self.children if c.spec.name == name)
                    self.out(f"{name} hung: {why}; killing it")
                    if on_hung:
                        on_hung(name, why)
                    hung[name] = why
                    child.proc.kill()
                    child.proc.wait()
                    watchdog.forget(child.proc.pid)
                for c in list(self.children):
                    rc = c.proc.poll()
                    if rc is None or c.spec.name in finished:
                        continue
                    name = c.spec.name
                    if name not in due:
                        plan = budget.next(name, now)
                        if plan is None:
                            return f"{name} hung: {hung[name]}" if name in hung else f"{name} exited with {rc}"
                        n, delay = plan
                        due[name] = (now + delay, n, rc)
                        what = "was killed, hung" if name in hung else f"exited with {rc}"
                        self.out(f"{name} {what}; restarting it in {delay:g} s ({n} of {restarts})")
                    when, n, rc = due[name]
                    if now < when:
                        continue
                    del due[name]
                    hung.pop(name, None)
                    fresh = self.restart(c)
                    budget.restarted(name, n, time.monotonic())
                    if name == "router":  # after a router restart the services' sessions reconnect by themselves
                        if not wait_listening(self.cfg.bus.connect[0], ROUTER_LISTEN_WITHIN):
                            return f"router did not listen again after a restart; end of its log:\n{tail(fresh.log_path)}"
                        watchdog.forget()  # nobody could answer while it was away
                    if on_restart:  # after the router is back, so the event reaches the recorder
                        on_restart(name, rc, n)
                if finished and all(c.proc.poll() is not None for c in self.children if c.spec.name in finished):
                    return "finished"
                time.sleep(0.1)
        return "stopped"

    # --- stopping ----------------------------------------------------------------------------

    def cpu_seconds(self) -> dict[str, float]:
        """CPU seconds (user + system) each live child has used so far (from /proc)."""
        tick = os.sysconf("SC_CLK_TCK")
        out = {}
        for c in self.children:
            try:
                fields = Path(f"/proc/{c.proc.pid}/stat").read_text().rsplit(")", 1)[1].split()
                out[c.spec.name] = (int(fields[11]) + int(fields[12])) / tick
            except (OSError, IndexError, ValueError):
                continue
        return out

    def _sample_memory(self) -> None:
        """Keep each child's peak resident memory: the kernel's high-water mark (VmHWM, shared
        libraries counted in every process that maps them) and the largest proportional set size
        seen (Pss: shared pages split between their users, so the sum over processes is the
        machine's real cost)."""
        for c in self.children:
            name = c.spec.name
            for path, field_name, into in ((f"/proc/{c.proc.pid}/status", "VmHWM:", self.rss_peak_mb),
                                           (f"/proc/{c.proc.pid}/smaps_rollup", "Pss:", self.pss_peak_mb)):
                try:
                    for line in Path(path).read_text().splitlines():
                        if line.startswith(field_name):
                            into[name] = max(into.get(name, 0.0), int(line.split()[1]) / 1024)
                            break
                except (OSError, ValueError, IndexError):
                    continue

    def shutdown(self, deadline: float = 10.0) -> None:
        """SIGTERM the children in stop order, each group given time to exit; SIGKILL the rest."""
        self.cpu_at_stop = {**self.cpu_last, **self.cpu_seconds()}
        self._sample_memory()
        end = time.monotonic() + deadline
        for order in sorted({c.spec.stop_order for c in self.children}):
            group = [c for c in self.children if c.spec.stop_order == order and c.proc.poll() is None]
            for c in group:
                with contextlib.suppress(ProcessLookupError):
                    c.proc.send_signal(signal.SIGTERM)
            share = max(0.5, (end - time.monotonic()) / 2)
            for c in group:
                try:
                    c.proc.wait(timeout=max(0.1, min(share, end - time.monotonic())))
                except subprocess.TimeoutExpired:
                    self.out(f"{c.spec.name} did not stop in time: killing it")
                    c.proc.kill()
                    c.proc.wait()
        for c in self.children:
            if c.proc.poll() is None:
                c.proc.kill()
                c.proc.wait()
            c.log_file.close()
        self.cpu_latency.release()
        if self._serving is not None:
            self._serving.close()
            self._serving = None
