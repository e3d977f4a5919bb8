"""A test's own zenoh participant: collects samples and publishes raw payloads."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

import msgspec
import zenoh

from phasmid.shared.runtime.bundle import Unpacker
from phasmid.shared.runtime.bus import open_session, query
from phasmid.shared.schema import messages as m
from phasmid.shared.schema.keys import Keys
from phasmid.shared.settings.config import Config


class BusClient:
    """Subscribe to everything of the robot, keep decoded samples by key suffix."""

    def __init__(self, cfg: Config) -> None:
        self.cfg = cfg
        self.keys = Keys(cfg.bus.robot)
        self.session = open_session(cfg.bus)
        self.samples: dict[str, list[bytes]] = {}
        self._unpacker = Unpacker(self.keys, cfg.bus.max_payload)
        self.cond = threading.Condition()
        self._sub = self.session.declare_subscriber(self.keys.all, self._on)
        self._pubs: dict[str, zenoh.Publisher] = {}

    def _on(self, s: zenoh.Sample) -> None:
        key, data = str(s.key_expr), s.payload.to_bytes()
        # a bundle is kept as it came and as its items, each under its own key (shared/runtime/bundle.py)
        is_bundle = self.keys.suffix(key).startswith("bundle/")
        items = self._unpacker.expand(key, data, lambda *_bad: None) if is_bundle else []
        with self.cond:
            for k, d in [(key, data), *items]:
                self.samples.setdefault(self.keys.suffix(k), []).append(d)
            self.cond.notify_all()

    def put(self, suffix: str, payload: bytes | str | Any) -> None:
        if not isinstance(payload, bytes | str):
            payload = msgspec.json.encode(payload)
        key = self.keys.key(suffix)
        if key not in self._pubs:
            # blocking, not zenoh's default drop: a test's message after a 5 MB one must still arrive on a busy machine
            self._pubs[key] = self.session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK)
            time.sleep(0.2)  # let the declaration reach the subscribers
        self._pubs[key].put(payload)

    def logs(self, process: str | None = None) -> list[m.LogEvent]:
        with self.cond:
            out = []
            for k, v in self.samples.items():
                if k.startswith("log/") and (process is None or k == f"log/{process}"):
                    out += [msgspec.json.decode(b, type=m.LogEvent) for b in v]
            return out

    def count(self, suffix: str) -> int:
        with self.cond:
            return len(self.samples.get(suffix, []))

    def last(self, suffix: str, t: type) -> Any:
        with self.cond:
            return msgspec.json.decode(self.samples[suffix][-1], type=t)

    def wait_for(self, predicate: Callable[[], bool], timeout: float = 20.0) -> bool:
        deadline = time.monotonic() + timeout
        with self.cond:
            while not predicate():
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self.cond.wait(min(left, 0.1))
        return True

    def query(self, suffix: str, payload: bytes | str, timeout: float = 10.0) -> list[bytes]:
        return [r.ok.payload.to_bytes() if r.ok is not None else b"ERR:" + r.err.payload.to_bytes()
                for r in query(self.session, self.keys.key(suffix), payload, timeout=timeout)]

    def close(self) -> None:
        for p in self._pubs.values():
            p.undeclare()
        self._sub.undeclare()
        self.session.close()
