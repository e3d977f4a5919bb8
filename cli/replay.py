"""``phasmid replay RECORDING``: a recording published on Zenoh again with its original timing.

Every message goes out on the key it was recorded from, with its recorded payload, in log-time
order, spaced as it was recorded (divided by ``--rate``), so ``phasmid echo``, zenoh's own tools
or any subscriber see it as if it were live. The segments of a run are one recording (the gap
between them is kept). ``--topics`` limits it to a key expression; ``--loop`` starts again at the
end. Metadata, attachments and the recorded schemas are not published (they are not messages),
nor are the derived ``viz/*`` channels (``phasmid view`` derives them from the replayed topics).
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import zenoh
from mcap.reader import make_reader

from phasmid.shared.runtime.bus import open_session
from phasmid.shared.schema.keys import ROOT
from phasmid.shared.schema.topics import topic_for
from phasmid.shared.settings.config import Config

# Longest a replay sleeps in one go: a stop request (Ctrl-C) is seen within this.
MAX_SLEEP = 0.1


@dataclass
class Replayed:
    """What one pass published."""

    messages: int
    span_s: float  # recorded time from the first to the last message published


def _encoding(message_encoding: str, schema_name: str) -> zenoh.Encoding:
    """The encoding a live publisher gives the key: JSON naming its schema."""
    if message_encoding != "json":
        return zenoh.Encoding.APPLICATION_OCTET_STREAM
    return zenoh.Encoding.APPLICATION_JSON.with_schema(schema_name) if schema_name else zenoh.Encoding.APPLICATION_JSON


def replay_once(session: zenoh.Session, files: list[Path], rate: float, keyexpr: str | None,
                stop: threading.Event, publishers: dict[str, zenoh.Publisher]) -> Replayed:
    """Publish the messages of ``files`` (segments of one recording, in order) once."""
    wanted = zenoh.KeyExpr(keyexpr) if keyexpr else None
    matches: dict[str, bool] = {}
    derived: dict[str, bool] = {}  # topic -> a viz/* channel the recorder derived (not replayed)
    t0_wall = time.monotonic()
    first = last = None
    n = 0
    for path in files:
        with open(path, "rb") as f:
            for schema, channel, message in make_reader(f).iter_messages(log_time_order=True):
                topic = channel.topic
                if topic not in derived:
                    suffix = topic.split("/", 2)[-1] if topic.startswith(ROOT + "/") else ""
                    t = topic_for(suffix) if suffix else None
                    derived[topic] = bool(t and t.derived)
                if derived[topic]:
                    continue
                if wanted is not None:
                    if topic not in matches:
                        matches[topic] = wanted.intersects(zenoh.KeyExpr(topic))
                    if not matches[topic]:
                        continue
                first = message.log_time if first is None else first
                due = t0_wall + (message.log_time - first) / 1e9 / rate
                while (wait := due - time.monotonic()) > 0:
                    if stop.wait(min(wait, MAX_SLEEP)):
                        return Replayed(n, ((last or first) - first) / 1e9)
                pub = publishers.get(topic)
                if pub is None:
                    pub = publishers[topic] = session.declare_publisher(
                        topic, encoding=_encoding(channel.message_encoding, schema.name if schema else ""),
                        congestion_control=zenoh.CongestionControl.BLOCK)
                pub.put(message.data)
                last = message.log_time
                n += 1
    return Replayed(n, ((last or 0) - (first or 0)) / 1e9)


def replay(cfg: Config, files: list[Path], *, rate: float = 1.0, loop: bool = False, keyexpr: str | None = None,
           stop: threading.Event | None = None, out: Callable[[str], None] = print) -> int:
    """Republish the recording on the configured bus; the exit status."""
    stop = stop or threading.Event()
    publishers: dict[str, zenoh.Publisher] = {}
    with open_session(cfg.bus) as session:
        out(f"replaying {', '.join(str(f) for f in files)} on {', '.join(cfg.bus.connect)} at {rate:g}x"
            + (f", only {keyexpr}" if keyexpr else "") + ("; looping" if loop else "") + "; Ctrl-C stops")
        passes = 0
        while not stop.is_set():
            done = replay_once(session, files, rate, keyexpr, stop, publishers)
            passes += 1
            out(f"replayed {done.messages} messages over {done.span_s:.1f} s of recorded time (pass {passes})")
            if not loop or done.messages == 0:
                break
        for pub in publishers.values():
            pub.undeclare()
    return 0


def main_replay(cfg: Config, files: list[Path], rate: float, loop: bool, keyexpr: str | None) -> int:
    """``phasmid replay`` with Ctrl-C/SIGTERM stopping it."""
    import signal

    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    if rate <= 0:
        print("phasmid replay: --rate must be above 0", file=sys.stderr)
        return 2
    return replay(cfg, files, rate=rate, loop=loop, keyexpr=keyexpr, stop=stop)
