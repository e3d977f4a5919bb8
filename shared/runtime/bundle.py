"""Bundles: a process's per-tick messages that are ready together, sent as one zenoh sample.

docs/architecture.md (Bundles). Every sample costs each process it passes (the publisher's put,
the router's routing, each receiver's read, queueing and wake-up) the same work whatever its
size, and the walking loop sent 27 small ones per tick: six legs' behaviours, six commands, six
spike reports, the sim's five measurements... With ``bus.bundle`` (by default in lockstep runs) a
process sends the messages of its nodes' *per-tick* topics (``Topic.per_tick``) that are ready
together as one ``bundle/<process>/<node>[/<node>...]`` sample, the key naming the nodes whose
messages it carries; each item is that message's own JSON, byte for byte, under its topic
suffix. Topics that come on some ticks only (the camera's frames, commands, events) stay samples
of their own, so a frame never travels to the consumers of the joints.

Receivers subscribe to the bundles of the nodes they need, whichever process hosts them
(``carriers``), and decode only the items they consume; the recorder writes each item on its own
channel (the recording is the same as without bundles, and whatever the packing); subscribers
through ``shared.runtime.bus.subscribe`` get bundled and single messages alike. A tool that
subscribes to one key on the wire (``z_sub``) sees per-tick topics in realtime runs
(``phasmid up``), or with ``bus.bundle="never"``.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from typing import Any

import msgspec
import zenoh

from phasmid.shared.runtime.codec import Decoder, Rejection, encode
from phasmid.shared.runtime.run_identity import foreign_run
from phasmid.shared.schema import dataflow
from phasmid.shared.schema import messages as m
from phasmid.shared.schema.keys import Keys
from phasmid.shared.schema.topics import all_topics, topic_for
from phasmid.shared.settings.config import Config

PATTERN = "bundle/**"  # bundle/<process>/<node>[/<node>...]: the nodes whose items it carries
MAX_REMEMBERED = 1024  # item names an unpacker remembers the verdict of (a run has about 30)


def enabled(cfg: Config) -> bool:
    """Whether this run's participants send bundles (``bus.bundle``)."""
    return cfg.bus.bundle == "always" or (cfg.bus.bundle == "lockstep" and cfg.time.mode == "lockstep")


def bundled(keys: Keys, key: str) -> bool:
    """True when a participant sends ``key`` inside its bundle (a per-tick topic)."""
    t = topic_for(keys.suffix(key)) if key.startswith(keys.prefix + "/") else None
    return t is not None and t.per_tick


def carriers(keys: Keys, key_expr: str) -> list[str]:
    """The bundle key expressions whose items may be messages on ``key_expr`` (a full key,
    wildcards allowed): ``bundle/*/**/<node>/**`` for each node that publishes a matching per-tick
    topic (shared/schema/dataflow.py), whichever process hosts it. [] for a key no bundle carries."""
    if not key_expr.startswith(keys.prefix + "/"):
        return []
    wanted = zenoh.KeyExpr(keys.suffix(key_expr))
    df = dataflow.active()
    found = sorted({p for t in all_topics() if t.per_tick and wanted.intersects(zenoh.KeyExpr(t.pattern))
                    for p in df.publishers_of(t.pattern) if df.has(p)})
    return [keys.key(f"bundle/*/**/{n}/**") for n in found]


def nudge_key(carrier: str) -> str:
    """A key of a carrier expression that no process sends on: where an inbox wakes a wait
    blocked on that subscription (shared/runtime/inbox.py)."""
    head, _, node = carrier.removesuffix("/**").rpartition("/")
    return f"{head.removesuffix('/*/**')}/inbox-nudge/{node}"


def pack(tick: int, items: Iterable[tuple[str, bytes]]) -> bytes:
    """A bundle of encoded messages, given as (topic suffix, JSON bytes); ``tick``: the newest of
    their ticks (each item carries its own)."""
    return encode(m.Bundle(tick=tick, items={suffix: msgspec.Raw(data) for suffix, data in items}))


class Unpacker:
    """Opens bundles: validates the bundle, then names each item by its full key.

    An item whose suffix is no declared topic, or is a bundle or a derived topic, is rejected
    (the recorder must not grow a channel for any name a sender makes up); the other items
    still count."""

    def __init__(self, keys: Keys, max_payload: int) -> None:
        self.keys = keys
        self._prefix = keys.prefix + "/"
        self._bundles = keys.prefix + "/bundle/"
        self._decoder = Decoder(m.Bundle, max_payload)
        self._full_key: dict[str, str | None] = {}  # item suffix -> its full key, None: not acceptable

    def items(self, data: bytes, on_reject: Callable[[str, Rejection], None], bundle_key: str
              ) -> list[tuple[str, Any]]:
        """(full key, item JSON as ``msgspec.Raw``) of every acceptable item; what is wrong with the
        bundle or an item goes to ``on_reject(bundle_key, rejection)``."""
        bundle, rejection = self._decoder.decode(data)
        if rejection is not None:
            on_reject(bundle_key, rejection)
            return []
        assert bundle is not None
        out = []
        for suffix, raw in bundle.items.items():
            key = self._full_key.get(suffix, "")
            if key == "":
                key = self._accept(suffix)
            if key is None:
                on_reject(bundle_key, Rejection("a bundle carries only per-tick topics", f"$.items.{suffix}",
                                                suffix))
                continue
            out.append((key, raw))
        return out

    def expand(self, key: str, data: bytes, on_reject: Callable[[str, Rejection], None]) -> list[tuple[str, bytes]]:
        """A sample as (key, payload) pairs: a bundle's items, or the sample itself (for ``**``
        subscribers: the recorder, the view, bus tools)."""
        if not key.startswith(self._bundles):
            return [(key, data)]
        return [(k, bytes(raw)) for k, raw in self.items(data, on_reject, key)]

    def _accept(self, suffix: str) -> str | None:
        t = topic_for(suffix)
        key = self._prefix + suffix if t is not None and t.per_tick else None
        if len(self._full_key) < MAX_REMEMBERED:  # a sender making up names must not grow it for ever
            self._full_key[suffix] = key
        return key


def deliver(sample: zenoh.Sample, unpacker: Unpacker, decoder_for: Callable[[str], Decoder | None],
            on_message: Callable[[str, Any], None], on_reject: Callable[[str, Rejection], None],
            sections: Any = None, run_id: str = "") -> list[str]:
    """Decode the items of one bundle sample that ``decoder_for`` has a decoder for (None: not
    wanted, left undecoded) and hand each message to ``on_message(key, msg)``, bad ones (and a
    bundle of another run than ``run_id``) to ``on_reject``; decoding time charged to
    ``sections`` as ``decode``. Returns the keys handed over."""
    if (foreign := foreign_run(sample, run_id)) is not None:
        on_reject(str(sample.key_expr), foreign)
        return []
    t0 = time.perf_counter()
    messages = []
    for key, raw in unpacker.items(sample.payload.to_bytes(), on_reject, str(sample.key_expr)):
        decoder = decoder_for(key)
        if decoder is None:
            continue
        msg, rejection = decoder.decode(raw)
        if rejection is not None:
            on_reject(key, rejection)
        else:
            messages.append((key, msg))
    if sections is not None:
        sections.add("decode", time.perf_counter() - t0)
    for key, msg in messages:
        on_message(key, msg)
    return [key for key, _msg in messages]
