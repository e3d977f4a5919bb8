"""Bus tools for people: ``phasmid status``, ``phasmid echo``, ``phasmid cmd``."""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
import time
from typing import Any

import msgspec
import zenoh

from phasmid.shared.model.patterns import PATTERN_NAMES
from phasmid.shared.runtime import bundle
from phasmid.shared.runtime.bundle import Unpacker
from phasmid.shared.runtime.bus import TypedPublisher, alive_names, open_session, query
from phasmid.shared.runtime.codec import decode_untyped
from phasmid.shared.schema import messages as m
from phasmid.shared.schema.keys import ROOT, Keys
from phasmid.shared.settings.config import Config

from ..options import command

CMD_REPEAT = 0.2  # s between repeats of a held command (the control deadman is longer)
CMD_KEEPALIVE_HOLD = 1.0  # s each repeated command stays valid: Ctrl-C stops the robot within it
CMD_FIND_CONTROL_WITHIN = 5.0  # s to wait for a subscriber of the command key before sending
CMD_ONE_SHOT_COPIES = 3  # copies of a --hold command (each valid for the rest of the hold)


def register(sub: Any) -> None:
    """The ``status``, ``echo`` and ``cmd`` commands and their options."""
    command(sub, "status", lambda cfg, a: status(cfg), "list the live processes")

    e = command(sub, "echo", lambda cfg, a: echo(cfg, a.keyexpr, a.count, a.timeout),
                "print the messages on a key expression as JSON lines")
    e.add_argument("keyexpr", help="e.g. sim/pose, legs/*/command, '**' (relative to phasmid/<robot>/)")
    e.add_argument("--count", type=int, default=0, help="exit after N messages")
    e.add_argument("--timeout", type=float, default=0.0, help="exit after S seconds")

    c = command(sub, "cmd", cmd_cmd, "send a motion command (source cli)")
    c.add_argument("direction", choices=["forward", "backward", "left", "right", "stop"])
    c.add_argument("--pattern", choices=PATTERN_NAMES)
    c.add_argument("--speed", type=float, default=1.0)
    c.add_argument("--turn", type=float, default=1.0, help="1: turn on the spot; less: an arc")
    c.add_argument("--hold", type=float, help="send once, valid for S seconds (default: repeat until Ctrl-C)")
    c.add_argument("--source", default="cli")


def cmd_cmd(cfg: Config, a: argparse.Namespace) -> int:
    """``phasmid cmd``: the arguments as a validated motion command, sent."""
    try:
        motion = m.ControlCommand(direction=a.direction, pattern=a.pattern, speed=a.speed, turn=a.turn, hold=a.hold)
        motion = msgspec.convert(msgspec.to_builtins(motion), m.ControlCommand)  # validates ranges
    except msgspec.ValidationError as e:
        print(f"phasmid cmd: {e}", file=sys.stderr)
        return 2
    return cmd(cfg, motion, a.source)


def full_key(keys: Keys, expr: str) -> str:
    """``sim/**`` -> ``phasmid/<robot>/sim/**``; keys starting with ``phasmid/`` are kept."""
    return expr if expr.startswith(ROOT + "/") else keys.key(expr)


def status(cfg: Config, timeout: float = 1.0) -> int:
    """Print the live processes of this robot and their status."""
    keys = Keys(cfg.bus.robot)
    with open_session(cfg.bus) as s:
        names = sorted(alive_names(s, keys, timeout=timeout))
        if not names:
            print(f"no phasmid process of robot {cfg.bus.robot!r} is alive on {', '.join(cfg.bus.connect)}")
            return 1
        print(f"{'process':<18} {'pid':>7} {'host':<16} {'uptime':>8}  details")
        for name in names:
            info: dict = {}
            for r in query(s, keys.status(name), timeout=timeout):
                if r.ok is not None:
                    info = json.loads(r.ok.payload.to_string())
            details = {k: v for k, v in info.items() if k not in ("process", "pid", "host", "uptime", "nodes")}
            nodes = info.get("nodes", [])  # what the process hosts (shared/runtime/host.py)
            hosted = f"nodes: {', '.join(nodes)}  " if nodes and nodes != [name] else ""
            print(f"{name:<18} {info.get('pid', '?'):>7} {str(info.get('host', '?'))[:16]:<16} "
                  f"{info.get('uptime', 0):>7.1f}s  {hosted}{json.dumps(details)}")
    return 0


