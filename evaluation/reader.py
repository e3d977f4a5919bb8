"""Reading phasmid recordings (one file or the segments of a run): typed messages of chosen topics,
without loading the whole file."""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import msgspec
from mcap.reader import make_reader
from mcap.records import Channel as McapChannel
from mcap.records import Message as McapMessage
from mcap.stream_reader import StreamReader

from phasmid.shared.recording.segments import SegmentError, display_name, resolve
from phasmid.shared.schema.keys import ROOT
from phasmid.shared.schema.topics import topic_for

PROGRESS_RECORDS = 20_000  # records between progress calls of a scan (~0.1 s of reading)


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


@dataclass
class Segment:
    """One file of a recording and the span of its messages (log times, ns)."""

    path: Path
    messages: int
    start_ns: int
    end_ns: int


class _File:
    """One open MCAP file with its summary."""

    def __init__(self, path: Path) -> None:
        self.path = path
        try:
            self.f = open(path, "rb")  # noqa: SIM115 - closed by Recording.close()
        except OSError as e:
            raise RecordingError(f"{path}: {e.strerror}") from e
        if self.f.read(8) != b"\x89MCAP0\r\n":
            self.f.close()
            raise RecordingError(f"{path} is not an MCAP file")
        self.f.seek(0)
        try:
            self.reader = make_reader(self.f)
            summary = self.reader.get_summary()
        except Exception as e:  # whatever a missing footer makes the reader trip over (lengths, CRCs, EOF)
            self.f.close()
            raise RecordingError(f"{path} is truncated or damaged ({type(e).__name__}); try `phasmid recover`") from e
        if summary is None:
            self.f.close()
            raise RecordingError(f"{path} has no summary (recorder killed?); try `phasmid recover`")
        self.summary = summary


