"""An MCAP recording of a phasmid bus: one channel per key, one JSON Schema per message type.

Payloads are written exactly as they came over the wire (JSON by msgspec): the recorder never
re-encodes. Each payload is validated against its topic's type first; an invalid one is not
written to the typed channel (Foxglove could not parse it) but reported through ``on_reject``.
Per-tick topics are checked for duplicates (lockstep re-sends) and tick gaps.

The per-tick ``viz/*`` channels (transforms and joints by name) are derived from ``sim/joints``
and ``sim/pose`` when the segment closes (``viz_at = "close"``, the default), so the run's loop
pays only for keeping them: their sources are kept as they came (at most ``viz_keep_bytes``;
past that the kept ones are derived at once) and derived in order at ``finish``, each stamped and
timed like its source, giving the same messages as deriving them live (``viz_at = "live"``).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import IO, Any

import msgspec
from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap.writer import CompressionType, Writer

from phasmid.shared.recording.visualization import SceneDeriver
from phasmid.shared.runtime.codec import Decoder, Rejection, decode_untyped
from phasmid.shared.runtime.recent_ticks import RecentTicks
from phasmid.shared.runtime.tick_horizon import TickHorizon, ahead_of_clock
from phasmid.shared.schema import dataflow
from phasmid.shared.schema import messages as m
from phasmid.shared.schema.keys import ROOT, Keys
from phasmid.shared.schema.topics import topic_for

_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
VIZ_SOURCES = ("sim/joints", "sim/pose")  # what the per-tick viz/* channels are derived from


@dataclass
class ChannelStats:
    """What one channel received."""

    channel_id: int
    per_tick: bool  # exactly one message per tick: gaps are counted
    one_per_tick: bool = False  # at most one per tick: a second copy is a re-send, dropped
    type: type[m.Message] | None = None  # the topic's message type; None for an undeclared key
    count: int = 0
    first_tick: int | None = None
    last_tick: int | None = None
    missing_ticks: int = 0
    gaps: list[tuple[int, int]] = field(default_factory=list)  # (first missing, last missing), first 20
    duplicates: int = 0
    rejected: int = 0
    recent: RecentTicks = field(default_factory=RecentTicks)

    def see_tick(self, tick: int) -> bool:
        """Account for a tick; False if it is a re-sent copy to drop (one-per-tick channels only:
        others, such as log events, may carry several messages of one tick)."""
        if self.one_per_tick and self.recent.seen(tick):
            self.duplicates += 1
            return False
        if self.first_tick is None:
            self.first_tick = tick
        if self.per_tick and self.last_tick is not None and tick > self.last_tick + 1:
            self.missing_ticks += tick - self.last_tick - 1
            if len(self.gaps) < 20:
                self.gaps.append((self.last_tick + 1, tick - 1))
        if self.last_tick is None or tick > self.last_tick:
            self.last_tick = tick
        return True


class Recording:
    """Writes one MCAP file; call ``add`` per received sample, ``finish`` at the end."""

    def __init__(self, stream: IO[bytes], robot: str, *, compression: str = "zstd", chunk_size: int = 256 * 1024,
                 max_payload: int = 4_000_000, on_reject: Callable[[str, Rejection], None] | None = None,
                 viz: SceneDeriver | None = None, horizon: TickHorizon | None = None,
                 max_keys_per_topic: int = 64, viz_at: str = "close", viz_keep_bytes: int = 32_000_000) -> None:
        self.stream = stream
        self.prefix = f"{ROOT}/{robot}/"
        self.writer = Writer(stream, chunk_size=chunk_size, compression=_COMPRESSION[compression])
        self.writer.start(profile="", library="phasmid-recorder")
        self.max_payload = max_payload
        self.on_reject = on_reject or (lambda key, r: None)
        self.channels: dict[str, ChannelStats] = {}
        self._schemas: dict[str, int] = {}
        self._decoders: dict[type, Decoder] = {}
        self.last_stamp_ns = 0
        self.started = time.time()
        self.messages = 0
        self.viz = viz  # derives the viz/* channels from what is recorded (None: not recorded)
        self.viz_later = viz_at == "close"  # the per-tick viz/* derived at finish, not as their sources come
        self.viz_keep_bytes = viz_keep_bytes
        self._viz_kept: list[tuple[str, bytes, int, int]] = []  # (suffix, payload, receive_ns, publish_ns)
        self._viz_kept_bytes = 0
        self.horizon = horizon  # the ticks believed (None: every tick is)
        self.lost: dict[str, int] = {}  # per key, messages not recorded (the disk behind or failed)
        self.max_keys_per_topic = max_keys_per_topic
        self._keys_per_topic: dict[str, int] = {}  # topic pattern -> keys of it with a channel
        self._unlisted_key = Keys(robot).recording_unlisted
        self._encoder = msgspec.json.Encoder()
        if viz is not None:
            self._write_derived([("viz/robot", viz.robot())], time.time_ns())

    def _schema_id(self, t: type[m.Message]) -> int:
        name = m.schema_name(t)
        if name not in self._schemas:
            self._schemas[name] = self.writer.register_schema(
                name=name, encoding=SchemaEncoding.JSONSchema, data=json.dumps(m.json_schema(t)).encode())
        return self._schemas[name]

    def _channel(self, key: str) -> ChannelStats:
        stats = self.channels.get(key)
        if stats is None:  # the topic is looked up once per channel, not per message
            topic = topic_for(key[len(self.prefix):]) if key.startswith(self.prefix) else None
            schema_id = self._schema_id(topic.type) if topic else 0
            cid = self.writer.register_channel(topic=key, message_encoding=MessageEncoding.JSON, schema_id=schema_id,
                                               metadata={"publisher": dataflow.active().publisher_text(topic) if topic
                                                         else "unknown"})
            stats = ChannelStats(channel_id=cid, per_tick=bool(topic and topic.per_tick),
                                 one_per_tick=bool(topic and topic.one_per_tick), type=topic.type if topic else None)
            self.channels[key] = stats
        return stats

    def _decoder(self, t: type) -> Decoder:
        if t not in self._decoders:
            self._decoders[t] = Decoder(t, self.max_payload)
        return self._decoders[t]

    def _listed(self, key: str) -> bool:
        """Whether ``key`` has (or gets) a channel of its own: a key of a topic, while its topic
        has fewer than ``max_keys_per_topic`` channels. Keys past that are not remembered one by
        one: they cost a topic lookup each time, never memory."""
        if key in self.channels:
            return True
        topic = topic_for(key[len(self.prefix):]) if key.startswith(self.prefix) else None
        if topic is None or (topic.derived and key != self._unlisted_key):
            return False
        if self._keys_per_topic.get(topic.pattern, 0) >= self.max_keys_per_topic:
            return False
        self._keys_per_topic[topic.pattern] = self._keys_per_topic.get(topic.pattern, 0) + 1
        return True

    def _add_unlisted(self, key: str, data: bytes, receive_ns: int) -> bool:
        """A sample of a key without a channel of its own, on ``recording/unlisted`` with its key,
        if it is at least JSON."""
        stats = self._channel(self._unlisted_key)
        rejection = decode_untyped(data, self.max_payload)[1]
        if rejection is not None:
            stats.rejected += 1
            self.on_reject(key, rejection)
            return False
        self.writer.add_message(stats.channel_id, log_time=receive_ns, publish_time=self.last_stamp_ns,
                                data=self._encoder.encode(m.UnlistedSample(key=key, data=msgspec.Raw(data))),
                                sequence=stats.count)
        stats.count += 1
        self.messages += 1
        return True

    def add(self, key: str, data: bytes, receive_ns: int) -> bool:
        """Record one sample; returns False when it was dropped (invalid or duplicate)."""
        if not self._listed(key):
            return self._add_unlisted(key, data, receive_ns)
        stats = self._channel(key)
        t = stats.type
        assert t is not None  # a listed key has a topic
        msg, rejection = self._decoder(t).decode(data)
        if rejection is not None:
            stats.rejected += 1
            self.on_reject(key, rejection)
            return False
        tick, stamp = getattr(msg, "tick", None), getattr(msg, "stamp", None)
        if tick is not None and self.horizon is not None and not self.horizon.take(tick):
            stats.rejected += 1
            self.on_reject(key, ahead_of_clock(tick, self.horizon))
            return False
        if tick is not None and not stats.see_tick(tick):
            return False
        if stamp is not None:
            publish_ns = round(stamp * 1e9)
            self.last_stamp_ns = max(self.last_stamp_ns, publish_ns)
        else:
            publish_ns = self.last_stamp_ns
        self.writer.add_message(stats.channel_id, log_time=receive_ns, publish_time=publish_ns, data=data,
                                sequence=stats.count)
        stats.count += 1
        self.messages += 1
        if self.viz is not None:
            suffix = key[len(self.prefix):]
            if self.viz_later and suffix in VIZ_SOURCES:
                self._keep_for_viz(suffix, msg, data, receive_ns)
            else:
                self._derive(key, suffix, msg, receive_ns, self.last_stamp_ns)
        return True

    def _derive(self, key: str, suffix: str, msg: Any, receive_ns: int, publish_ns: int) -> None:
        """Write what ``msg`` completes of the viz/* channels; a failure ends the derivation, never the recording."""
        assert self.viz is not None
        try:
            derived = self.viz.offer(suffix, msg)
        except Exception as e:  # what is derived never costs the recording
            self.viz = None
            self.on_reject(key, Rejection(f"cannot derive the Foxglove 3D channels from it any more: {e}", "", ""))
            return
        self._write_derived(derived, receive_ns, publish_ns)

    def _keep_for_viz(self, suffix: str, msg: Any, data: bytes, receive_ns: int) -> None:
        """Keep a viz source for the derivation at finish (only the ticks the viz/* channels take)."""
        assert self.viz is not None
        if isinstance(msg, m.JointState):  # live: log lines and scenes are stamped with the newest sim time
            self.viz.note_stamp(msg.stamp)
        if msg.tick % self.viz.every:
            return
        self._viz_kept.append((suffix, data, receive_ns, self.last_stamp_ns))
        self._viz_kept_bytes += len(data)
        if self._viz_kept_bytes > self.viz_keep_bytes:
            self.derive_kept()

    def derive_kept(self) -> None:
        """Derive the viz/* channels of the sources kept so far, in the order they came."""
        kept, self._viz_kept, self._viz_kept_bytes = self._viz_kept, [], 0
        for suffix, data, receive_ns, publish_ns in kept:
            if self.viz is None:
                return
            stats = self.channels[self.prefix + suffix]
            assert stats.type is not None
            msg, _rejection = self._decoder(stats.type).decode(data)  # valid: it was recorded
            self._derive(self.prefix + suffix, suffix, msg, receive_ns, publish_ns)

    def _write_derived(self, derived: list[tuple[str, m.Message]], receive_ns: int, publish_ns: int | None = None) -> None:
        """Write viz/* messages derived from what was recorded (stamped like their source)."""
        for suffix, out in derived:
            stats = self._channel(self.prefix + suffix)
            if (tick := getattr(out, "tick", None)) is not None:
                stats.see_tick(tick)
            self.writer.add_message(stats.channel_id, log_time=receive_ns,
                                    publish_time=self.last_stamp_ns if publish_ns is None else publish_ns,
                                    data=self._encoder.encode(out), sequence=stats.count)
            stats.count += 1
            self.messages += 1

    def set_urdf(self, urdf_text: str, receive_ns: int) -> None:
        """The sim's URDF arrived: draw the robot from it from now on (if it differs from the one in use)."""
        if self.viz is not None:
            self.derive_kept()  # what came before it is drawn with the model it came under
        if self.viz is not None:
            self._write_derived(self.viz.set_urdf(urdf_text), receive_ns)

    def metadata(self, name: str, values: dict[str, str]) -> None:
        self.writer.add_metadata(name, values)

    def attach(self, name: str, media_type: str, data: bytes) -> None:
        now = time.time_ns()
        self.writer.add_attachment(create_time=now, log_time=now, name=name, media_type=media_type, data=data)

    def flush(self) -> None:
        """Close the open chunk and push it to the file: a SIGKILL loses only what follows."""
        self.writer.flush()

    def report(self) -> dict[str, Any]:
        """Per-channel counts, tick ranges, gaps, duplicates and rejections."""
        return {
            "messages": self.messages,
            "channels": {
                key: {"count": s.count, "first_tick": s.first_tick, "last_tick": s.last_tick,
                      "missing_ticks": s.missing_ticks, "gaps": s.gaps, "duplicates": s.duplicates,
                      "rejected": s.rejected, "per_tick": s.per_tick}
                for key, s in sorted(self.channels.items())
            },
            "lost": dict(sorted(self.lost.items())),
        }

    def finish(self) -> dict[str, Any]:
        """Derive the kept viz/* sources, write the report as metadata, the summary and the footer;
        returns the report."""
        self.derive_kept()
        rep = self.report()
        self.metadata("recording_report", {"json": json.dumps(rep)})
        self.writer.finish()
        return rep


def format_report(rep: dict[str, Any]) -> str:
    """The stop report as a table."""
    lines = [f"{'channel':<44} {'count':>7} {'ticks':>13} {'gaps':>5} {'dup':>5} {'bad':>4}"]
    for key, c in rep["channels"].items():
        ticks = f"{c['first_tick']}..{c['last_tick']}" if c["first_tick"] is not None else "-"
        lines.append(f"{key:<44} {c['count']:>7} {ticks:>13} {c['missing_ticks']:>5} {c['duplicates']:>5} {c['rejected']:>4}")
    lines.append(f"{rep['messages']} messages in {len(rep['channels'])} channels")
    if rep.get("lost"):
        lines.append(f"lost (the disk behind or failing): {sum(rep['lost'].values())} messages, "
                     + ", ".join(f"{k} {n}" for k, n in list(rep["lost"].items())[:10]))
    return "\n".join(lines)
