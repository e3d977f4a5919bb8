"""What every phasmid process is: a named zenoh participant with a liveliness token, a log
topic, a status queryable and an orderly shutdown on SIGINT/SIGTERM.

Use it as a context manager::

    with Service("sim", cfg) as svc:
        while not svc.stopping:
            ...

Bad input never raises here: a rejected message becomes a ``rejected_input`` log event (key,
field path, value), rate-limited per key so a flood of garbage cannot drown the log or the bus.
"""

from __future__ import annotations

import contextlib
import gc
import json
import os
import signal
import socket
import sys
import threading
import time
import traceback
from collections.abc import Callable
from typing import Any, TypeVar

import zenoh

from phasmid.shared.runtime.bus import AliveWatch, TypedPublisher, open_session, subscribe, subscribe_bundles
from phasmid.shared.runtime.codec import Decoder, Rejection
from phasmid.shared.runtime.input_counts import InputCounts
from phasmid.shared.runtime.timing import Sections
from phasmid.shared.schema import messages as m
from phasmid.shared.schema.keys import Keys
from phasmid.shared.settings.config import Config
from phasmid.shared.settings.run_config import identity

T = TypeVar("T")

REJECTION_LOGS_PER_SECOND = 5  # per key; the rest are counted and summarised
REJECTION_KEYS = 256  # keys rate-limited one by one; past them, fresh keys share one limit
OTHER_KEYS = "(other keys)"
KEY_SHOWN = 200  # characters of a key in a log event (its field holds 256)


def freeze_startup() -> None:
    """Collect once, then exempt every object alive now from later collections (``gc.freeze``).

    A full collection walks every tracked object: ~47,000 after importing Nengo, SAPIEN and
    zenoh, ~35 ms each time on a 2-core machine, which stalls a realtime tick
    (docs/architecture.md, Time). The loop's own garbage is still collected; only what
    start-up left is no longer walked."""
    gc.collect()
    gc.freeze()


