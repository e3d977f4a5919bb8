"""How a launcher judges its processes: hung ones (a watchdog on their status) and when a dead
one may be started again (back-off and a budget that heals), after systemd's WatchdogSec,
RestartSec and StartLimitBurst.

A process is hung when it has answered its status query before but no longer does (a SIGSTOP, a
deadlock holding the interpreter), or when it answers but its main loop has made no pass
(``loop_age``, shared/runtime/service.py) for ``supervise.hang_after`` s. Only while others
still answer: when nobody does, the bus is what failed (a router restarting), not a process.
"""

from __future__ import annotations

import contextlib
import json
import threading
import time
from dataclasses import dataclass, field

import zenoh

from phasmid.shared.schema.keys import Keys
from phasmid.shared.settings.config import SuperviseConfig


@dataclass
class Heard:
    """What a process's status last said, and when (monotonic)."""

    at: float
    loop_age: float | None


class Watchdog:
    """Asks every process's status every ``check_every`` s, without blocking the caller (the
    replies come on zenoh's threads), and names the ones that stopped answering or looping."""

    def __init__(self, session: zenoh.Session, keys: Keys, cfg: SuperviseConfig) -> None:
        self.session = session
        self.key = keys.key("status/*")
        self.cfg = cfg
        self._heard: dict[int, Heard] = {}  # by pid: a restarted process is a new one
        self._lock = threading.Lock()
        self._last_query = 0.0

    def _on_reply(self, reply: zenoh.Reply) -> None:
        if reply.ok is None:
            return
        try:
            body = json.loads(reply.ok.payload.to_bytes())
            pid, age = body["pid"], body.get("loop_age")
        except (ValueError, KeyError, TypeError):
            return  # not a status this launcher can read: nothing to judge by
        if isinstance(pid, int) and (age is None or isinstance(age, (int, float))):
            self.note(pid, age, time.monotonic())

    def note(self, pid: int, loop_age: float | None, at: float) -> None:
        """A status answer of process ``pid`` came at ``at`` (monotonic)."""
        with self._lock:
            self._heard[pid] = Heard(at, loop_age)

    def poll(self, now: float) -> None:
        """Send the next status query when it is due."""
        if now - self._last_query < self.cfg.check_every:
            return
        self._last_query = now
        # every process's answer: the status queryables reply on the query's own key, which
        # consolidation would merge into one reply
        with contextlib.suppress(zenoh.ZError):  # a closing session: the next poll asks again
            self.session.get(self.key, self._on_reply, target=zenoh.QueryTarget.ALL,
                             consolidation=zenoh.ConsolidationMode.NONE, timeout=self.cfg.check_every)

    def forget(self, pid: int | None = None) -> None:
        """Start judging afresh: one process (restarted, or gone), or all (after the bus itself
        was away, e.g. the router restarted)."""
        with self._lock:
            if pid is None:
                self._heard.clear()
            else:
                self._heard.pop(pid, None)

    def hung(self, pids: dict[int, str], now: float) -> dict[str, str]:
        """Of the watched processes (pid → name), the hung ones: name → why."""
        with self._lock:
            heard = {pid: self._heard[pid] for pid in pids if pid in self._heard}
        if not heard:
            return {}
        newest = max(h.at for h in heard.values())
        if now - newest > self.cfg.hang_after:
            return {}  # nobody answers: the bus is away, not each process
        out = {}
        for pid, h in heard.items():
            silent = now - h.at
            if silent > self.cfg.hang_after:
                out[pids[pid]] = f"no status answer for {silent:.1f} s (pid {pid})"
            elif h.loop_age is not None and h.loop_age > self.cfg.hang_after:
                out[pids[pid]] = f"its main loop made no pass for {h.loop_age:.1f} s (pid {pid})"
        return out


@dataclass
class RestartBudget:
    """Whether, and after how long, a dead process may start again.

    At most ``limit`` restarts in a row; the delay doubles from ``restart_delay`` up to
    ``restart_delay_max``; a process that then runs ``healthy_after`` s has its budget whole again."""

    cfg: SuperviseConfig
    limit: int
    _count: dict[str, int] = field(default_factory=dict)
    _since: dict[str, float] = field(default_factory=dict)  # monotonic time of the last restart

    def next(self, name: str, now: float) -> tuple[int, float] | None:
        """(which restart this is, counting from 1; s to wait before it), or None when the
        budget is spent."""
        if now - self._since.get(name, now) > self.cfg.healthy_after:
            self._count[name] = 0
        n = self._count.get(name, 0)
        if n >= self.limit:
            return None
        delay = min(self.cfg.restart_delay * 2 ** n, self.cfg.restart_delay_max)
        return n + 1, delay

    def restarted(self, name: str, n: int, now: float) -> None:
        """Count the restart that just happened."""
        self._count[name] = n
        self._since[name] = now
