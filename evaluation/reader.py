"""Reading phasmid recordings: typed messages of chosen topics, without loading the whole file."""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import msgspec
from mcap.reader import make_reader
from mcap.records import Channel as McapChannel
from mcap.records import Message as McapMessage
from mcap.stream_reader import StreamReader

from phasmid.shared.keys import ROOT, topic_for


def _matches(pattern: str, suffix: str) -> bool:
    a, b = pattern.split("/"), suffix.split("/")
    return len(a) == len(b) and all(x == "*" or x == y for x, y in zip(a, b, strict=True))


class RecordingError(Exception):
    """The file is missing, not MCAP, or unreadable (the message says which)."""


@dataclass
class Channel:
    topic: str
    suffix: str
    count: int
    schema: str


class Recording:
    """An MCAP file written by the phasmid recorder."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        try:
            self._f = open(self.path, "rb")  # noqa: SIM115 - closed by close()
        except OSError as e:
            raise RecordingError(f"{self.path}: {e.strerror}") from e
        if self._f.read(8) != b"\x89MCAP0\r\n":
            self._f.close()
            raise RecordingError(f"{self.path} is not an MCAP file")
        self._f.seek(0)
        try:
            self._reader = make_reader(self._f)
            summary = self._reader.get_summary()
        except Exception as e:  # whatever a missing footer makes the reader trip over (lengths, CRCs, EOF)
            self._f.close()
            raise RecordingError(f"{self.path} is truncated or damaged ({type(e).__name__}); try `phasmid recover`") from e
        if summary is None:
            self._f.close()
            raise RecordingError(f"{self.path} has no summary (recorder killed?); try `phasmid recover`")
        counts = summary.statistics.channel_message_counts if summary.statistics else {}
        self.robot = ""
        self.channels: dict[str, Channel] = {}
        for cid, ch in summary.channels.items():
            parts = ch.topic.split("/", 2)
            if len(parts) == 3 and parts[0] == ROOT:
                self.robot = self.robot or parts[1]
            suffix = parts[2] if len(parts) == 3 else ch.topic
            schema = summary.schemas[ch.schema_id].name if ch.schema_id in summary.schemas else ""
            self.channels[suffix] = Channel(ch.topic, suffix, counts.get(cid, 0), schema)

    def close(self) -> None:
        self._f.close()

    def __enter__(self) -> Recording:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def metadata(self) -> dict[str, dict[str, str]]:
        """Every metadata record by name."""
        return {md.name: dict(md.metadata) for md in self._reader.iter_metadata()}

    def run_config(self) -> dict[str, Any]:
        """The run's configuration as stored by the recorder (empty if absent)."""
        run = self.metadata().get("run", {})
        return json.loads(run["config"]) if "config" in run else {}

    def attachments(self) -> dict[str, bytes]:
        return {a.name: a.data for a in self._reader.iter_attachments()}

    def has(self, suffix: str) -> bool:
        return suffix in self.channels

    def scan(self, registrations: list[tuple[str, Callable[[str, Any, Any], None], bool]]) -> None:
        """One linear pass over the file, for evaluations that need many topics.

        Each registration is (pattern, handler, raw): a topic suffix pattern (``*`` = one key
        chunk), called as ``handler(suffix, message, record)`` with the message decoded to its
        type, or with None when ``raw`` (the handler reads ``record.data``/times itself). Reading
        the stream once holds one chunk at a time and decodes only what was asked for
        (measured on a 337,000-message file: 230,000 messages/s in 16 MB, where the indexed
        reader took 285 MB, and filtering by topic through the index ran at 10,600/s)."""
        by_channel: dict[int, list[tuple[str, Callable, bool, Any]]] = {}
        with open(self.path, "rb") as f:
            for rec in StreamReader(f, skip_magic=False, emit_chunks=False).records:
                if isinstance(rec, McapMessage):
                    for suffix, handler, raw, dec in by_channel.get(rec.channel_id, ()):
                        if raw:
                            handler(suffix, None, rec)
                        else:
                            handler(suffix, dec.decode(rec.data) if dec else msgspec.json.decode(rec.data), rec)
                elif isinstance(rec, McapChannel) and rec.id not in by_channel:
                    suffix = rec.topic.split("/", 2)[-1] if rec.topic.startswith(ROOT + "/") else rec.topic
                    t = topic_for(suffix)
                    by_channel[rec.id] = [(suffix, handler, raw, None if raw or t is None else msgspec.json.Decoder(t.type))
                                          for pattern, handler, raw in registrations if _matches(pattern, suffix)]

    def messages(self, *suffixes: str) -> Iterator[tuple[str, Any, int]]:
        """(suffix, typed message, log_time_ns) for the given topic suffixes, in log-time order."""
        topics = [self.channels[s].topic for s in suffixes if s in self.channels]
        if not topics:
            return
        decoders: dict[str, msgspec.json.Decoder] = {}
        for s in suffixes:
            t = topic_for(s)
            if s in self.channels and t is not None:
                decoders[self.channels[s].topic] = msgspec.json.Decoder(t.type)
        for _schema, channel, message in self._reader.iter_messages(topics=topics, log_time_order=True):
            dec = decoders.get(channel.topic)
            value = dec.decode(message.data) if dec else msgspec.json.decode(message.data)
            yield channel.topic.split("/", 2)[-1], value, message.log_time
