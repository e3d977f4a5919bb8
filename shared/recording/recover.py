"""Repair an MCAP file whose writer died before ``finish()`` (``phasmid recover``,
docs/recording-and-evaluation.md).

The seeking reader refuses such a file (no footer). Read it linearly instead and copy every
intact record (schemas, channels, messages, metadata, attachments) into a new, finished file.
The open chunk at the moment of the kill is what is lost; the recorder flushes every 0.25 s.
The segments of one recording (a restarted recorder's files) are merged into one file.

A recorder derives the per-tick ``viz/*`` channels when it closes a segment (services/recorder/
recording.py); a segment it never closed has none, so they are derived here from the segment's
``sim/joints`` and ``sim/pose``, as the recorder would have.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import msgspec
from mcap.records import Attachment, Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap.writer import CompressionType, Writer

from phasmid.shared.recording.visualization import SceneDeriver
from phasmid.shared.schema import messages as m
from phasmid.shared.world import robot as R

VIZ_SOURCES = {"sim/joints": m.JointState, "sim/pose": m.BodyPose}
VIZ_PER_TICK = ("viz/transforms", "viz/joints")
VIZ_EVERY = 2  # a segment without its run's configuration: the recorder's default recorder.viz_every


@dataclass
class RecoverResult:
    messages: int = 0
    channels: int = 0
    schemas: int = 0
    metadata: int = 0
    attachments: int = 0
    stopped_by: str = ""  # what ended the salvage ("" = the file was complete)
    per_channel: dict[str, int] = field(default_factory=dict)
    segments: list[dict[str, int | str]] = field(default_factory=list)  # per source: file, messages, log-time span
    derived: int = 0  # per-tick viz/* messages derived here (segments their recorder never closed)


class RecoverError(Exception):
    """The input is not an MCAP file at all."""


def recover(src: Path | list[Path], dst: Path) -> RecoverResult:
    """Copy every intact record of ``src`` (one file, or the segments of one recording in
    order, merged: a channel of one topic is one channel) into a finished MCAP file ``dst``."""
    srcs = [src] if isinstance(src, Path) else list(src)
    res = RecoverResult()
    for s in srcs:
        with open(s, "rb") as f:
            if f.read(8) != b"\x89MCAP0\r\n":
                raise RecoverError(f"{s} is not an MCAP file (bad magic)")
    with open(dst, "wb") as out:
        w = Writer(out, compression=CompressionType.ZSTD)
        w.start(profile="", library="phasmid-recover")
        schemas: dict[tuple[str, str, bytes], int] = {}
        channels: dict[str, int] = {}  # topic -> channel id in dst
        stopped = []
        for s in srcs:
            sources: list[tuple[str, bytes, int, int]] = []
            viz: dict[str, Any] = {}
            cut = _copy(s, w, res, schemas, channels, sources, viz)
            if cut:
                stopped.append(cut if len(srcs) == 1 else f"{s.name}: {cut}")
            if viz.get("viz", True):
                _derive_viz(w, sources, res, schemas, channels, int(viz.get("viz_every", VIZ_EVERY)))
        res.stopped_by = "; ".join(stopped)[:400]
        if len(srcs) > 1:  # the merged file keeps where its segments began and ended (the gaps)
            w.add_metadata("segments", {"json": json.dumps(res.segments)})
        w.add_metadata("recovered", {"from": ", ".join(map(str, srcs)), "messages": str(res.messages),
                                     "stopped_by": res.stopped_by or "complete"})
        w.finish()
    return res


def _copy(src: Path, w: Writer, res: RecoverResult, schemas: dict[tuple[str, str, bytes], int],
          channels: dict[str, int], sources: list[tuple[str, bytes, int, int]], viz: dict[str, Any]) -> str:
    """Copy one file's intact records into ``w``; returns what ended the salvage ("" = complete).
    ``sources``: filled with the file's viz sources (topic, data, log and publish time) when it
    has none of the per-tick viz/* messages, emptied when it has; ``viz``: its run's recorder
    settings, from its ``run`` metadata."""
    schema_ids: dict[int, int] = {0: 0}  # ids are per file: a later segment numbers them anew
    span = {"file": src.name, "messages": 0, "start_ns": 0, "end_ns": 0}
    res.segments.append(span)
    channel_ids: dict[int, int] = {}
    topics: dict[int, str] = {}
    has_viz = False
    with open(src, "rb") as f:
        try:
            for rec in StreamReader(f, skip_magic=False, emit_chunks=False).records:
                if isinstance(rec, Schema) and rec.id not in schema_ids:
                    key = (rec.name, rec.encoding, bytes(rec.data))
                    if key not in schemas:
                        schemas[key] = w.register_schema(rec.name, rec.encoding, rec.data)
                        res.schemas += 1
                    schema_ids[rec.id] = schemas[key]
                elif isinstance(rec, Channel) and rec.id not in channel_ids:
                    if rec.topic not in channels:
                        channels[rec.topic] = w.register_channel(rec.topic, rec.message_encoding,
                                                                 schema_ids.get(rec.schema_id, 0), rec.metadata)
                        res.channels += 1
                    channel_ids[rec.id] = channels[rec.topic]
                    topics[rec.id] = rec.topic
                elif isinstance(rec, Message) and rec.channel_id in channel_ids:
                    w.add_message(channel_ids[rec.channel_id], rec.log_time, rec.data, rec.publish_time, rec.sequence)
                    res.messages += 1
                    span["start_ns"] = span["start_ns"] or rec.log_time
                    span["end_ns"] = max(span["end_ns"], rec.log_time)
                    span["messages"] += 1
                    topic = topics[rec.channel_id]
                    res.per_channel[topic] = res.per_channel.get(topic, 0) + 1
                    if topic.endswith(VIZ_PER_TICK):
                        has_viz = True
                    elif not has_viz and topic.endswith(tuple(VIZ_SOURCES)):
                        sources.append((topic, bytes(rec.data), rec.log_time, rec.publish_time))
                elif isinstance(rec, Metadata):
                    w.add_metadata(rec.name, rec.metadata)
                    res.metadata += 1
                    if rec.name == "run":
                        viz.update(_recorder_settings(rec.metadata))
                elif isinstance(rec, Attachment):
                    w.add_attachment(rec.create_time, rec.log_time, rec.name, rec.media_type, rec.data)
                    res.attachments += 1
        except Exception as e:  # whatever the truncated tail breaks (framing, zstd, lengths) ends the salvage
            return f"{type(e).__name__}: {e}"[:200]
        finally:
            if has_viz:
                sources.clear()
    return ""


def _recorder_settings(run: dict[str, str]) -> dict[str, Any]:
    """The recorder's settings in a segment's ``run`` metadata ({} when it has none readable)."""
    try:
        settings = json.loads(run.get("config", "{}")).get("params", {}).get("recorder", {})
    except (ValueError, AttributeError):
        return {}
    return settings if isinstance(settings, dict) else {}


def _derive_viz(w: Writer, sources: list[tuple[str, bytes, int, int]], res: RecoverResult,
                schemas: dict[tuple[str, str, bytes], int], channels: dict[str, int], every: int) -> None:
    """Write the per-tick viz/* channels of a segment from its kept sources, on every
    ``every``-th tick (its run's ``recorder.viz_every``)."""
    if not sources:
        return
    deriver = SceneDeriver(R.urdf(), every)
    decoders = {suffix: msgspec.json.Decoder(t) for suffix, t in VIZ_SOURCES.items()}
    encoder = msgspec.json.Encoder()
    sequence: dict[str, int] = {}
    for topic, data, log_time, publish_time in sources:
        suffix = next(s for s in VIZ_SOURCES if topic.endswith(s))
        prefix = topic[: -len(suffix)]
        try:
            msg = decoders[suffix].decode(data)
        except msgspec.DecodeError:  # not what the recorder validated: nothing to draw from it
            continue
        for derived, out in deriver.offer(suffix, msg):
            if derived not in VIZ_PER_TICK:
                continue
            channel = prefix + derived
            if channel not in channels:
                t = type(out)
                key = (m.schema_name(t), SchemaEncoding.JSONSchema, json.dumps(m.json_schema(t)).encode())  # the recorder's
                if key not in schemas:
                    schemas[key] = w.register_schema(key[0], key[1], key[2])
                    res.schemas += 1
                channels[channel] = w.register_channel(channel, MessageEncoding.JSON, schemas[key],
                                                       {"publisher": "derived by phasmid recover"})
                res.channels += 1
            n = sequence.get(channel, 0)
            w.add_message(channels[channel], log_time, encoder.encode(out), publish_time, n)
            sequence[channel] = n + 1
            res.per_channel[channel] = res.per_channel.get(channel, 0) + 1
            res.messages += 1
            res.derived += 1
