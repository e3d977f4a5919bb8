"""Bus samples in, Foxglove channel messages out: what ``phasmid view`` does, without a network.

Every key under ``phasmid/<robot>/`` becomes a Foxglove channel of the same name, JSON-encoded
with the JSON Schema the recorder writes for it (so a live view and a recording look the same to
Foxglove and one layout serves both). Payloads are forwarded as they came, never re-encoded.
The ``viz/*`` channels are derived here (shared/recording/visualization.py) from ``sim/joints``,
``sim/pose``, ``sim/world`` and ``log/*``; ``viz/*`` keys found on the bus (a replayed recording)
are not forwarded, since they would duplicate the derived ones.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import msgspec

from phasmid.shared.recording.visualization import SceneDeriver
from phasmid.shared.runtime.codec import Decoder, Rejection
from phasmid.shared.runtime.recent_ticks import RecentTicks
from phasmid.shared.runtime.tick_horizon import TickHorizon, ahead_of_clock
from phasmid.shared.schema import messages as m
from phasmid.shared.schema.keys import ROOT
from phasmid.shared.schema.topics import TOPICS, Topic, topic_for
from phasmid.shared.world import robot as R

# Channels a topic pattern may have beyond those made at start: a sender making up keys
# (control/cmd/<anything>) must not grow the view one channel per key.
MAX_KEYS_PER_TOPIC = 64


class _Tick(msgspec.Struct):  # what the bridge reads of a per-tick payload it does not decode
    tick: int | None = None


# Topics whose payloads the bridge decodes to derive viz/*; all others are forwarded unread.
DERIVED_FROM: tuple[type[m.Message], ...] = (m.JointState, m.BodyPose, m.WorldState, m.LogEvent)


class ChannelLike(Protocol):
    """What the bridge needs of a Foxglove channel (foxglove.Channel has it)."""

    def log(self, msg: bytes, *, log_time: int | None = None) -> None: ...

    def has_sinks(self) -> bool: ...


# (topic, schema name, JSON Schema bytes) -> channel
ChannelFactory = Callable[[str, str, bytes], ChannelLike]


@dataclass
class BridgeCounts:
    """What the bridge did, for ``phasmid status`` and the tests."""

    forwarded: int = 0
    derived: int = 0
    rejected: int = 0
    channels: int = 0
    skipped_viz: int = 0
    duplicates: int = 0  # lockstep re-sends of a (key, tick) already forwarded
    unlisted: int = 0  # samples of keys of no topic, or past a topic's limit of keys: not forwarded
    by_topic: dict[str, int] = field(default_factory=dict)


def known_suffixes(legs: int) -> list[str]:
    """Every concrete topic a run publishes (``legs/*`` for each leg): the view makes their
    channels at start, so a client sees the whole list when it connects (and never subscribes to
    a channel in the instant it is being advertised). ``control/cmd/*`` and ``log/*`` are
    made as their keys appear."""
    out = []
    for t in TOPICS:
        if t.pattern.startswith("legs/*/"):
            out += [t.pattern.replace("*", str(i)) for i in range(legs)]
        elif "*" not in t.pattern:
            out.append(t.pattern)
    return out


def channel_schema(suffix: str) -> tuple[str, bytes]:
    """The schema name and JSON Schema of a topic suffix's channel (an open object for an
    undeclared key, which is forwarded if it is JSON)."""
    t = topic_for(suffix)
    if t is None:
        return "", b""
    return m.schema_name(t.type), json.dumps(m.json_schema(t.type)).encode()


class Bridge:
    """Forwards one robot's bus samples to Foxglove channels and derives the 3D ones."""

    def __init__(self, robot: str, urdf_text: str, make_channel: ChannelFactory, max_payload: int,
                 on_reject: Callable[[str, Rejection], None] = lambda key, why: None,
                 horizon: TickHorizon | None = None) -> None:
        self.prefix = f"{ROOT}/{robot}/"
        self.make_channel = make_channel
        self.deriver = SceneDeriver(urdf_text)
        self.channels: dict[str, ChannelLike] = {}
        self.decoders: dict[str, Decoder | None] = {}
        self.max_payload = max_payload
        self.on_reject = on_reject
        self.encoder = msgspec.json.Encoder()
        self.counts = BridgeCounts()
        self.world: m.SceneUpdate | None = None  # the newest world scene, re-sent to late clients
        self.recent: dict[str, RecentTicks] = {}  # per one-per-tick key: the ticks forwarded lately
        self.horizon = horizon  # the ticks believed (None: every tick is)
        self._keys_per_topic: dict[str, int] = {}  # topic pattern -> keys of it with a channel
        self._tick_of = msgspec.json.Decoder(_Tick)
        for suffix in known_suffixes(R.LEG_COUNT):
            self.channel(suffix)

    def channel(self, suffix: str) -> ChannelLike:
        """The Foxglove channel of a topic suffix, made on first use."""
        ch = self.channels.get(suffix)
        if ch is None:
            name, schema = channel_schema(suffix)
            ch = self.channels[suffix] = self.make_channel(self.prefix + suffix, name, schema)
            self.counts.channels += 1
        return ch

    def _decoder(self, suffix: str) -> Decoder | None:
        if suffix not in self.decoders:
            t = topic_for(suffix)
            self.decoders[suffix] = Decoder(t.type, self.max_payload) if t and t.type in DERIVED_FROM else None
        return self.decoders[suffix]

    def send(self, suffix: str, msg: m.Message, log_time: int) -> None:
        """Log a derived message on its channel."""
        self.channel(suffix).log(self.encoder.encode(msg), log_time=log_time)
        self.counts.derived += 1
        if suffix == "viz/world" and isinstance(msg, m.SceneUpdate):
            self.world = msg

    def offer(self, key: str, data: bytes, log_time: int) -> None:
        """One bus sample: forward it, and derive what it completes."""
        if not key.startswith(self.prefix):
            return
        suffix = key[len(self.prefix):]
        t = topic_for(suffix)
        if t is not None and t.derived:
            self.counts.skipped_viz += 1
            return
        if suffix not in self.channels and not self._new_channel_allowed(t):
            self.counts.unlisted += 1  # a key of no topic, or one too many of its topic: not shown
            return
        dec = self._decoder(suffix)
        msg = None
        if dec is not None:
            msg, rejection = dec.decode(data)
            if msg is None:  # not forwarded either: Foxglove could not parse it against its schema
                self.counts.rejected += 1
                self.on_reject(key, rejection or Rejection("invalid", "", ""))
                return
        one_per_tick = t is not None and t.one_per_tick
        tick = getattr(msg, "tick", None) if msg is not None else self._tick(data) if one_per_tick else None
        if tick is not None and self.horizon is not None and not self.horizon.take(tick):
            self.counts.rejected += 1
            self.on_reject(key, ahead_of_clock(tick, self.horizon))
            return
        if one_per_tick and self._seen(suffix, tick):
            self.counts.duplicates += 1  # a participant re-sent it while waiting: shown once, derived once
            return
        self.channel(suffix).log(data, log_time=log_time)
        self.counts.forwarded += 1
        self.counts.by_topic[suffix] = self.counts.by_topic.get(suffix, 0) + 1
        if msg is not None:
            for out_suffix, out in self.deriver.offer(suffix, msg):
                self.send(out_suffix, out, log_time)

    def _new_channel_allowed(self, t: Topic | None) -> bool:
        """A key of ``t`` may have a channel: it has a topic with fewer than MAX_KEYS_PER_TOPIC of them."""
        if t is None or self._keys_per_topic.get(t.pattern, 0) >= MAX_KEYS_PER_TOPIC:
            return False
        self._keys_per_topic[t.pattern] = self._keys_per_topic.get(t.pattern, 0) + 1
        return True

    def _tick(self, data: bytes) -> int | None:
        try:
            return self._tick_of.decode(data).tick
        except Exception:  # any payload: deep nesting raises RecursionError
            return None

    def _seen(self, suffix: str, tick: int | None) -> bool:
        """True for a (key, tick) forwarded lately (a re-send)."""
        if tick is None:
            return False
        return self.recent.setdefault(suffix, RecentTicks()).seen(tick)

    def set_urdf(self, urdf_text: str, log_time: int) -> None:
        """Draw the robot from this URDF (the sim's) from now on."""
        for suffix, out in self.deriver.set_urdf(urdf_text):
            self.send(suffix, out, log_time)

    def resend_static(self, log_time: int) -> None:
        """The robot's and the world's scenes again, for clients that subscribed after they were sent."""
        self.send("viz/robot", self.deriver.robot(), log_time)
        if self.world is not None:
            self.send("viz/world", self.world, log_time)
