"""One process's lockstep exchange: the inputs its nodes wait for, by tick, and the outputs they send.

docs/architecture.md (Time). An input has a *lag*: at tick k a node needs that input's message
of tick k - lag (nothing when that is negative). Inputs come two ways into one store:
  * from the bus (``external``): queued by zenoh on ring channels and decoded by the thread that
    waits (shared/runtime/inbox.py), inside the bundles of the nodes that publish them or as
    samples of their own;
  * from another node of the same process (``offer``): the message object itself, never
    encoded and decoded on the way.

Outputs go on the bus, per-tick topics in one bundle per (node, tick) (shared/runtime/bundle.py).
While the process waits, its host (shared/runtime/host.py) has the exchange
  * re-publish its outputs of the last few ticks every ``resend_after`` seconds, so a
    process that joined late or restarted finds the ticks it needs (receivers keep the first
    copy of each (key, tick) and drop the rest), and
  * after ``stall_timeout`` publish a ``stall`` log event naming each missing input, its tick
    and the process that should publish it, repeated while the stall lasts.

In realtime mode nobody waits for long: zenoh's thread hands each input over as it comes, and
the host takes the newest message of each.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any

from phasmid.shared.runtime import bundle
from phasmid.shared.runtime.bus import TypedPublisher
from phasmid.shared.runtime.codec import Rejection, encode
from phasmid.shared.runtime.inbox import Inbox, InboxGroup
from phasmid.shared.runtime.service import Service
from phasmid.shared.runtime.tick_horizon import ahead_of_clock, horizon_of
from phasmid.shared.schema import dataflow
from phasmid.shared.schema.topics import topic_for

KEEP_TICKS = 8  # received ticks kept per input


@dataclass(frozen=True)
class Input:
    """An input of a node."""

    key: str
    type: type
    lag: int = 0
    topic: str = ""  # the key below phasmid/<robot>/, as the node sees it (its step's inputs)
    publisher: str = ""  # who should publish it; default: from the dataflow
    conditional: bool = False  # waited for only on the ticks its node wants it (TickNode.wants)


def node_inputs(keys: Any, node: str, **expand: Any) -> list[Input]:
    """The lockstep inputs the dataflow declares for ``node`` (``legs=``, ``sources=`` as in
    ``dataflow.inputs``)."""
    return [Input(key, t, lag, keys.suffix(key), publisher, conditional)
            for key, t, lag, publisher, conditional in dataflow.active().inputs(node, keys, **expand)]


def resend_ticks() -> int:
    """Ticks of outputs kept for re-sending: a stuck consumer lets its publisher run at most this
    many ticks ahead (the dataflow's loop lag), so what it waits for is always among them. The
    one-tick lags between neighbouring layers are too few for a consumer at the far end of the loop
    (braitenberg waiting for the sim's tick k while the sim has published up to k + 4)."""
    return max(1, dataflow.active().loop_lag())


@dataclass
class _Received:
    by_tick: dict[int, Any] = field(default_factory=dict)
    newest: int = -1
    duplicates: int = 0


class Exchange:
    """A process's lockstep inputs (bus and in-process) and outputs."""

    def __init__(self, svc: Service, external: list[Input], internal: list[str]) -> None:
        """``external``: the inputs that come over the bus; ``internal``: the keys this process's
        own nodes publish for each other."""
        self.svc = svc
        self.mode = svc.config.time.mode
        self.external = external
        self._cond = threading.Condition()
        self._received: dict[str, _Received] = {i.key: _Received() for i in external}
        self._received.update({k: _Received() for k in internal})
        self._external_keys = {i.key for i in external}
        self._publishers: dict[str, TypedPublisher] = {}  # by key: outputs of their own, and bundles
        self._bundled: dict[tuple[str, str], bool] = {}  # (node, output key) -> sent inside a bundle
        self._nodes: list[str] = []  # this process's nodes with outputs, in their order
        self._lockstep: dict[str, bool] = {}  # an output of its own key: one per tick, re-sent while waiting
        self._outbox: list[tuple[int, str, str, bytes]] = []  # (tick, node, key, payload)
        self._encode = 0.0  # encoding time of the queued messages (charged at the flush)
        # lockstep outputs sent, kept for re-sending: (tick, publisher, payload)
        self._sent: deque[tuple[int, TypedPublisher, bytes]] = deque()
        self.stalls = 0
        self._resend_ticks = resend_ticks()
        self.horizon = horizon_of(svc.config)
        self._skip = len(svc.keys.prefix) + 1
        prefix = svc.keys.prefix + "/"
        self._publisher_of: dict[str, str] = {}
        groups: dict[str, list[Input]] = {}
        carried: dict[str, list[Input]] = {}  # bundle key expression -> the inputs its bundles carry
        for i in external:
            t = topic_for(i.key[len(prefix):]) if i.key.startswith(prefix) else None
            self._publisher_of[i.key] = i.publisher or (", ".join(dataflow.active().publishers_of(t.pattern)) if t
                                                        else "unknown")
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
        if external and self.mode == "lockstep":
            self._inbox = Inbox(svc, subscriptions, self._on_input)
        elif external:
            for g in subscriptions:
                if g.bundle:
                    svc.subscribe_bundles(g.subscription, dict(g.keys), self._on_input)
                else:
                    svc.subscribe(g.subscription, g.keys[0][1], self._on_input, bundles=False)

    # --- inputs ------------------------------------------------------------------------------

    def _on_input(self, key: str, msg: Any) -> None:
        if key not in self._external_keys:
            return  # a key of the same pattern no node here needs (another leg), or one made here
        tick = msg.tick
        if tick is None:  # a lockstep input must say which tick it belongs to
            self.svc.reject(key, Rejection("a lockstep input without a tick", "$.tick"))
            return
        if not self.horizon.take(tick):
            self.svc.reject(key, ahead_of_clock(tick, self.horizon))
            return
        self.svc.inputs.taken(key)
        self._store(key, tick, msg, notify=self._inbox is None)

    def offer(self, key: str, tick: int, msg: Any) -> None:
        """A message one node of this process hands another (no bus, no decoding)."""
        if key in self._received:
            self._store(key, tick, msg, notify=False)

    def _store(self, key: str, tick: int, msg: Any, notify: bool) -> None:
        with self._cond:
            rec = self._received[key]
            if tick in rec.by_tick or tick < rec.newest - KEEP_TICKS:
                rec.duplicates += 1
                return
            rec.by_tick[tick] = msg
            if tick > rec.newest:
                rec.newest = tick
                while len(rec.by_tick) > KEEP_TICKS + 1:  # ticks come in order: the first is the oldest
                    oldest = next(iter(rec.by_tick))
                    if oldest >= tick - KEEP_TICKS:
                        break
                    del rec.by_tick[oldest]
            if notify:
                self._cond.notify_all()

    def has(self, key: str, tick: int) -> bool:
        """Whether the message of ``tick`` on ``key`` is here."""
        return tick in self._received[key].by_tick

    def get(self, key: str, tick: int) -> Any:
        """The message of ``tick`` on ``key`` (None if it is not here)."""
        return self._received[key].by_tick.get(tick)

    def newest(self, key: str) -> int:
        """The newest tick received on ``key`` (-1: none yet)."""
        return self._received[key].newest

    def latest(self, key: str) -> Any:
        """The newest message on ``key`` (None: none yet)."""
        rec = self._received[key]
        return rec.by_tick.get(rec.newest) if rec.newest >= 0 else None

    def received_ticks(self, key: str) -> list[int]:
        """The ticks kept for ``key``."""
        with self._cond:
            return list(self._received[key].by_tick)

    def is_external(self, key: str) -> bool:
        """Whether ``key`` comes over the bus (not from a node of this process)."""
        return key in self._external_keys

    def drain(self) -> None:
        """Take in what the bus brought (lockstep: decode the queued samples)."""
        if self._inbox is not None:
            self._inbox.drain()

    def block(self, key: str) -> None:
        """Lockstep: wait for the next sample on ``key``'s subscription (at most about 0.1 s)."""
        if self._inbox is not None:
            self._inbox.block(key)
        else:
            self.wait(0.1)

    def wait(self, timeout: float) -> None:
        """Realtime: sleep until an input comes or ``timeout`` s passed."""
        with self._cond:
            self._cond.wait(max(0.0, timeout))

    def report_stall(self, tick: int, missing: list[tuple[Input, int]], waited: float, node: str) -> None:
        """A ``stall`` log event naming each missing input, its tick and who should send it."""
        self.stalls += 1
        names = ", ".join(f"{i.key} (tick {t}) from {self._publisher_of.get(i.key, 'unknown')}" for i, t in missing)
        publishers = sorted({self._publisher_of.get(i.key, "unknown") for i, _ in missing})
        self.svc.log("warning", "stall", f"waited {waited:.1f} s at tick {tick} for {names}",
                     key=missing[0][0].key, value=",".join(publishers), tick=tick, node=node)

    def duplicates(self) -> int:
        """Copies of already-received (key, tick) pairs that were dropped."""
        with self._cond:
            return sum(r.duplicates for r in self._received.values())

    # --- outputs -------------------------------------------------------------------------------

    def output(self, node: str, key: str) -> None:
        """Declare an output of ``node`` (the dataflow's node name): per-tick topics go in this
        process's bundles, the others on their own key."""
        if (node, key) in self._bundled:
            return
        bundled = bundle.enabled(self.svc.config) and bundle.bundled(self.svc.keys, key)
        self._bundled[(node, key)] = bundled
        if node not in self._nodes:
            self._nodes.append(node)
        if not bundled:
            self._publisher(key)
            t = topic_for(key[self._skip:])
            self._lockstep[key] = t is not None and t.one_per_tick  # kept for re-sending
        self.svc.status.setdefault("lockstep", {"inputs": [], "outputs": []})["outputs"].append(key)

    def _publisher(self, key: str) -> TypedPublisher:
        pub = self._publishers.get(key)
        if pub is None:
            pub = self._publishers[key] = self.svc.publisher(key)
        return pub

    def publish(self, node: str, tick: int, key: str, msg: Any) -> None:
        """Queue ``node``'s message of ``tick`` on ``key``; ``flush`` sends it.

        Sending messages back to back matters here: the first put after a pause costs
        ~20-80 µs (a loopback TCP write that wakes the receiver), the ones right after it ~1 µs
        because zenoh batches them (measured: 18.7, 2.1, 1.1, 1.0 µs for four puts)."""
        t0 = time.perf_counter()
        if (node, key) not in self._bundled:
            self.output(node, key)
        self.horizon.note(tick)
        self._outbox.append((tick, node, key, encode(msg)))
        self._encode += time.perf_counter() - t0

    def flush(self) -> None:
        """Send the queued messages in one burst: the bundled ones as one bundle, on
        ``bundle/<process>/<its nodes>`` (a receiver subscribes to the bundles of the nodes it
        needs, whichever process hosts them), the others on their own keys; keep the lockstep
        ones for re-sending."""
        if not self._outbox:
            return
        t0 = time.perf_counter()
        # a bundle carries each key once: a node that ran two ticks in this burst (control ahead
        # of patterns) starts a second one
        packs: list[tuple[dict[str, bytes], set[str], list[int]]] = []
        out: list[tuple[int, TypedPublisher, bytes, bool]] = []
        for tick, node, key, data in self._outbox:
            if self._bundled[(node, key)]:
                suffix = key[self._skip:]
                if not packs or suffix in packs[-1][0]:
                    packs.append(({}, set(), []))
                items, nodes, ticks = packs[-1]
                items[suffix] = data
                nodes.add(node)
                ticks.append(tick)
            else:
                out.append((tick, self._publishers[key], data, self._lockstep[key]))
        bundles = []
        for items, nodes, ticks in packs:
            where = self.svc.keys.bundle(self.svc.name, [n for n in self._nodes if n in nodes])
            bundles.append((max(ticks), self._publisher(where), bundle.pack(max(ticks), items.items()), True))
        out = bundles + out
        newest = max((tick for tick, *_rest in out), default=-1)
        self._outbox.clear()
        t1 = time.perf_counter()
        for _tick, pub, data, _keep in out:
            pub.put_bytes(data)
        t2 = time.perf_counter()
        self.svc.sections.add("encode", self._encode + t1 - t0)
        self.svc.sections.add("zenoh", t2 - t1)
        self._encode = 0.0
        for tick, pub, data, keep in out:
            if keep:
                self._sent.append((tick, pub, data))
        while self._sent and self._sent[0][0] < newest - self._resend_ticks:
            self._sent.popleft()

    def resend(self) -> None:
        """Re-publish the lockstep outputs of the last few ticks (receivers drop duplicates)."""
        for _tick, pub, data in list(self._sent):
            pub.put_bytes(data)
