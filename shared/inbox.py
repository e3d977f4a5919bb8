"""Lockstep inputs queued by zenoh and taken by the waiting thread itself.

A callback subscriber runs Python on zenoh's receive thread: every message takes the GIL there
and hands over to the participant's thread, and while that thread computes, zenoh's thread waits
for the GIL before it reads on. An ``Inbox``
subscribes on ring channels instead: zenoh only queues the sample, and the thread that waits for
a tick decodes what came (``drain``) or blocks on the channel of an input still missing
(``block``). Measured side by side: the walking loop at a real-time factor of 3.05 against 2.94
with callbacks (ratio 1.04, faster in each of five alternations; 2026-12-18, docs/architecture.md,
Lockstep).

zenoh's blocking ``recv`` has no timeout, so a watchdog thread wakes a wait that has blocked for
``NUDGE_AFTER`` s (or at stop) with a *nudge*: an empty sample put on the same key for this
session only (``Locality.SESSION_LOCAL``, never on the network), marked by its attachment. The
waiting thread then checks stopping, re-sends and stalls as before, and blocks again.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import zenoh

from .bus import deliver
from .codec import Decoder
from .service import Service

NUDGE = b"phasmid-inbox-nudge"  # the attachment that marks a nudge
NUDGE_AFTER = 0.1  # s a blocked wait goes without a look at stopping, re-sends and stalls
# Samples queued per subscription; a ring drops the oldest when full, so a participant that is not
# waiting (the sim before its first tick, braitenberg's camera between frames) never blocks
# zenoh's thread. A tick brings at most six per subscription; receivers keep 8 ticks.
RING_CAPACITY = 512


@dataclass(frozen=True)
class InboxGroup:
    """One subscription of an inbox: its key expression, message type and the input keys it covers."""

    subscription: str
    type: type
    keys: tuple[str, ...]


class Inbox:
    """A participant's lockstep inputs on ring channels, handed to ``on_message(key, msg)`` by
    the thread that calls ``drain`` or ``block``."""

    def __init__(self, svc: Service, groups: list[InboxGroup], on_message: Callable[[str, Any], None]) -> None:
        self.svc = svc
        self._on_message = svc.guarded(on_message)
        self._channels: list[tuple[Any, Decoder]] = []
        self._channel_of: dict[str, int] = {}
        for g in groups:
            sub = svc.raw_subscribe(g.subscription, zenoh.handlers.RingChannel(RING_CAPACITY))
            self._channels.append((sub, Decoder(g.type, svc.config.bus.max_payload)))
            for key in g.keys:
                self._channel_of[key] = len(self._channels) - 1
        self._blocked: tuple[float, str] | None = None  # (since, key) while a thread blocks
        self._watchdog = threading.Thread(target=self._watch, name="inbox-watchdog", daemon=True)
        self._watchdog.start()

    def drain(self) -> None:
        """Hand every queued message to ``on_message``."""
        for sub, decoder in self._channels:
            while (sample := self._take(sub, block=False)) is not None:
                self._handle(sample, decoder)

    def block(self, key: str) -> None:
        """Wait for the next sample on ``key``'s subscription (at most about ``NUDGE_AFTER`` s,
        less at stop) and hand it over; the caller drains the rest."""
        sub, decoder = self._channels[self._channel_of[key]]
        self._blocked = (time.monotonic(), key)
        try:
            sample = self._take(sub, block=True)
        finally:
            self._blocked = None
        if sample is not None:
            self._handle(sample, decoder)

    @staticmethod
    def _take(sub: Any, block: bool) -> zenoh.Sample | None:
        try:
            return sub.recv() if block else sub.try_recv()
        except zenoh.ZError:  # undeclared at the service's exit
            return None

    def _handle(self, sample: zenoh.Sample, decoder: Decoder) -> None:
        attachment = sample.attachment
        if attachment is not None and attachment.to_bytes() == NUDGE:
            return
        deliver(sample, decoder, self._on_message, self.svc.reject, self.svc.sections)

    def _watch(self) -> None:
        """Nudge a wait that has blocked for NUDGE_AFTER s; once the service stops, any blocked
        wait at once, for as long as the process lives (a wait may begin just after the stop)."""
        while True:
            stopping = self.svc.stop_event.wait(NUDGE_AFTER / 2)
            blocked = self._blocked
            if blocked is not None and (stopping or time.monotonic() - blocked[0] >= NUDGE_AFTER):
                self._nudge(blocked[1])
            if stopping:
                time.sleep(NUDGE_AFTER / 2)

    def _nudge(self, key: str) -> None:
        with contextlib.suppress(zenoh.ZError, RuntimeError):  # the session is closing: the wait ends with it
            self.svc.session.put(key, b"", attachment=NUDGE, allowed_destination=zenoh.Locality.SESSION_LOCAL)