class Service:
    """A phasmid process on the bus."""

    def __init__(self, name: str, config: Config, install_signals: bool = True) -> None:
        self.name = name
        self.config = config
        self.keys = Keys(config.bus.robot)
        self.stop_event = threading.Event()
        self.status: dict[str, Any] = {}
        self.counters: dict[str, int] = {"rejected": 0}
        self.inputs = InputCounts(self.keys.prefix)  # per key: taken by a node, rejected (in the status)
        self.sections = Sections()  # where this process's time per tick goes (shared/runtime/timing.py)
        self.started = time.time()
        self._install_signals = install_signals
        self._session: zenoh.Session | None = None
        self._log_pub: TypedPublisher | None = None
        self._token: Any = None
        self._declared: list[Any] = []
        self._reject_window: dict[str, tuple[float, int, int]] = {}
        self._beat: float | None = None  # monotonic time of the main loop's last pass; None outside it
        self._lock = threading.Lock()

    # --- lifecycle ---------------------------------------------------------------------------

    def __enter__(self) -> Service:
        if self._install_signals and threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGINT, self._on_signal)
            signal.signal(signal.SIGTERM, self._on_signal)
        self._session = open_session(self.config.bus)
        self._log_pub = TypedPublisher(self._session, self.keys.log(self.name), self.config.run.id)
        self._declared.append(self._session.declare_queryable(self.keys.status(self.name), self._on_status_query))
        return self

    def announce(self) -> None:
        """Declare the liveliness token: call once the service is ready to work.

        What start-up made (modules, the built networks, the world) lives as long as the process,
        so it is moved out of the cyclic garbage collector's reach here (``freeze_startup``)."""
        if self._token is None:
            freeze_startup()
            self._token = self.session.liveliness().declare_token(self.keys.alive(self.name))

    def wait_alive(self, names: list[str], timeout: float) -> list[str]:
        """Block until every named process has announced itself (or ``timeout`` s passed, or the
        service stops); returns the names still missing."""
        deadline = time.monotonic() + timeout
        with AliveWatch(self.session, self.keys) as alive:
            seen = alive.names()
            missing = [n for n in names if n not in seen]
            while missing and not self.stopping and time.monotonic() < deadline:
                seen = alive.wait(min(0.1, max(0.0, deadline - time.monotonic())))
                missing = [n for n in names if n not in seen]
        return missing

    def __exit__(self, *exc: object) -> None:
        self.stop_event.set()
        if self.sections.ticks:  # `phasmid run` and the bench collect these (cli/orchestration/headless.py)
            self.log("info", "timing", json.dumps({"ticks": self.sections.ticks, "ms_per_tick": self.sections.per_tick_ms()}))
        for d in reversed(self._declared):
            with contextlib.suppress(zenoh.ZError):
                d.undeclare()
        self._declared.clear()
        if self._token is not None:
            with contextlib.suppress(zenoh.ZError):
                self._token.undeclare()
        if self._session is not None:
            self._session.close()
            self._session = None

    def _on_signal(self, signum: int, _frame: object) -> None:
        self.stop_event.set()

    @property
    def stopping(self) -> bool:
        """True once SIGINT/SIGTERM arrived or ``stop()`` was called."""
        return self.stop_event.is_set()

    def beat(self) -> None:
        """Say the main loop made a pass: a launcher's watchdog (cli/orchestration/supervision.py) kills and
        restarts a process whose loop stops passing. Call it from the loop only, where every
        pass takes a bounded time (waits woken at least every 0.1 s)."""
        self._beat = time.monotonic()

    def loop_done(self) -> None:
        """The main loop has ended (finishing, closing files): its passes are no longer watched."""
        self._beat = None

    def stop(self) -> None:
        """Ask the main loop to finish."""
        self.stop_event.set()

    @property
    def session(self) -> zenoh.Session:
        if self._session is None:
            raise RuntimeError("service is not open")
        return self._session

    # --- bus helpers -------------------------------------------------------------------------

    def publisher(self, key: str) -> TypedPublisher:
        """A JSON publisher on ``key``."""
        pub = TypedPublisher(self.session, key, self.config.run.id)
        self._declared.append(pub)
        return pub

    def subscribe(self, key: str, t: type[T], on_message: Callable[[str, T], None], bundles: bool = True) -> None:
        """A validating subscriber (of the key's own samples and, with ``bundles``, of the bundles
        that carry it); bad input is logged, and errors in ``on_message`` too."""
        self._declared += subscribe(self.session, key, t, self.guarded(on_message), self.reject,
                                    self.config.bus.max_payload, self.sections, bundles, self.config.run.id)

    def subscribe_bundles(self, key_expr: str, types: dict[str, type], on_message: Callable[[str, Any], None]) -> None:
        """A subscriber of bundles on ``key_expr`` that hands over the items on the keys of ``types``
        (decoded as those types) and leaves the others undecoded."""
        decoders = {k: Decoder(t, self.config.bus.max_payload) for k, t in types.items()}
        self._declared.append(subscribe_bundles(self.session, self.keys, key_expr, decoders.get,
                                                self.guarded(on_message), self.reject, self.config.bus.max_payload,
                                                self.sections, self.config.run.id))

    def guarded(self, on_message: Callable[[str, T], None]) -> Callable[[str, T], None]:
        """``on_message`` with its errors logged as ``handler_failed`` instead of raised."""

        def guarded(k: str, msg: T) -> None:
            try:
                on_message(k, msg)
            except Exception as e:  # a handler bug must not kill zenoh's thread or a loop silently
                self.log("error", "handler_failed", f"handling a message on {k} failed: {e!r}", key=k,
                         value=traceback.format_exc(limit=3)[-400:])

        return guarded

    def raw_subscribe(self, key: str, handler: Any) -> zenoh.Subscriber:
        """A subscriber of raw samples with a callback or a zenoh handler (the recorder's)."""
        sub = self.session.declare_subscriber(key, handler)
        self._declared.append(sub)
        return sub

    def queryable(self, key: str, handler: Callable[[zenoh.Query], None]) -> None:
        """Declare a queryable; exceptions in ``handler`` become error replies and log events."""

        def guarded(q: zenoh.Query) -> None:
            try:
                handler(q)
            except Exception as e:
                self.log("error", "query_failed", f"query on {q.key_expr} failed: {e!r}", key=str(q.key_expr))
                q.reply_err(json.dumps({"error": repr(e)}))

        self._declared.append(self.session.declare_queryable(key, guarded))

    def first_answer(self, key: str, every: float, within: float | None = None) -> bytes | None:
        """The first answer of a queryable that may not be up yet (the sim's ``sim/urdf``): ask
        every ``every`` s until one answers, the service stops, or ``within`` s have passed."""
        deadline = None if within is None else time.monotonic() + within
        while not self.stopping and (deadline is None or time.monotonic() < deadline):
            for reply in self.session.get(key, timeout=1.0):
                if reply.ok is not None:
                    return reply.ok.payload.to_bytes()
            self.stop_event.wait(every)
        return None

    # --- logging -----------------------------------------------------------------------------

    def log(self, level: str, event: str, message: str, *, key: str = "", path: str = "", value: str = "",
            tick: int | None = None, node: str = "") -> None:
        """Print to stderr (the process log file) and publish on ``log/<name>`` (recorded);
        ``node``: the node of this process the event is about."""
        who = f"{self.name}/{node}" if node and node != self.name else self.name
        print(f"[{who}] {level}: {event}: {message}", file=sys.stderr, flush=True)
        if self._log_pub is None:
            return
        ev = m.LogEvent(process=self.name, node=node[:256], level=level, event=event, message=message[:4096],  # type: ignore[arg-type]
                        key=key[:256], path=path[:256], value=value[:512], tick=tick, wall=time.time())
        with contextlib.suppress(zenoh.ZError):
            self._log_pub.put(ev)

    def _forget_quiet_windows(self, now: float) -> None:
        """Drop the rejection windows older than a second (summarising what they held back)."""
        for key, (start, _logged, suppressed) in list(self._reject_window.items()):
            if now - start >= 1.0:
                del self._reject_window[key]
                if suppressed:
                    self.log("warning", "rejected_input", f"{suppressed} more invalid messages on {key} in the last second",
                             key=key if key != OTHER_KEYS else "")

    def reject(self, key: str, rejection: Rejection) -> None:
        """Log a rejected input (rate-limited per key); the message is dropped, nothing else lost."""
        now = time.monotonic()
        if len(key) > KEY_SHOWN:  # a made-up key may be long: a log event names at most this much
            key = key[: KEY_SHOWN - 3] + "..."
        self.inputs.rejected(key)
        with self._lock:
            self.counters["rejected"] += 1
            window = key
            if key not in self._reject_window and len(self._reject_window) >= REJECTION_KEYS:
                self._forget_quiet_windows(now)
                if len(self._reject_window) >= REJECTION_KEYS:
                    window = OTHER_KEYS  # a new key per message: one rate limit for them all
            start, logged, suppressed = self._reject_window.get(window, (now, 0, 0))
            if now - start >= 1.0:
                if suppressed:
                    self.log("warning", "rejected_input", f"{suppressed} more invalid messages on {window} in the last second",
                             key=key)
                start, logged, suppressed = now, 0, 0
            if logged < REJECTION_LOGS_PER_SECOND:
                self._reject_window[window] = (start, logged + 1, suppressed)
                emit = True
            else:
                self._reject_window[window] = (start, logged, suppressed + 1)
                emit = False
        if emit:
            self.log("warning", "rejected_input", f"dropped invalid message on {key}: {rejection.describe()}",
                     key=key, path=rejection.path, value=rejection.value)

    # --- status ------------------------------------------------------------------------------

    def _on_status_query(self, q: zenoh.Query) -> None:
        body = {
            "process": self.name,
            "pid": os.getpid(),
            "host": socket.gethostname(),
            "uptime": round(time.time() - self.started, 3),
            "counters": dict(self.counters),
            "inputs": self.inputs.as_dict(),
            **identity(self.config),
            "ms_per_tick": self.sections.per_tick_ms(),
            # s since the main loop's last pass (None outside the loop: start-up, finishing)
            "loop_age": None if self._beat is None else round(time.monotonic() - self._beat, 3),
            # objects exempt from collection since start-up, and collections per generation so far
            "gc": {"frozen": gc.get_freeze_count(), "collections": [g["collections"] for g in gc.get_stats()]},
            **self.status,
        }
        q.reply(q.key_expr, json.dumps(body))
