"""Lockstep participation: per tick, wait for the declared inputs, then publish one output per topic.

docs/architecture.md (Time). A participant declares each input with a *lag*: at tick k it needs that input's
message of tick k - lag (nothing when that is negative). ``wait(k)`` blocks until all of them
are there. While it waits it
  * re-publishes its own outputs of the last few ticks every ``resend_after`` seconds, so a
    participant that joined late or restarted finds the ticks it needs (receivers keep the first
    copy of each (key, tick) and drop the rest), and
  * after ``stall_timeout`` publishes a ``stall`` log event naming each missing input, its tick
    and the process that should publish it, and repeats that while the stall lasts.

In realtime mode nobody waits: ``wait`` returns the newest message of each input at once and
counts the inputs that were late for their tick.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

from phasmid.shared.runtime import bundle
from phasmid.shared.runtime.bus import TypedPublisher
from phasmid.shared.runtime.codec import encode
from phasmid.shared.runtime.inbox import Inbox, InboxGroup
from phasmid.shared.runtime.service import Service
from phasmid.shared.schema import dataflow
from phasmid.shared.schema.topics import topic_for

# Ticks of outputs kept for re-sending: a stuck consumer lets its publisher run at most this many
# ticks ahead (dataflow.loop_lag), so what it waits for is always among them. Three, the one-tick
# lags between neighbouring layers, is too few for a consumer at the far end of the loop
# (braitenberg waiting for the sim's tick k while the sim has published up to k + 4).
RESEND_TICKS = dataflow.loop_lag()
KEEP_TICKS = 8  # received ticks kept per input
REALTIME_GRACE = 0.5  # of a control tick: how long a realtime step waits for its other unlagged inputs


@dataclass(frozen=True)
class Input:
    """An input of a lockstep participant."""

    key: str
    type: type
    lag: int = 0
    publisher: str = ""  # who should publish it; default: from the topic table


def node_inputs(svc: Service, node: str, **expand: Any) -> list[Input]:
    """The lockstep inputs the dataflow declares for ``node`` (``legs=``, ``sources=``,
    ``participant=`` as in ``dataflow.inputs``)."""
    return [Input(key, t, lag, publisher) for key, t, lag, publisher in dataflow.inputs(node, svc.keys, **expand)]


@dataclass
class _Received:
    by_tick: dict[int, Any] = field(default_factory=dict)
    newest: int = -1
    duplicates: int = 0


class Participant:
    """One process's place in the lockstep dataflow."""

    def __init__(self, svc: Service, inputs: list[Input], node: str) -> None:
        self.svc = svc
        self.inputs = inputs
        self.node = node  # its node in the dataflow: its bundles go on bundle/<node>/<process>
        self.mode = svc.config.time.mode
        self.stall_timeout = svc.config.time.stall_timeout
        self.resend_after = svc.config.time.resend_after
        self._cond = threading.Condition()
        self._received: dict[str, _Received] = {i.key: _Received() for i in inputs}
        self._outputs: dict[str, TypedPublisher] = {}
        self._bundled: set[str] = set()  # output keys sent inside this participant's bundle
        self._bundle_pub: TypedPublisher | None = None
        self._sent: deque[tuple[int, TypedPublisher, bytes]] = deque()
        self._outbox: list[tuple[int, str, bytes]] = []
        self._waiting_for: int | None = None
        self._lag = {i.key: i.lag for i in inputs}
        self._need: set[str] = set()  # the keys still missing for the tick waited for
        self._next_tick: int | None = None
        self.late_inputs = 0
        self.stalls = 0
        self._counted_first = False
        prefix = svc.keys.prefix + "/"
        self._publisher_of = {}
        groups: dict[str, list[Input]] = {}
        carried: dict[str, list[Input]] = {}  # bundle key expression -> the inputs its bundles carry
        for i in inputs:
            t = topic_for(i.key[len(prefix):]) if i.key.startswith(prefix) else None
            self._publisher_of[i.key] = i.publisher or (", ".join(dataflow.publishers_of(t.pattern)) if t else "unknown")
            groups.setdefault(svc.keys.key(t.pattern) if t else i.key, []).append(i)
            for c in bundle.carriers(svc.keys, i.key) if bundle.bundled(svc.keys, i.key) else []:
                carried.setdefault(c, []).append(i)
        # One subscriber per topic pattern, not per key: six legs' behaviours on one wildcard
        # cost one subscription; and one per node whose bundles carry inputs. The bundles come
        # first where the run sends them, so a wait blocks on them before anything came.
        plain = [InboxGroup(key if len(group) > 1 else group[0].key, tuple((i.key, i.type) for i in group))
                 for key, group in groups.items()]
        bundles = [InboxGroup(c, tuple((i.key, i.type) for i in group), bundle=True) for c, group in carried.items()]
        subscriptions = bundles + plain if bundle.enabled(svc.config) else plain + bundles
        # In lockstep the waiting thread takes its inputs from ring channels itself
        # (shared/runtime/inbox.py); in realtime zenoh's thread hands each one over.
        self._inbox: Inbox | None = None
        if self.mode == "lockstep":
            self._inbox = Inbox(svc, subscriptions, self._on_input)
        else:
            for g in subscriptions:
                if g.bundle:
                    svc.subscribe_bundles(g.subscription, dict(g.keys), self._on_input)
                else:
                    svc.subscribe(g.subscription, g.keys[0][1], self._on_input, bundles=False)
        # This process's place in the dataflow, on its status queryable: `phasmid replay --check`
        # reads it to feed a service its recorded inputs and compare its outputs.
        # (a process with two participants, such as braitenberg's clock and camera, shows both)
        flow = svc.status.setdefault("lockstep", {"inputs": [], "outputs": []})
        flow["inputs"] += [{"key": i.key, "lag": i.lag} for i in inputs]

    # --- inputs ------------------------------------------------------------------------------

    def _on_input(self, key: str, msg: Any) -> None:
        if key not in self._received:
            return  # a key of the same pattern this participant does not need (another leg)
        tick = msg.tick
        if tick is None:  # a lockstep input must say which tick it belongs to
            self.svc.log("warning", "rejected_input", f"dropped a message without a tick on {key}", key=key, path="$.tick")
            return
        with self._cond:
            rec = self._received[key]
            if tick in rec.by_tick or tick < rec.newest - KEEP_TICKS:
                rec.duplicates += 1
                return
            rec.by_tick[tick] = msg
            if tick > rec.newest:
                rec.newest = tick
            for old in [t for t in rec.by_tick if t < rec.newest - KEEP_TICKS]:
                del rec.by_tick[old]
            # Wake the waiting thread only once its tick is complete: six legs' messages would
            # otherwise cost six wake-ups (and GIL hand-offs) for one useful one.
            if self._waiting_for is None:
                self._cond.notify_all()
            elif key in self._need and tick == self._waiting_for - self._lag[key]:
                self._need.discard(key)
                if not self._need:
                    self._cond.notify_all()

    def _missing(self, tick: int) -> list[tuple[Input, int]]:
        out = []
        for i in self.inputs:
            t = tick - i.lag
            if t >= 0 and t not in self._received[i.key].by_tick:
                out.append((i, t))
        return out

    def _collect(self, tick: int) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for i in self.inputs:
            t = tick - i.lag
            out[i.key] = self._received[i.key].by_tick.get(t) if t >= 0 else None
        return out

    def wait(self, tick: int, deadline: float | None = None) -> dict[str, Any] | None:
        """The inputs for ``tick`` (None for inputs whose tick would be negative).

        Lockstep: blocks until every input is there; returns None when the service stops.
        Realtime: each input's newest message, at once, or once all of them reached ``tick`` or
        the monotonic clock reached ``deadline``, whichever comes first.
        """
        self.flush()
        if self.mode == "realtime":
            if deadline is not None:
                with self._cond:
                    while (missing := self._missing(tick)) and not self.svc.stopping:
                        left = deadline - time.monotonic()
                        if left <= 0:
                            break
                        self._wait_for(tick, missing, left)
            return self._latest(tick)
        t0 = time.perf_counter()
        try:
            return self._wait_lockstep(tick)
        finally:
            self.svc.sections.add("waiting", time.perf_counter() - t0)

    def _wait_lockstep(self, tick: int) -> dict[str, Any] | None:
        assert self._inbox is not None
        start = time.monotonic()
        next_resend = start + self.resend_after
        next_stall = start + self.stall_timeout
        while True:
            self._inbox.drain()
            with self._cond:
                missing = self._missing(tick)
                if not missing:
                    return self._collect(tick)
            if self.svc.stopping:
                return None
            now = time.monotonic()
            if min(next_resend, next_stall) > now:
                self._inbox.block(missing[0][0].key)  # woken at least every NUDGE_AFTER s
                continue
            if now >= next_resend:
                self.resend()
                next_resend = now + self.resend_after
            if now >= next_stall:
                self._report_stall(tick, missing, now - start)
                next_stall = now + self.stall_timeout

    def _wait_for(self, tick: int, missing: list[tuple[Input, int]], timeout: float) -> None:
        """Sleep (holding ``_cond``) until the inputs missing for ``tick`` have come or ``timeout`` passed."""
        self._waiting_for, self._need = tick, {i.key for i, _t in missing}
        self._cond.wait(timeout)
        self._waiting_for = None

    def _latest(self, tick: int) -> dict[str, Any]:
        out: dict[str, Any] = {}
        with self._cond:
            for i in self.inputs:
                rec = self._received[i.key]
                want = tick - i.lag
                if want >= 0 and rec.newest < want:
                    self.late_inputs += 1
                out[i.key] = rec.by_tick.get(rec.newest) if rec.newest >= 0 else None
        return out

    def _report_stall(self, tick: int, missing: list[tuple[Input, int]], waited: float) -> None:
        self.stalls += 1
        names = ", ".join(f"{i.key} (tick {t}) from {self._publisher_of[i.key]}" for i, t in missing)
        publishers = sorted({self._publisher_of[i.key] for i, _ in missing})
        self.svc.log("warning", "stall", f"waited {waited:.1f} s at tick {tick} for {names}",
                     key=missing[0][0].key, value=",".join(publishers), tick=tick)

    # --- ticks for followers -------------------------------------------------------------------

    def first_tick(self) -> int | None:
        """For a participant that follows the sim: block until an input arrives and return the
        tick this participant starts at. None when stopping.

        A run starts at tick 0, where lagged inputs do not exist yet. Joining a run later (or
        after a restart), the oldest tick received plus the largest lag is the first one whose
        inputs can all be there (the others re-send their last few ticks)."""
        triggers = [i for i in self.inputs if i.lag == 0] or self.inputs
        max_lag = max(i.lag for i in self.inputs)
        while not self.svc.stopping:
            if self._inbox is not None:
                self._inbox.drain()
            with self._cond:
                ticks = [t for i in triggers for t in self._received[i.key].by_tick]
                if ticks:
                    oldest = min(ticks)
                    return 0 if oldest == 0 else oldest + max_lag
                if self._inbox is None:
                    self._cond.wait(0.1)
                    continue
            self._inbox.block(triggers[0].key)
        return None

    def ticks(self) -> Iterator[tuple[int, dict[str, Any]]]:
        """Consecutive ticks with their inputs, from the first one seen, until the service stops.

        In realtime mode a participant that falls behind skips to the newest tick.
        """
        tick = self.first_tick()
        if tick is None:
            return
        while not self.svc.stopping:
            if self.mode == "realtime":
                tick = self._wait_newer(tick)
                if tick is None:
                    return
                yield tick, self._latest(tick)
                self._count_tick()
                tick += 1
                continue
            inputs = self.wait(tick)
            if inputs is None:
                return
            yield tick, inputs
            self._count_tick()
            tick += 1

    def _count_tick(self) -> None:
        """One more tick for the time sections; the first one (start-up) is not counted."""
        if self._counted_first:
            self.svc.sections.ticks += 1
        else:
            self.svc.sections.restart()
            self._counted_first = True

    def _wait_newer(self, tick: int) -> int | None:
        """Realtime: the newest tick once every unlagged input reached ``tick``, or once one did
        and ``REALTIME_GRACE`` of a tick passed (a slow publisher must not stop the loop; its
        last message stands in). Never before every unlagged input arrived at least once: the
        messages of one burst reach their callbacks one by one, and a step must not start with
        the first while the second has never been seen."""
        self.flush()
        triggers = [i for i in self.inputs if i.lag == 0] or self.inputs
        grace = REALTIME_GRACE * self.svc.config.time.control_dt
        grace_end: float | None = None
        with self._cond:
            while not self.svc.stopping:
                newest = [self._received[i.key].newest for i in triggers]
                if min(newest) >= tick:
                    return max(newest)
                if max(newest) >= tick and min(newest) >= 0:
                    now = time.monotonic()
                    grace_end = grace_end or now + grace
                    if now >= grace_end:
                        return max(newest)
                    self._cond.wait(grace_end - now)
                    continue
                self._cond.wait(0.1)
        return None

    # --- outputs -------------------------------------------------------------------------------

    def output(self, key: str) -> None:
        """Declare an output key (one message per tick; per-tick topics go in the bundle)."""
        if bundle.enabled(self.svc.config) and bundle.bundled(self.svc.keys, key):
            self._bundled.add(key)
            if self._bundle_pub is None:
                self._bundle_pub = self.svc.publisher(self.svc.keys.bundle(self.node, self.svc.name))
        else:
            self._outputs[key] = self.svc.publisher(key)
        self.svc.status["lockstep"]["outputs"].append(key)

    def publish(self, tick: int, key: str, msg: Any) -> None:
        """Queue this tick's message on ``key``; ``flush`` (or the next ``wait``) sends it.

        Sending a tick's messages back to back matters here: the first put after a pause costs
        ~20-80 µs (a loopback TCP write that wakes the receiver), the ones right after it ~1 µs
        because zenoh batches them (measured: 18.7, 2.1, 1.1, 1.0 µs for four puts)."""
        t0 = time.perf_counter()
        self._outbox.append((tick, key, encode(msg)))
        self.svc.sections.add("encode", time.perf_counter() - t0)

    def flush(self) -> None:
        """Send the queued messages in one burst (the bundled ones as one bundle per tick) and
        keep them for re-sending."""
        if not self._outbox:
            return
        t0 = time.perf_counter()
        bundles: dict[int, list[tuple[str, bytes]]] = {}
        plain: list[tuple[int, TypedPublisher, bytes]] = []
        skip = len(self.svc.keys.prefix) + 1
        for tick, key, data in self._outbox:
            if key in self._bundled:
                bundles.setdefault(tick, []).append((key[skip:], data))
            else:
                plain.append((tick, self._outputs[key], data))
        sent = [(tick, self._bundle_pub, bundle.pack(tick, items)) for tick, items in bundles.items()]
        t1 = time.perf_counter()
        for _tick, pub, data in sent + plain:
            pub.put_bytes(data)  # type: ignore[union-attr]
        t2 = time.perf_counter()
        self.svc.sections.add("encode", t1 - t0)
        self.svc.sections.add("zenoh", t2 - t1)
        self._sent.extend(sent + plain)  # type: ignore[arg-type]
        newest = self._outbox[-1][0]
        self._outbox.clear()
        while self._sent and self._sent[0][0] < newest - RESEND_TICKS + 1:
            self._sent.popleft()

    def resend(self) -> None:
        """Re-publish the outputs of the last few ticks (receivers drop duplicates)."""
        for _tick, pub, data in list(self._sent):
            pub.put_bytes(data)

    def duplicates(self) -> int:
        """Copies of already-received (key, tick) pairs that were dropped."""
        with self._cond:
            return sum(r.duplicates for r in self._received.values())