def echo(cfg: Config, expr: str, count: int = 0, timeout: float = 0.0) -> int:
    """Print every message on ``expr`` as one JSON line: {"key": ..., "value": ...}; the items of
    bundles (shared/runtime/bundle.py) are printed under their own keys, as if they had come alone."""
    keys = Keys(cfg.bus.robot)
    key = full_key(keys, expr)
    wanted = zenoh.KeyExpr(key)
    unpacker = Unpacker(keys, cfg.bus.max_payload)
    done = threading.Event()
    seen = [0]
    lock = threading.Lock()

    def show(k: str, data: bytes) -> None:
        value, bad = decode_untyped(data, cfg.bus.max_payload)
        if bad is not None:
            value = data.decode("utf-8", errors="replace")
        line = json.dumps({"key": k, "value": value}, separators=(",", ":"))
        with lock:
            if done.is_set():
                return
            print(line, flush=True)
            seen[0] += 1
            if count and seen[0] >= count:
                done.set()

    def on_sample(sample: zenoh.Sample) -> None:
        for k, data in unpacker.expand(str(sample.key_expr), sample.payload.to_bytes(),
                              lambda bad, why: print(f"echo: {bad}: {why.describe()}", file=sys.stderr)):
            if wanted.intersects(zenoh.KeyExpr(k)):
                show(k, data)

    # the bundles that may carry what is asked for, unless the expression takes in bundles itself
    carriers = [] if wanted.intersects(zenoh.KeyExpr(keys.key(bundle.PATTERN))) else bundle.carriers(keys, key)
    signal.signal(signal.SIGINT, lambda *_: done.set())
    signal.signal(signal.SIGTERM, lambda *_: done.set())
    with open_session(cfg.bus) as s:
        subs = [s.declare_subscriber(k, on_sample) for k in [key, *carriers]]
        done.wait(timeout if timeout > 0 else None)
        for sub in subs:
            sub.undeclare()
    return 0 if (not count or seen[0] >= count) else 1


def cmd(cfg: Config, command: m.ControlCommand, source: str = "cli") -> int:
    """Publish a command on control/cmd/<source>.

    With ``command.hold`` set (and for ``stop``) it is one message, valid for that long. Without,
    the command is repeated until Ctrl-C, each copy valid for CMD_KEEPALIVE_HOLD seconds, so the
    source stays alive while this runs and the control deadman stops the robot when it ends.
    """
    key = Keys(cfg.bus.robot).key(f"control/cmd/{source}")
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    one_shot = command.hold is not None or command.direction == "stop"
    with open_session(cfg.bus) as s:
        pub = TypedPublisher(s, key)
        if not pub.wait_matched(CMD_FIND_CONTROL_WITHIN):
            print(f"phasmid cmd: nothing on {', '.join(cfg.bus.connect)} subscribes to {key} "
                  f"(is the control service of robot {cfg.bus.robot!r} running?)", file=sys.stderr)
            if one_shot:
                return 1
        if one_shot:
            hold = command.hold if command.hold is not None else CMD_KEEPALIVE_HOLD * 5
            # a few copies, each valid for what is left of the hold, so one lost message loses nothing
            t0 = time.monotonic()
            for _ in range(CMD_ONE_SHOT_COPIES):
                left = round(hold - (time.monotonic() - t0), 3)
                if left <= 0:
                    break
                pub.put(msgspec.structs.replace(command, hold=left))
                time.sleep(CMD_REPEAT)
            print(f"sent {msgspec.json.encode(msgspec.structs.replace(command, hold=hold)).decode()} "
                  f"on {key}")
            return 0
        held = msgspec.structs.replace(command, hold=CMD_KEEPALIVE_HOLD)
        print(f"sending {msgspec.json.encode(held).decode()} on {key} until Ctrl-C",
              file=sys.stderr)
        while not stop.is_set():
            pub.put(held)
            stop.wait(CMD_REPEAT)
    return 0
