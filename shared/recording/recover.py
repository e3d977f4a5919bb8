"""Repair an MCAP file whose writer died before ``finish()`` (``phasmid recover``,
docs/recording-and-evaluation.md).

The seeking reader refuses such a file (no footer). Read it linearly instead and copy every
intact record (schemas, channels, messages, metadata, attachments) into a new, finished file.
The open chunk at the moment of the kill is what is lost; the recorder flushes every 0.25 s.
The segments of one recording (a restarted recorder's files) are merged into one file.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from mcap.records import Attachment, Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer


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
            cut = _copy(s, w, res, schemas, channels)
            if cut:
                stopped.append(cut if len(srcs) == 1 else f"{s.name}: {cut}")
        res.stopped_by = "; ".join(stopped)[:400]
        if len(srcs) > 1:  # the merged file keeps where its segments began and ended (the gaps)
            w.add_metadata("segments", {"json": json.dumps(res.segments)})
        w.add_metadata("recovered", {"from": ", ".join(map(str, srcs)), "messages": str(res.messages),
                                     "stopped_by": res.stopped_by or "complete"})
        w.finish()
    return res


def _copy(src: Path, w: Writer, res: RecoverResult, schemas: dict[tuple[str, str, bytes], int],
          channels: dict[str, int]) -> str:
    """Copy one file's intact records into ``w``; returns what ended the salvage ("" = complete)."""
    schema_ids: dict[int, int] = {0: 0}  # ids are per file: a later segment numbers them anew
    span = {"file": src.name, "messages": 0, "start_ns": 0, "end_ns": 0}
    res.segments.append(span)
    channel_ids: dict[int, int] = {}
    topics: dict[int, str] = {}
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
                elif isinstance(rec, Metadata):
                    w.add_metadata(rec.name, rec.metadata)
                    res.metadata += 1
                elif isinstance(rec, Attachment):
                    w.add_attachment(rec.create_time, rec.log_time, rec.name, rec.media_type, rec.data)
                    res.attachments += 1
        except Exception as e:  # whatever the truncated tail breaks (framing, zstd, lengths) ends the salvage
            return f"{type(e).__name__}: {e}"[:200]
    return ""
