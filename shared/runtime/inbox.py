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

from phasmid.shared.runtime import bundle
from phasmid.shared.runtime.bundle import Unpacker
from phasmid.shared.runtime.bus import NUDGE, deliver, is_nudge
from phasmid.shared.runtime.codec import Decoder
from phasmid.shared.runtime.service import Service

NUDGE_AFTER = 0.1  # s a blocked wait goes without a look at stopping, re-sends and stalls
# Samples queued per subscription; a ring drops the oldest when full, so a participant that is not
# waiting (the sim before its first tick, braitenberg's camera between frames) never blocks
# zenoh's thread. A tick brings at most six per subscription; receivers keep 8 ticks.
RING_CAPACITY = 512


@dataclass(frozen=True)
class InboxGroup:
    """One subscription of an inbox: its key expression and the input keys it covers with their
    message types; ``bundle``: it receives bundles (shared/runtime/bundle.py) whose items are those keys."""

    subscription: str
    keys: tuple[tuple[str, type], ...]
    bundle: bool = False


@dataclass
class _Channel:
    subscriber: Any
    nudge_key: str  # a key of this subscription (not a wildcard) to wake a wait blocked on it
    decoder: Decoder | None  # a plain subscription's (all its keys share the type)
    items: dict[str, Decoder]  # a bundle subscription's, by item key


class Inbox:
    """A participant's lockstep inputs on ring channels, handed to ``on_message(key, msg)`` by
    the thread that calls ``drain`` or ``block``.

    An input may come on more than one subscription (in its publisher's bundle, or as a sample of
    its own from a tool that feeds recorded inputs: ``phasmid replay --check``); ``block`` waits on
    the subscription the key came on last, the first one given before anything came."""

    def __init__(self, svc: Service, groups: list[InboxGroup], on_message: Callable[[str, Any], None]) -> None:
        self.svc = svc
        self._on_message = svc.guarded(on_message)
        self._unpacker = Unpacker(svc.keys, svc.config.bus.max_payload)
        self._channels: list[_Channel] = []
        self._channel_of: dict[str, int] = {}
        limit = svc.config.bus.max_payload
        for g in groups:
            sub = svc.raw_subscribe(g.subscription, zenoh.handlers.RingChannel(RING_CAPACITY))
            if g.bundle:
                channel = _Channel(sub, bundle.nudge_key(g.subscription), None,
                                   {key: Decoder(t, limit) for key, t in g.keys})
            else:
                channel = _Channel(sub, g.keys[0][0], Decoder(g.keys[0][1], limit), {})
            self._channels.append(channel)
            for key, _t in g.keys:
                self._channel_of.setdefault(key, len(self._channels) - 1)
        self._blocked: tuple[float, str] | None = None  # (since, key) while a thread blocks
        self._watchdog = threading.Thread(target=self._watch, name="inbox-watchdog", daemon=True)
        self._watchdog.start()

    def drain(self) -> None:
        """Hand every queued message to ``on_message``."""
        for index, channel in enumerate(self._channels):
            while (sample := self._take(channel.subscriber, block=False)) is not None:
                self._handle(sample, index)

    def block(self, key: str) -> None:
        """Wait for the next sample on ``key``'s subscription (at most about ``NUDGE_AFTER`` s,
        less at stop) and hand it over; the caller drains the rest."""
        index = self._channel_of[key]
        self._blocked = (time.monotonic(), self._channels[index].nudge_key)
        try:
            sample = self._take(self._channels[index].subscriber, block=True)
        finally:
            self._blocked = None
        if sample is not None:
            self._handle(sample, index)

    @staticmethod
    def _take(sub: Any, block: bool) -> zenoh.Sample | None:
        try:
            return sub.recv() if block else sub.try_recv()
        except zenoh.ZError:  # undeclared at the service's exit
            return None

    def _handle(self, sample: zenoh.Sample, index: int) -> None:
        if is_nudge(sample):
            return
        channel = self._channels[index]
        if channel.decoder is not None:
            deliver(sample, channel.decoder, self._on_message, self.svc.reject, self.svc.sections, self.svc.config.run.id)
            key = str(sample.key_expr)
            if key in self._channel_of:  # an input of this inbox (a wildcard also brings others' keys)
                self._channel_of[key] = index
        else:
            for key in bundle.deliver(sample, self._unpacker, channel.items.get, self._on_message, self.svc.reject,
                                      self.svc.sections, self.svc.config.run.id):
                self._channel_of[key] = index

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
