"""``phasmid replay RECORDING``: a recording published on Zenoh again with its original timing.

Every message goes out on the key it was recorded from, with its recorded payload, in log-time
order, spaced as it was recorded (divided by ``--rate``), so ``phasmid echo``, zenoh's own tools
or any subscriber see it as if it were live. The segments of a run are one recording (the gap
between them is kept). ``--topics`` limits it to a key expression; ``--loop`` starts again at the
end. Metadata, attachments and the recorded schemas are not published (they are not messages),
nor are the derived ``viz/*`` channels (``phasmid view`` derives them from the replayed topics).

A replay never steers a live robot by accident: without ``--router`` it publishes on a bus of its
own (this process is the router, on a free loopback port or ``--listen``, and says where); with
``--router`` it refuses a bus that serves a run, as ``phasmid run`` does.
"""

from __future__ import annotations

import argparse
import os
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import msgspec
import zenoh
from mcap.reader import make_reader

from phasmid.shared.runtime.bus import open_session
from phasmid.shared.schema.keys import ROOT, Keys
from phasmid.shared.schema.topics import topic_for
from phasmid.shared.settings.config import Config

from ..options import command, recording_files, sets_bus
from .bus_tools import full_key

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


class BusServesARun(RuntimeError):
    """The bus a replay was pointed at serves a live run."""


def own_bus_session(cfg: Config, listen: list[str] | None, tries: int = 3) -> tuple[zenoh.Session, list[str]]:
    """A session in router mode listening on ``listen`` or a free loopback port (another pick
    when a port was taken between choosing and binding it), and its endpoints."""
    from ..orchestration.launcher import free_port

    for attempt in range(tries):
        endpoints = listen or [f"tcp/127.0.0.1:{free_port()}"]
        bus = msgspec.structs.replace(cfg.bus, connect=endpoints, listen=[])
        try:
            return open_session(bus, mode="router"), endpoints
        except zenoh.ZError:
            if listen or attempt == tries - 1:
                raise
    raise AssertionError("unreachable")


def refuse_served_run(cfg: Config) -> None:
    """Raise BusServesARun when the configured bus serves a run's configuration."""
    from phasmid.shared.settings.run_config import FETCH_OPTIONAL_WITHIN, ConfigMismatch, fetch

    try:
        found = fetch(cfg.bus, FETCH_OPTIONAL_WITHIN)
    except ConfigMismatch as e:  # served, if not consistently: a run all the same
        raise BusServesARun(str(e)) from e
    if found is not None:
        raise BusServesARun(f"the bus on {', '.join(cfg.bus.connect)} serves a run ({found.owner}, configuration "
                            f"{found.digest}): its services would take the replayed messages as their own inputs. "
                            "Leave out --router to replay on a bus of its own, or stop that run")


def replay(cfg: Config, files: list[Path], *, rate: float = 1.0, loop: bool = False, keyexpr: str | None = None,
           stop: threading.Event | None = None, out: Callable[[str], None] = print, own_bus: bool = False,
           listen: list[str] | None = None) -> int:
    """Republish the recording: on the configured bus, or (``own_bus``) on one of its own
    (``listen``: its endpoints); the exit status."""
    stop = stop or threading.Event()
    publishers: dict[str, zenoh.Publisher] = {}
    if own_bus:
        session, endpoints = own_bus_session(cfg, listen)
        where = (f"a bus of its own on {', '.join(endpoints)} (subscribe there: "
                 f"--router {endpoints[0]})")
    else:
        refuse_served_run(cfg)
        session, where = open_session(cfg.bus), ", ".join(cfg.bus.connect)
    with session:
        out(f"replaying {', '.join(str(f) for f in files)} on {where} at {rate:g}x"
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


def main_replay(cfg: Config, files: list[Path], rate: float, loop: bool, keyexpr: str | None,
                own_bus: bool = False, listen: list[str] | None = None) -> int:
    """``phasmid replay`` with Ctrl-C/SIGTERM stopping it."""
    import signal

    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    if rate <= 0:
        print("phasmid replay: --rate must be above 0", file=sys.stderr)
        return 2
    try:
        return replay(cfg, files, rate=rate, loop=loop, keyexpr=keyexpr, stop=stop, own_bus=own_bus, listen=listen)
    except BusServesARun as e:
        print(f"phasmid replay: {e}", file=sys.stderr)
        return 2
    except zenoh.ZError as e:
        print(f"phasmid replay: cannot listen on {', '.join(listen or ['a free loopback port'])}: {e}", file=sys.stderr)
        return 1


def register(sub: Any) -> None:
    """The ``replay`` command (and ``replay --check``) and its options."""
    rp = command(sub, "replay", cmd_replay, "publish a recording on the bus again with its original timing")
    rp.add_argument("recording", nargs="+", metavar="RECORDING", help="a file, a run folder or its segments")
    rp.add_argument("--rate", type=float, default=1.0, help="speed factor (2: twice as fast)")
    rp.add_argument("--loop", action="store_true", help="start again at the end")
    rp.add_argument("--listen", action="append", metavar="ENDPOINT", help="the endpoint of the replay's own bus "
                    "(default: a free 127.0.0.1 port, printed); --router instead: replay on that bus (refused when it "
                    "serves a run)")
    rp.add_argument("--topics", metavar="KEYEXPR", help="only these keys, e.g. 'sim/**' (relative to phasmid/<robot>/)")
    rp.add_argument("--check", action="store_true", help="instead: feed one service (--service) its recorded inputs "
                    "in lockstep and compare its outputs with the recorded ones, byte for byte")
    rp.add_argument("--service", help="with --check: the layer to check, e.g. legs-motor, legs-local, patterns")
    rp.add_argument("--service-args", default="", help="with --check: extra arguments the service ran with, "
                    "e.g. '--disable-leg 2'")
    rp.add_argument("--run-dir", help="with --check: folder for the service's log (default: a temporary one)")


def cmd_replay(cfg: Config, a: argparse.Namespace) -> int:
    """Replay the recording, or with ``--check`` feed one layer its recorded inputs."""
    files = recording_files(a.recording, "replay")
    if files is None:
        return 1
    if a.check:
        import shlex
        import tempfile

        from .replay_check import main_check

        if not a.service:
            print("phasmid replay --check: name the layer to check with --service (e.g. legs-motor)", file=sys.stderr)
            return 2
        run_dir = Path(a.run_dir) if a.run_dir else Path(tempfile.mkdtemp(prefix="phasmid-check-"))
        return main_check(files, a.service, run_dir, shlex.split(a.service_args),
                          str(Path(a.dataflow).resolve()) if a.dataflow else None)
    keyexpr = full_key(Keys(cfg.bus.robot), a.topics) if a.topics else None
    # a bus of its own unless one was named (--router, $PHASMID_ROUTER, --set bus.connect=...)
    named = bool(a.router or os.environ.get("PHASMID_ROUTER") or sets_bus(a))
    if a.listen and named:
        print("phasmid replay: --listen is for a bus of its own; leave out --router", file=sys.stderr)
        return 2
    return main_replay(cfg, files, a.rate, a.loop, keyexpr, own_bus=not named, listen=a.listen)