class Recording:
    """A recording written by the phasmid recorder: one MCAP file, or the segments of one run
    (a folder, a base ``run.mcap``, or a list of files) read in order as one stream."""

    def __init__(self, path: str | Path | Sequence[str | Path], *, name: str | Path | None = None) -> None:
        if isinstance(path, str | Path):
            try:
                files = resolve(path)
            except SegmentError as e:
                raise RecordingError(str(e)) from e
            self.path = Path(name or path)
        else:
            files = [Path(p) for p in path]
            self.path = Path(name or display_name(files))
        self._files: list[_File] = []
        try:
            for p in files:
                self._files.append(_File(p))
        except RecordingError:
            self.close()
            raise
        runs = {file.path.name: md.get("run", {}).get("run_id", "") for file, md in
                zip(self._files, self.segment_metadata(), strict=True)}
        if len(set(runs.values()) - {""}) > 1:
            self.close()
            raise RecordingError("these segments belong to different runs: "
                                 + ", ".join(f"{name} (run {rid or 'unnamed'})" for name, rid in runs.items())
                                 + "; give the files of one run")
        self.robot = ""
        self.channels: dict[str, Channel] = {}
        for file in self._files:
            summary = file.summary
            counts = summary.statistics.channel_message_counts if summary.statistics else {}
            for cid, ch in summary.channels.items():
                parts = ch.topic.split("/", 2)
                if len(parts) == 3 and parts[0] == ROOT:
                    self.robot = self.robot or parts[1]
                suffix = parts[2] if len(parts) == 3 else ch.topic
                if suffix in self.channels:  # the same channel in a later segment
                    self.channels[suffix].count += counts.get(cid, 0)
                    continue
                schema = summary.schemas[ch.schema_id].name if ch.schema_id in summary.schemas else ""
                self.channels[suffix] = Channel(ch.topic, suffix, counts.get(cid, 0), schema)

    def close(self) -> None:
        for file in self._files:
            file.f.close()

    def __enter__(self) -> Recording:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def segments(self) -> list[Segment]:
        """The recording's files in order, with their message counts and log-time spans (a file
        that ``phasmid recover`` merged from segments lists those)."""
        out = []
        for file, md in zip(self._files, self.segment_metadata(), strict=True):
            if "segments" in md:
                out += [Segment(Path(s["file"]), s["messages"], s["start_ns"], s["end_ns"])
                        for s in json.loads(md["segments"]["json"])]
                continue
            st = file.summary.statistics
            out.append(Segment(file.path, st.message_count if st else 0, st.message_start_time if st else 0,
                               st.message_end_time if st else 0))
        return out

    def segment_metadata(self) -> list[dict[str, dict[str, str]]]:
        """Every metadata record by name, per segment."""
        return [{md.name: dict(md.metadata) for md in file.reader.iter_metadata()} for file in self._files]

    def metadata(self) -> dict[str, dict[str, str]]:
        """Every metadata record by name (the first segment's where several have one: the
        configuration and start of the run)."""
        out: dict[str, dict[str, str]] = {}
        for per in self.segment_metadata():
            for k, v in per.items():
                out.setdefault(k, v)
        return out

    def run_config(self) -> dict[str, Any]:
        """The run's configuration as stored by the recorder (empty if absent)."""
        run = self.metadata().get("run", {})
        return json.loads(run["config"]) if "config" in run else {}

    def attachments(self) -> dict[str, bytes]:
        out: dict[str, bytes] = {}
        for file in self._files:
            for a in file.reader.iter_attachments():
                out.setdefault(a.name, a.data)
        return out

    def has(self, suffix: str) -> bool:
        return suffix in self.channels

    def scan(self, registrations: list[tuple[str, Callable[[str, Any, Any], None], bool]],
             progress: Callable[[int, int], None] | None = None) -> None:
        """One linear pass over the file(s), for evaluations that need many topics.

        Each registration is (pattern, handler, raw): a topic suffix pattern (``*`` = one key
        chunk), called as ``handler(suffix, message, record)`` with the message decoded to its
        type, or with None when ``raw`` (the handler reads ``record.data``/times itself). Reading
        the stream once holds one chunk at a time and decodes only what was asked for
        (measured on a 337,000-message file: 230,000 messages/s in 16 MB, where the indexed
        reader took 285 MB, and filtering by topic through the index ran at 10,600/s).
        Segments are read one after the other: their channel ids are their own. ``progress(done,
        total)`` is called with the bytes read so far, every ``PROGRESS_RECORDS`` records."""
        total = sum(file.path.stat().st_size for file in self._files)
        before = 0
        for file in self._files:
            by_channel: dict[int, list[tuple[str, Callable, bool, Any]]] = {}
            with open(file.path, "rb") as f:
                for n, rec in enumerate(StreamReader(f, skip_magic=False, emit_chunks=False).records):
                    if progress is not None and n % PROGRESS_RECORDS == 0:
                        progress(before + f.tell(), total)
                    if isinstance(rec, McapMessage):
                        for suffix, handler, raw, dec in by_channel.get(rec.channel_id, ()):
                            if raw:
                                handler(suffix, None, rec)
                            else:
                                handler(suffix, dec.decode(rec.data) if dec else msgspec.json.decode(rec.data), rec)
                    elif isinstance(rec, McapChannel) and rec.id not in by_channel:
                        suffix = rec.topic.split("/", 2)[-1] if rec.topic.startswith(ROOT + "/") else rec.topic
                        t = topic_for(suffix)
                        by_channel[rec.id] = [(suffix, handler, raw,
                                               None if raw or t is None else msgspec.json.Decoder(t.type))
                                              for pattern, handler, raw in registrations if _matches(pattern, suffix)]
            before += file.path.stat().st_size
        if progress is not None:
            progress(total, total)

    def messages(self, *suffixes: str) -> Iterator[tuple[str, Any, int]]:
        """(suffix, typed message, log_time_ns) for the given topic suffixes, in log-time order
        (within each segment; segments follow each other in time)."""
        topics = [self.channels[s].topic for s in suffixes if s in self.channels]
        if not topics:
            return
        decoders: dict[str, msgspec.json.Decoder] = {}
        for s in suffixes:
            t = topic_for(s)
            if s in self.channels and t is not None:
                decoders[self.channels[s].topic] = msgspec.json.Decoder(t.type)
        for file in self._files:
            present = {ch.topic for ch in file.summary.channels.values()}
            wanted = [t for t in topics if t in present]
            if not wanted:
                continue
            for _schema, channel, message in file.reader.iter_messages(topics=wanted, log_time_order=True):
                dec = decoders.get(channel.topic)
                value = dec.decode(message.data) if dec else msgspec.json.decode(message.data)
                yield channel.topic.split("/", 2)[-1], value, message.log_time
