"""Fuzzing a real run: generated payloads on every key its processes consume (``make fuzz``).

A run's processes are started as users start them (``phasmid run`` in lockstep, ``phasmid up`` in
realtime) and a fuzzer joins their bus. It learns real payloads from the bus, inside the
processes' bundles too (the corpus), and sends, drawn by Hypothesis from the run's seed: garbage
bytes, random JSON, deep nesting, real messages with a field of the wrong type, huge or
non-finite numbers, real messages of an earlier tick of the run, real messages with an
unreachable tick, real messages sent again byte for byte, bundles mixing good and bad items, made-up keys, and
queries with bad payloads. What is judged: no process exits, none wedges, memory stays bounded,
and in lockstep the ``sim/joints`` the sim publishes are byte-identical to an unfuzzed run with
the same seed (bad input costs nothing).

What it never sends: a well-formed message with a tick the run is about to reach, on a key a
process consumes, other than a byte-identical copy of one the run already sent; nor a well-formed
``experiment/end`` or command of its own (both are taken whatever their tick: an end ends the
run, a command drives it). No check can tell those from the real publisher's; access control
(who may put on which key) is what keeps them out, not validation. On a command source that no
run publishes on (CMD_SOURCES), a release stands for the real message: it changes nothing
there, whatever its tick, so its old-tick and duplicate copies go out well-formed.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections import Counter, defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import msgspec
import zenoh
from hypothesis import HealthCheck, Phase, given, seed, settings
from hypothesis import strategies as st

from phasmid.cli.orchestration.launcher import free_port, wait_listening
from phasmid.shared.runtime.bundle import Unpacker
from phasmid.shared.runtime.bus import open_session
from phasmid.shared.schema.keys import Keys
from phasmid.shared.schema.messages import MAX_TICK, ControlCommand
from phasmid.shared.schema.topics import topic_for
from phasmid.shared.settings.config import build_config
from phasmid.shared.world import robot as R

# the kinds made from a real message of the run (the others are built from nothing)
REAL_KINDS = ("wrong_type", "extreme", "non_finite", "old_tick", "unreachable_tick", "duplicate")
KINDS = ("garbage", "json", "deep", "wrong_type", "extreme", "non_finite", "old_tick", "unreachable_tick",
         "duplicate", "bundle_mixed", "unknown_key", "query")
OLD_BY = 100  # ticks behind the newest one seen: far behind every consumer (they keep 8 to 16)
UNREACHABLE_TICK = 10**11  # valid for the schema (MAX_TICK 10^12), beyond any run's tick horizon
QUERIED = ("sim/world", "status/sim", "run/config")  # the queryables a run serves
WRITABLE_AS_IT_COMES = ("control/cmd/*", "experiment/end")  # taken when they come: only invalid ones are sent
KEPT_TICKS = 400  # ticks of real messages kept per key: old ticks are real ones of this run
MEMORY_GROWTH_MB = 150.0  # most a process's proportional set size may grow while fuzzed


CMD_SOURCES = ("cli", "fuzz")  # command sources no run publishes on: control/cmd/* is fuzzed on these


def targets_of(statuses: dict[str, dict]) -> dict[str, list[str]]:
    """The keys a run's processes read from the bus (their status's ``bus_inputs``; what a
    process's own nodes hand each other in memory is not there), each with the processes that
    read it; a wildcard stands for its keys: every leg, or the command sources in CMD_SOURCES."""
    out: dict[str, set[str]] = defaultdict(set)
    for process, body in statuses.items():
        for pattern in body.get("bus_inputs", []):
            if pattern == "**":
                continue
            if pattern == "control/cmd/*":
                keys = [f"control/cmd/{s}" for s in CMD_SOURCES]
            elif "*" in pattern:
                keys = [pattern.replace("*", str(i)) for i in range(R.LEG_COUNT)]
            else:
                keys = [pattern]
            for k in keys:
                out[k].add(process)
    return {k: sorted(v) for k, v in sorted(out.items())}


class Corpus:
    """Real payloads seen on the bus, inside bundles too (in lockstep every per-tick output travels
    in its process's bundle): per key the newest few and, for old ticks, one real message of each of
    the last ``KEPT_TICKS`` ticks; and the newest tick seen."""

    def __init__(self, session: zenoh.Session, keys: Keys, max_payload: int = 4_000_000) -> None:
        self.keys = keys
        self.samples: dict[str, list[bytes]] = defaultdict(list)
        self.by_tick: dict[str, dict[int, bytes]] = defaultdict(dict)
        self.bundle_keys: set[str] = set()
        self.newest_tick = 0
        self._lock = threading.Lock()
        self._unpacker = Unpacker(keys, max_payload)
        self._sub = session.declare_subscriber(keys.all, self._on)

    def _on(self, s: zenoh.Sample) -> None:
        key, data = str(s.key_expr), s.payload.to_bytes()
        if self.keys.suffix(key).startswith("bundle/"):
            with self._lock:
                self.bundle_keys.add(self.keys.suffix(key))
        for item_key, item in self._unpacker.expand(key, data, lambda _k, _r: None):
            self._learn(self.keys.suffix(item_key), item)

    def _learn(self, suffix: str, data: bytes) -> None:
        t = _typed(suffix)
        if t is None or suffix.startswith(("log/", "recording/", "bundle/")) or len(data) > 200_000:
            return
        try:  # real messages only (what another fuzzer or a test put is not a model)
            tick = getattr(msgspec.json.decode(data, type=t), "tick", None)
        except (msgspec.ValidationError, msgspec.DecodeError, RecursionError, OverflowError, ValueError):
            return
        with self._lock:
            kept = self.samples[suffix]
            kept.append(data)
            del kept[:-4]
            if isinstance(tick, int):
                self.newest_tick = max(self.newest_tick, tick)
                ticks = self.by_tick[suffix]
                ticks.setdefault(tick, data)  # the first copy: the one consumers keep
                if len(ticks) > KEPT_TICKS:
                    del ticks[min(ticks)]

    def real(self, suffix: str) -> bytes | None:
        """A real message of ``suffix`` seen on the bus, else a command source's release
        (``release_for``), else None."""
        with self._lock:
            kept = self.samples.get(suffix)
            return kept[0] if kept else release_for(suffix)

    def real_of_tick_before(self, suffix: str, tick: int) -> bytes | None:
        """A real message of ``suffix`` from a tick at or before ``tick`` (None: none kept)."""
        with self._lock:
            ticks = self.by_tick.get(suffix, {})
            old = [t for t in ticks if t <= tick]
            return ticks[max(old)] if old else None

    def seen(self, suffix: str, data: bytes) -> bool:
        """Whether ``data`` is byte for byte a real message of ``suffix`` already on the bus."""
        with self._lock:
            return data in self.by_tick.get(suffix, {}).values() or data in self.samples.get(suffix, ())

    def close(self) -> None:
        self._sub.undeclare()


# --- payloads -------------------------------------------------------------------------------

HUGE = st.sampled_from([10**30, -(10**30), 2**64, 1e308, -1e308, 1.8e10, 1e300, 5e-324, MAX_TICK + 1])
NON_FINITE = st.sampled_from([b"NaN", b"Infinity", b"-Infinity", b"1e400", b"-1e400"])


def _plan(kind: str, **fields: st.SearchStrategy) -> st.SearchStrategy[dict[str, Any]]:
    """What one payload of ``kind`` is drawn from: only the fields that kind uses (drawing the
    others too made generation the fuzzer's bottleneck beside a lockstep run)."""
    return st.fixed_dictionaries({"kind": st.just(kind), "target": st.integers(0, 2**20), **fields})


PATH = st.integers(0, 2**20)  # a leaf of the real message, taken modulo their number
CONTENT = st.integers(0, 2**64 - 1)  # seeds the bulky content (JSON values, bytes): drawing those with
# Hypothesis itself cost ~1.3 ms a payload, five times what a lockstep run left the fuzzer
PLAN = st.one_of(
    _plan("garbage", content=CONTENT),
    _plan("json", content=CONTENT),
    _plan("deep", depth=st.integers(200, 5000), flag=st.booleans()),
    _plan("wrong_type", path=PATH, content=CONTENT),
    _plan("extreme", path=PATH, huge=HUGE),
    _plan("non_finite", path=PATH, non_finite=NON_FINITE),
    _plan("old_tick", old_by=st.integers(0, 1000)),
    _plan("unreachable_tick", far_tick=st.integers(UNREACHABLE_TICK, MAX_TICK)),
    _plan("duplicate"),
    _plan("bundle_mixed", bundle_key=st.integers(0, 2**20), old_by=st.integers(0, 1000), content=CONTENT,
          bundle_tick=st.one_of(st.sampled_from(["old", "unreachable"]), st.integers(-5, 2**70))),
    _plan("unknown_key", content=CONTENT),
    _plan("query", content=CONTENT, flag=st.booleans()),
)

EXTREMES = [None, True, False, 0, -1, 2**63, -(2**63), 10**30, 1e308, -1e308, 5e-324, "", "\u0000", "x" * 300]


def json_value(rng: random.Random, depth: int = 0) -> Any:
    """A random JSON value (nested at most 4 deep), extremes among its leaves."""
    roll = rng.random()
    if depth < 4 and roll < 0.25:
        return [json_value(rng, depth + 1) for _ in range(rng.randrange(6))]
    if depth < 4 and roll < 0.45:
        return {"".join(rng.choices("abctikq_", k=rng.randrange(1, 8))): json_value(rng, depth + 1)
                for _ in range(rng.randrange(6))}
    return rng.choice([rng.choice(EXTREMES), rng.randint(-(2**40), 2**40), rng.uniform(-1e6, 1e6),
                       "".join(rng.choices("abc xyz/{}[]\"", k=rng.randrange(12)))])


def _pick(options: list | tuple, index: int) -> Any:
    return options[index % len(options)]


def _paths(value: Any, prefix: tuple = ()) -> list[tuple]:
    """Every path to a leaf of a decoded JSON value."""
    if isinstance(value, dict):
        return [p for k, v in value.items() for p in _paths(v, (*prefix, k))] or [prefix]
    if isinstance(value, list):
        return [p for i, v in enumerate(value[:8]) for p in _paths(v, (*prefix, i))] or [prefix]
    return [prefix]


def _set(value: Any, path: tuple, new: Any) -> Any:
    if not path:
        return new
    value[path[0]] = _set(value[path[0]], path[1:], new)
    return value


def _typed(suffix: str) -> type | None:
    t = topic_for(suffix)
    return t.type if t else None


def _accepted(suffix: str, data: bytes, corpus: Corpus) -> bool:
    """Whether a consumer could take ``data`` as the real message: valid for the topic's type
    with no tick, or a tick the run has not left behind and can still reach."""
    t = _typed(suffix)
    if t is None:
        return False
    try:
        msg = msgspec.json.decode(data, type=t)
    except (msgspec.ValidationError, msgspec.DecodeError, RecursionError, OverflowError, ValueError):
        return False
    if any(zenoh.KeyExpr(w).intersects(zenoh.KeyExpr(suffix)) for w in WRITABLE_AS_IT_COMES):
        return True  # taken whatever its tick
    tick = getattr(msg, "tick", None)
    return tick is None or corpus.newest_tick - OLD_BY < tick < UNREACHABLE_TICK


RELEASE = msgspec.json.encode(ControlCommand(release=True))


def release_for(suffix: str) -> bytes | None:
    """What stands for a real message on a command source that no run publishes on
    (CMD_SOURCES): a release, "nothing from me", which changes nothing where the source holds no
    command, whatever its tick; None for other keys."""
    return RELEASE if suffix in {f"control/cmd/{s}" for s in CMD_SOURCES} else None


def _harmless(suffix: str, data: bytes, corpus: Corpus) -> bool:
    """A release on a command source that has sent no real command: it gives up what the source
    never held."""
    if release_for(suffix) is None or corpus.samples.get(suffix):
        return False
    try:
        return msgspec.json.decode(data, type=ControlCommand).release
    except (msgspec.ValidationError, msgspec.DecodeError, RecursionError, OverflowError, ValueError):
        return False


def _spoiled(data: bytes) -> bytes:
    """The same message in a list: the wrong type for every topic."""
    return b"[" + data + b"]"


BATCH = 2000  # payloads per Hypothesis run
PER_EXAMPLE = 25  # payloads per Hypothesis example: its own cost per example (~0.7 ms) shared


class _RunOver(Exception):
    """The run ended: stop drawing."""


@dataclass
class Sent:
    """What one fuzzing pass sent, per key and kind, and one payload of each (key, kind) as sent."""

    by_key_kind: Counter = field(default_factory=Counter)  # (key, kind) -> payloads
    # (key, kind) -> payloads made from a real message of the run (mutated, an earlier tick's, sent again)
    real_by_key_kind: Counter = field(default_factory=Counter)
    samples: dict[tuple[str, str], bytes] = field(default_factory=dict)  # (kind, key) -> the first sent
    errors: int = 0  # sends zenoh refused (the run already stopping)

    @property
    def by_kind(self) -> Counter:
        return _per_kind(self.by_key_kind)

    @property
    def real_by_kind(self) -> Counter:
        return _per_kind(self.real_by_key_kind)

    @property
    def total(self) -> int:
        return sum(self.by_key_kind.values())


def _per_kind(by_key_kind: Counter) -> Counter:
    """(key, kind) counts summed per kind."""
    out: Counter = Counter()
    for (_key, kind), n in by_key_kind.items():
        out[kind] += n
    return out


PER_KEY_KINDS = ("garbage", "json", "deep", "wrong_type", "extreme", "non_finite", "old_tick", "unreachable_tick",
                 "duplicate")  # sent on the run's consumed keys in turn (the others pick their own keys)
MADE_UP_KEYS = "(made-up keys)"


class Fuzzer:
    """Sends the generated payloads on a run's bus, on ``targets`` (the keys the run reads from
    it): each kind of PER_KEY_KINDS goes to the targets in turn, so every key gets every kind."""

    def __init__(self, session: zenoh.Session, keys: Keys, corpus: Corpus, rate: float, targets: list[str]) -> None:
        self.session = session
        self.keys = keys
        self.corpus = corpus
        self.targets = targets
        self.interval = 1.0 / rate
        self.sent = Sent()
        self._turn: Counter = Counter()  # kind -> payloads of it sent so far (the next target)
        self._pubs: dict[str, zenoh.Publisher] = {}
        self._next = time.monotonic()

    def _put(self, suffix: str, data: bytes, kind: str, from_real: bool = False) -> None:
        key = self.keys.key(suffix)
        pub = self._pubs.get(key)
        if pub is None:
            if len(self._pubs) > 512:  # made-up keys: a bounded number of publishers
                for p in self._pubs.values():
                    p.undeclare()
                self._pubs.clear()
            # never to this session's own corpus subscriber: it learns from the run alone
            pub = self._pubs[key] = self.session.declare_publisher(key, allowed_destination=zenoh.Locality.REMOTE)
        now = time.monotonic()
        if now < self._next:
            time.sleep(self._next - now)
        self._next = max(self._next + self.interval, time.monotonic() - 1.0)
        try:
            if kind == "query":
                self.session.get(key, lambda _r: None, payload=data, timeout=1.0,
                                 allowed_destination=zenoh.Locality.REMOTE)
            else:
                pub.put(data)
        except zenoh.ZError:
            self.sent.errors += 1
            return
        self.sent.samples.setdefault((kind, suffix), data)
        counted = MADE_UP_KEYS if kind == "unknown_key" else suffix
        self.sent.by_key_kind[(counted, kind)] += 1
        if from_real:
            self.sent.real_by_key_kind[(counted, kind)] += 1

    def one(self, plan: dict[str, Any]) -> None:
        """Build one payload from a drawn ``plan`` (PLAN) and the corpus, and send it."""
        kind = plan["kind"]
        suffix = _pick(self.targets, self._turn[kind])
        self._turn[kind] += 1
        real = self.corpus.real(suffix)
        rng = random.Random(plan.get("content", 0))
        if kind == "garbage":
            data = rng.randbytes(rng.randrange(513))
        elif kind == "json":
            data = json.dumps(json_value(rng)).encode()
        elif kind == "deep":
            depth = plan["depth"]
            data = b'{"a":' * depth + b"1" + b"}" * depth if plan["flag"] else b"[" * depth
        elif kind == "unknown_key":
            suffix = "fuzz/" + "/".join("".join(rng.choices("abcdefgh0123_", k=rng.randrange(1, 12)))
                                        for _ in range(rng.randrange(1, 5)))
            data = json.dumps(json_value(rng)).encode()
        elif kind == "query":
            suffix = _pick(QUERIED, plan["target"])
            data = rng.randbytes(rng.randrange(257)) if plan["flag"] else json.dumps(json_value(rng)).encode()
        elif kind == "bundle_mixed":
            self._bundle(plan)
            return
        elif real is None:  # nothing real seen on this key yet: a broken object instead
            data = b'{"tick": ' + kind.encode()
        else:
            data = self._mutated(plan, kind, suffix, real, rng)
        from_real = real is not None and bool(self.corpus.samples.get(suffix)) and kind in REAL_KINDS
        # a real message sent again, byte for byte, is harmless in any order: consumers keep one copy
        if (kind != "query" and not self.corpus.seen(suffix, data) and not _harmless(suffix, data, self.corpus)
                and _accepted(suffix, data, self.corpus)):
            data, from_real = _spoiled(data), False
        self._put(suffix, data, kind, from_real)

    def _old_tick(self, plan: dict[str, Any]) -> int:
        if self.corpus.newest_tick < OLD_BY:
            return UNREACHABLE_TICK  # nothing is old yet
        return max(0, self.corpus.newest_tick - OLD_BY - plan["old_by"])

    def _mutated(self, plan: dict[str, Any], kind: str, suffix: str, real: bytes, rng: random.Random) -> bytes:
        value = json.loads(real)
        if kind == "duplicate":
            return real  # the real bytes again
        if kind == "old_tick":  # a real message of an earlier tick of this run, as it was sent
            earlier = self.corpus.real_of_tick_before(suffix, self._old_tick(plan))
            untimed = isinstance(value, dict) and value.get("tick") is None
            if earlier is None and untimed and self.corpus.samples.get(suffix):
                earlier = real  # messages without a tick (a person's commands): the oldest one kept
            if earlier is not None:
                return earlier
        if kind in ("old_tick", "unreachable_tick") and isinstance(value, dict) and "tick" in value:
            value["tick"] = self._old_tick(plan) if kind == "old_tick" else plan["far_tick"]
            return json.dumps(value).encode()
        path = _pick(_paths(value), plan["path"])
        if kind == "non_finite":
            marker = "__fuzz_non_finite__"
            return json.dumps(_set(value, path, marker)).encode().replace(f'"{marker}"'.encode(), plan["non_finite"])
        new = plan["huge"] if kind == "extreme" else json_value(rng)
        return json.dumps(_set(value, path, new)).encode()

    def _bundle(self, plan: dict[str, Any]) -> None:
        keys = [*sorted(self.corpus.bundle_keys), "bundle/fuzz/legs-motor", "bundle/fuzz/sim"]
        suffix = _pick(keys, plan["bundle_key"])
        items: dict[str, Any] = {}
        rng = random.Random(plan["content"])
        for _ in range(rng.randrange(1, 7)):
            item, good, junk = rng.choice(self.targets), rng.random() < 0.5, json_value(rng)
            real = self.corpus.real(item)
            if real is not None and good:  # a good item: real, with an old tick
                value = json.loads(real)
                if isinstance(value, dict) and "tick" in value:
                    value["tick"] = self._old_tick(plan)
                data = json.dumps(value).encode()
                if _accepted(item, data, self.corpus):
                    data = _spoiled(data)
                items[item] = msgspec.Raw(data)
            else:
                items[item] = msgspec.Raw(json.dumps(junk).encode())
        tick = {"old": self._old_tick(plan), "unreachable": UNREACHABLE_TICK}.get(plan["bundle_tick"], plan["bundle_tick"])
        self._put(suffix, msgspec.json.encode({"tick": tick, "items": items}), "bundle_mixed")

    def run(self, count: int, seed_value: int, until: threading.Event) -> Sent:
        """Send ``count`` payloads (fewer when ``until`` is set first), drawn in batches of
        ``BATCH`` examples, each batch seeded from ``seed_value``: Hypothesis keeps a tree of
        every example it drew, which grows slower to search with every one."""
        done = 0
        batch = 0
        while done < count and not until.is_set():
            n = min(BATCH, count - done)
            with contextlib.suppress(_RunOver):
                self._batch(-(-n // PER_EXAMPLE), seed_value * 1_000_003 + batch, until)
            done += n
            batch += 1
        return self.sent

    def _batch(self, count: int, seed_value: int, until: threading.Event) -> None:
        # the plan is drawn whatever the corpus holds (Hypothesis requires draws that do not
        # depend on outside state); the corpus only shapes what a plan becomes
        @seed(seed_value)
        @settings(max_examples=count, database=None, phases=[Phase.generate], deadline=None,
                  suppress_health_check=list(HealthCheck), report_multiple_bugs=False)
        @given(st.lists(PLAN, min_size=PER_EXAMPLE, max_size=PER_EXAMPLE))
        def send(plans: list[dict[str, Any]]) -> None:
            for plan in plans:
                if until.is_set():
                    raise _RunOver
                self.one(plan)

        send()

    def close(self) -> None:
        for p in self._pubs.values():
            p.undeclare()


# --- the run's processes -------------------------------------------------------------------------

def processes_on(port: int) -> list[int]:
    """PIDs of live processes whose command line names the run's port."""
    marker = f"127.0.0.1:{port}".encode()
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                if marker in (d / "cmdline").read_bytes():
                    out.append(int(d.name))
            except OSError:
                continue
    return out


class PeakMemory:
    """Each process's largest proportional set size, sampled every half second meanwhile."""

    def __init__(self, pids: list[int]) -> None:
        self.pids = pids
        self.before = pss_mb(pids)
        self.peak = dict(self.before)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, daemon=True)
        self._thread.start()

    def _loop(self) -> None:
        while not self._stop.wait(0.5):
            for pid, mb in pss_mb(self.pids).items():
                self.peak[pid] = max(self.peak.get(pid, 0.0), mb)

    def growth(self, names: dict[int, str]) -> dict[str, float]:
        """Peak less the first sample, per process name (MB)."""
        self._stop.set()
        self._thread.join(timeout=3)
        return {names.get(pid, str(pid)): round(self.peak[pid] - mb, 1) for pid, mb in self.before.items()}


def pss_mb(pids: list[int]) -> dict[int, float]:
    """Each process's proportional set size (MB)."""
    out = {}
    for pid in pids:
        try:
            for line in Path(f"/proc/{pid}/smaps_rollup").read_text().splitlines():
                if line.startswith("Pss:"):
                    out[pid] = int(line.split()[1]) / 1024
        except (OSError, ValueError):
            continue
    return out


class StatusWatch:
    """The processes' status (per-key inputs taken and rejected, pids), asked every second."""

    def __init__(self, session: zenoh.Session, keys: Keys) -> None:
        self.session, self.keys = session, keys
        self.last: dict[str, dict] = {}
        self.pids: dict[str, set[int]] = defaultdict(set)  # process -> every pid it answered from
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, daemon=True)
        self._thread.start()

    def _on(self, reply: zenoh.Reply) -> None:
        if reply.ok is not None:
            try:
                body = json.loads(reply.ok.payload.to_bytes())
                with self._lock:
                    self.last[body["process"]] = body
                    self.pids[body["process"]].add(int(body["pid"]))
            except (ValueError, KeyError, TypeError):
                pass

    def ask(self) -> dict[str, dict]:
        """Ask every process now and wait for the answers; the newest status of each."""
        with contextlib.suppress(zenoh.ZError):
            for reply in self.session.get(self.keys.key("status/*"), target=zenoh.QueryTarget.ALL,
                                          consolidation=zenoh.ConsolidationMode.NONE, timeout=2.0):
                self._on(reply)
        with self._lock:
            return {p: dict(b) for p, b in self.last.items()}

    def _loop(self) -> None:
        while not self._stop.wait(1.0):
            try:
                self.session.get(self.keys.key("status/*"), self._on, target=zenoh.QueryTarget.ALL,
                                 consolidation=zenoh.ConsolidationMode.NONE, timeout=1.0)
            except zenoh.ZError:
                return

    def restarted(self) -> dict[str, int]:
        """Per process, how many times it answered from a new pid (a restart)."""
        with self._lock:
            return {p: len(pids) - 1 for p, pids in self.pids.items() if len(pids) > 1}

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=3)


def consumed(targets: dict[str, list[str]], before: dict[str, dict], after: dict[str, dict]) -> dict[str, dict[str, int]]:
    """Per target key, what its consumers took and rejected between two status snapshots."""
    out = {}
    for key, processes in targets.items():
        taken = rejected = 0
        for p in processes:
            now = after.get(p, {}).get("inputs", {}).get(key, {})
            then = before.get(p, {}).get("inputs", {}).get(key, {})
            taken += now.get("taken", 0) - then.get("taken", 0)
            rejected += now.get("rejected", 0) - then.get("rejected", 0)
        out[key] = {"taken": taken, "rejected": rejected}
    return out


@dataclass
class Verdict:
    """One fuzzed run, judged."""

    deployment: str
    mode: str
    sent: Sent
    targets: dict[str, list[str]]  # key -> the processes that read it from the bus
    inputs: dict[str, dict[str, int]]  # key -> what its consumers took and rejected while fuzzed
    crashes: dict[str, int]  # per process: exits and restarts while fuzzed
    wedges: int  # 1 when the run did not finish (lockstep) or stopped walking (realtime)
    memory_growth_mb: dict[str, float]
    real_keys: set[str] = field(default_factory=set)  # target keys a real message was seen on
    identical: bool | None = None  # lockstep: sim/joints byte-identical to the unfuzzed run
    ticks_compared: int | None = None  # lockstep: the fuzzed run's sim/joints payloads compared
    walked_m: float | None = None  # realtime: distance walked while fuzzed
    detail: str = ""

    @property
    def name(self) -> str:
        return f"{self.deployment}/{self.mode}"

    @property
    def passed(self) -> bool:
        bounded = all(g < MEMORY_GROWTH_MB for g in self.memory_growth_mb.values())
        return not self.crashes and self.wedges == 0 and bounded and self.identical is not False

    def unreached(self) -> list[str]:
        """Target keys some per-key kind was never sent on, or whose consumers rejected nothing
        (so no fuzzed payload was read from the bus there)."""
        return [k for k in self.targets
                if any(self.sent.by_key_kind[(k, kind)] == 0 for kind in PER_KEY_KINDS)
                or self.inputs.get(k, {}).get("rejected", 0) == 0]

    def as_dict(self) -> dict:
        keys = {}
        for k, consumers in self.targets.items():
            keys[k] = {"consumers": consumers,
                       "sent": {kind: self.sent.by_key_kind[(k, kind)] for kind in KINDS if self.sent.by_key_kind[(k, kind)]},
                       "from_real": {kind: n for (key, kind), n in sorted(self.sent.real_by_key_kind.items()) if key == k},
                       # no real message on the key (experiment/end before the run's end): the kinds
                       # made from one send a broken object there instead
                       "real_seen": k in self.real_keys or release_for(k) is not None,
                       **self.inputs.get(k, {"taken": 0, "rejected": 0})}
        others = Counter()
        for (k, kind), n in self.sent.by_key_kind.items():
            if k not in self.targets:
                others[f"{kind} {k}" if kind != "unknown_key" else f"{kind}"] += n
        return {"deployment": self.deployment, "mode": self.mode, "payloads": self.sent.total,
                "by_kind": dict(sorted(self.sent.by_kind.items())),
                "from_real_by_kind": dict(sorted(self.sent.real_by_kind.items())),
                "keys": keys, "other_payloads": dict(sorted(others.items())),
                "rejected": sum(v["rejected"] for v in self.inputs.values()),
                "taken": sum(v["taken"] for v in self.inputs.values()),
                "unreached_keys": self.unreached(), "crashes": self.crashes, "wedges": self.wedges,
                "memory_growth_mb": self.memory_growth_mb, "identical_sim_joints": self.identical,
                "ticks_compared": self.ticks_compared,
                "walked_m": self.walked_m, "passed": self.passed, "detail": self.detail}

    def write_samples(self, folder: Path) -> None:
        """One payload of each kind per key, as sent: ``<kind>/<key with / as %>.bin``."""
        for (kind, key), data in self.sent.samples.items():
            path = folder / self.deployment / self.mode / kind / (key.replace("/", "%") + ".bin")
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(data)


def _names(pids: list[int]) -> dict[int, str]:
    out = {}
    for pid in pids:
        try:
            cmd = (Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0"))
        except OSError:
            continue
        if b"--name" in cmd:
            name = cmd[cmd.index(b"--name") + 1].decode()
        else:  # the launcher and the router: the module they run
            name = cmd[cmd.index(b"-m") + 1].decode().rsplit(".", 1)[-1] if b"-m" in cmd else str(pid)
        out[pid] = name
    return out


def _exits(pids: list[int], names: dict[int, str]) -> dict[str, int]:
    """The processes of ``pids`` that are gone, by name."""
    gone: Counter = Counter()
    for pid in pids:
        if not Path(f"/proc/{pid}").exists():
            gone[names.get(pid, str(pid))] += 1
    return dict(gone)


def _restarts(status: StatusWatch, output: str) -> dict[str, int]:
    """Per process, its restarts: seen as a new pid in its status, or in the launcher's output
    ("<name> exited ...; restarting it"), whichever saw more."""
    said = Counter(line.split()[0] for line in output.splitlines() if "restarting it" in line)
    return dict(Counter(status.restarted()) | said)


def _crashes(exits: dict[str, int], restarts: dict[str, int]) -> dict[str, int]:
    out = Counter(exits)
    out.update(restarts)
    return dict(sorted(out.items()))


def sim_joints(recording_dir: Path) -> list[bytes]:
    """The ``sim/joints`` payloads of a run folder's recording, in order."""
    from mcap.reader import make_reader

    out = []
    for path in sorted(recording_dir.glob("*.mcap")):
        with open(path, "rb") as f:
            for _s, _c, msg in make_reader(f).iter_messages(topics=["phasmid/lauron/sim/joints"], log_time_order=True):
                out.append(msg.data)
    return out


DEPLOYMENTS = ("layers", "packed")
MODES = ("lockstep", "realtime")
RUN_SETTINGS = ("--set", "sim.camera.enabled=false")


def _fresh(run_dir: Path) -> Path:
    """``run_dir`` emptied: a recording left by an earlier profile would gain a segment, not be replaced."""
    shutil.rmtree(run_dir, ignore_errors=True)
    return run_dir


def lockstep_run(run_dir: Path, seed_value: int, duration: float, port: int, deployment: str = "packed") -> subprocess.Popen:
    """``phasmid run forward`` on its own router at ``port`` (a fuzzer joins it there), in a fresh ``run_dir``."""
    _fresh(run_dir)
    return subprocess.Popen([sys.executable, "-m", "phasmid.cli.main", "run", "forward", "--deployment", deployment,
                             *RUN_SETTINGS, "--seed", str(seed_value), "--duration", f"{duration:g}",
                             "--run-dir", str(run_dir), "--listen", f"tcp/127.0.0.1:{port}"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _finished(run_dir: Path, output: str, stopped: bool = False) -> bool:
    """Whether ``phasmid run`` ran all its ticks (or, ``stopped``: until the fuzzer stopped it
    with SIGINT) and judged them; its verdict, pass or fail, is about the walk, not the run."""
    metrics = run_dir / "metrics.json"
    if not metrics.exists():
        return False
    by = json.loads(metrics.read_text()).get("stopped_by")
    return (by == "SIGINT" if stopped else by is None) and "verdict:" in output


def reference_joints(work: Path, seed_value: int, duration: float) -> list[bytes]:
    """The sim/joints of an unfuzzed lockstep run (packed; per layer they are the same bytes)."""
    port = free_port()
    ref = lockstep_run(work / "reference", seed_value, duration, port)
    out, _ = ref.communicate(timeout=900)
    if not _finished(work / "reference", out):
        raise RuntimeError(f"the unfuzzed run failed:\n{out[-3000:]}")
    return sim_joints(work / "reference")


def fuzz_lockstep(work: Path, count: int, seed_value: int = 3, duration: float = 4.0, rate: float = 1500.0,
                  reference: list[bytes] | None = None, deployment: str = "packed") -> Verdict:
    """A lockstep run fuzzed with ``count`` payloads on the keys it reads from the bus, against an
    unfuzzed one with the same seed (``reference``: its sim/joints, when already at hand)."""
    if reference is None:
        reference = reference_joints(work, seed_value, duration)
    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    run_dir = work / deployment / "lockstep"
    run = lockstep_run(run_dir, seed_value, duration, port, deployment)
    output: list[str] = []
    reader = threading.Thread(target=lambda: output.extend(iter(run.stdout.readline, "")), daemon=True)
    reader.start()
    if not wait_listening(ep, 60):
        run.kill()
        raise RuntimeError("the fuzzed run's router never listened:\n" + "".join(output))
    cfg = build_config(overrides=[f'bus.connect=["{ep}"]'])
    keys = Keys(cfg.bus.robot)
    ended = threading.Event()
    threading.Thread(target=lambda: (run.wait(), ended.set()), daemon=True).start()
    exits: dict[str, int] = {}
    try:
        with open_session(cfg.bus) as session:
            corpus = Corpus(session, keys)
            status = StatusWatch(session, keys)
            while corpus.newest_tick < 20 and not ended.is_set():  # the run has started: a corpus to mutate
                time.sleep(0.1)
            pids = processes_on(port)
            names = _names(pids)
            memory = PeakMemory(pids)
            before = status.ask()
            targets = targets_of(before)
            fuzzer = Fuzzer(session, keys, corpus, rate, list(targets))
            sent = fuzzer.run(count, seed_value, ended)
            real_keys = {k for k in targets if corpus.samples.get(k)}
            stopped = not ended.is_set()
            after = status.ask() if stopped else status.last
            growth = memory.growth(names)
            if stopped:  # every payload sent: the rest of the run would prove nothing more
                exits = _exits(pids, names)
                run.send_signal(signal.SIGINT)
            fuzzer.close()
            ended.wait(900)
            status.close()
            corpus.close()
    finally:
        if run.poll() is None:  # the harness failed: the run must not outlive it
            run.send_signal(signal.SIGINT)
            try:
                run.wait(timeout=60)
            except subprocess.TimeoutExpired:
                run.kill()
    reader.join(timeout=5)
    text = "".join(output)
    finished = _finished(run_dir, text, stopped)
    fuzzed = sim_joints(run_dir) if finished else []
    wedged = int(not finished and "stalled" in text)
    if not finished and not wedged and not exits:
        exits = {"phasmid run": 1}
    return Verdict(deployment, "lockstep", sent, targets, consumed(targets, before, after),
                   _crashes(exits, _restarts(status, text)), wedged, growth, real_keys=real_keys,
                   identical=bool(fuzzed) and fuzzed == reference[:len(fuzzed)], ticks_compared=len(fuzzed),
                   detail=f"{len(fuzzed)} sim/joints payloads, the first of {len(reference)} unfuzzed"
                   f"{' (stopped once every payload was sent)' if stopped else ''}; run exit {run.returncode}"
                   + ("" if finished else "\n" + text[-3000:]))


def fuzz_realtime(work: Path, count: int, seed_value: int = 3, rate: float = 400.0, deployment: str = "packed") -> Verdict:
    """``phasmid up`` walking forward in realtime while fuzzed with ``count`` payloads on the
    keys it reads from the bus."""
    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    up = subprocess.Popen([sys.executable, "-m", "phasmid.cli.main", "up", "--deployment", deployment, "--router", ep,
                           "--run-dir", str(_fresh(work / deployment / "realtime")), *RUN_SETTINGS,
                           "--set", f"run.seed={seed_value}"],
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    output: list[str] = []
    ready = threading.Event()

    def read() -> None:
        for line in iter(up.stdout.readline, ""):
            output.append(line)
            if "Ctrl-C stops" in line:
                ready.set()

    threading.Thread(target=read, daemon=True).start()
    if not ready.wait(120):
        up.kill()
        raise RuntimeError("phasmid up did not get ready:\n" + "".join(output))
    cfg = build_config(overrides=[f'bus.connect=["{ep}"]'])
    keys = Keys(cfg.bus.robot)
    never = threading.Event()
    pids = processes_on(port)
    names = _names(pids)
    try:
        with open_session(cfg.bus) as session:
            corpus = Corpus(session, keys)
            status = StatusWatch(session, keys)
            hold = max(10.0, count / rate + 5.0)
            subprocess.run([sys.executable, "-m", "phasmid.cli.main", "cmd", "forward", "--hold", f"{hold:g}",
                            "--router", ep], check=True, timeout=30, capture_output=True)
            time.sleep(2.0)  # the gait starts
            x0 = _x(corpus)
            memory = PeakMemory(pids)
            before = status.ask()
            targets = targets_of(before)
            fuzzer = Fuzzer(session, keys, corpus, rate, list(targets))
            sent = fuzzer.run(count, seed_value, never)
            real_keys = {k for k in targets if corpus.samples.get(k)}
            time.sleep(1.0)
            after = status.ask()
            walked = _x(corpus) - x0
            growth = memory.growth(names)
            exits = _exits(pids, names)
            fuzzer.close()
            status.close()
            corpus.close()
    finally:
        up.send_signal(signal.SIGINT)
        try:
            up.wait(timeout=60)
        except subprocess.TimeoutExpired:
            up.kill()
    text = "".join(output)
    crashes = _crashes(exits, _restarts(status, text))
    # walking on: at least a third of the unfuzzed speed (~0.15 m/s forward) on average
    wedged = int(walked < 0.05 * (count / rate))
    return Verdict(deployment, "realtime", sent, targets, consumed(targets, before, after), crashes, wedged, growth,
                   real_keys=real_keys, walked_m=round(walked, 3), detail=text[-2000:] if crashes else "")


def _x(corpus: Corpus) -> float:
    real = corpus.samples.get("sim/pose")
    return json.loads(real[-1])["pose"]["position"]["x"] if real else 0.0


def report(verdicts: list[Verdict]) -> str:
    """A table of what was sent and how the runs took it."""
    lines = ["run                payloads  keys  unreached  rejected    taken  crashes  wedges  identical  walked  memory (MB, most)"]
    for v in verdicts:
        grow = max(v.memory_growth_mb.values(), default=0.0)
        inputs = v.as_dict()
        lines.append(f"{v.name:<18} {v.sent.total:>8}  {len(v.targets):>4}  {len(v.unreached()):>9}  "
                     f"{inputs['rejected']:>8}  {inputs['taken']:>7}  {sum(v.crashes.values()):>7}  {v.wedges:>6}  "
                     f"{'-' if v.identical is None else v.identical!s:>9}  "
                     f"{'-' if v.walked_m is None else f'{v.walked_m:.2f} m':>6}  {grow:.1f}")
    kinds: Counter = Counter()
    real: Counter = Counter()
    for v in verdicts:
        kinds.update(v.sent.by_kind)
        real.update(v.sent.real_by_kind)
    lines.append("by kind: " + ", ".join(f"{k} {n}" for k, n in sorted(kinds.items())))
    lines.append("of them made from a real message of the run: " + ", ".join(f"{k} {n}" for k, n in sorted(real.items())))
    for v in verdicts:
        if v.unreached():
            lines.append(f"{v.name}: not reached: {', '.join(v.unreached())}")
    return "\n".join(lines)


def summary(verdicts: list[Verdict], payloads: int, seed_value: int) -> dict:
    """``runs/fuzz/summary.json``: every run, and the totals the docs quote."""
    return {"payloads_asked": payloads, "seed": seed_value,
            "payloads": sum(v.sent.total for v in verdicts),
            "passed": all(v.passed for v in verdicts),
            "runs": [v.as_dict() for v in verdicts]}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--payloads", type=int, default=100_000, help="in all, split between the four runs")
    p.add_argument("--seed", type=int, default=3)
    p.add_argument("--out", default="runs/fuzz", help="folder for the runs, summary.json and samples/")
    p.add_argument("--results", help="also write the summary here, less the runs' logs (make fuzz: results/fuzz.json)")
    a = p.parse_args(argv)
    work = Path(a.out)
    work.mkdir(parents=True, exist_ok=True)
    lock_n = a.payloads * 3 // 10  # per deployment: lockstep sends faster beside its run
    real_n = a.payloads // 2 - lock_n
    rate = 1500.0
    # simulated s enough for the payloads (the fuzzer stops the run once it has sent them): a
    # fuzzed packed run went 1.3x realtime here, and the fuzzer got ~1,000 a s beside it
    duration = max(20.0, lock_n / 400)
    reference = reference_joints(work, a.seed, duration)
    verdicts = []
    for deployment in DEPLOYMENTS:
        verdicts.append(fuzz_lockstep(work, lock_n, a.seed, duration=duration, rate=rate, reference=reference,
                                      deployment=deployment))
        verdicts.append(fuzz_realtime(work, real_n, a.seed, deployment=deployment))
    body = summary(verdicts, a.payloads, a.seed)
    (work / "summary.json").write_text(json.dumps(body, indent=2) + "\n")
    if a.results:  # what the docs' figures come from (scripts/figures.py): the logs stay in the run folder
        short = {**body, "runs": [{k: v for k, v in r.items() if k != "detail"} for r in body["runs"]]}
        Path(a.results).parent.mkdir(parents=True, exist_ok=True)
        Path(a.results).write_text(json.dumps(short, indent=2) + "\n")
    _fresh(work / "samples")
    for v in verdicts:
        v.write_samples(work / "samples")
    print(report(verdicts))
    for v in verdicts:
        if not v.passed:
            print(f"{v.name}: FAILED\n{v.detail}", file=sys.stderr)
    print(f"details: {work / 'summary.json'}, one payload of each kind per key in {work / 'samples'}")
    return 0 if body["passed"] else 1


if __name__ == "__main__":
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    sys.exit(main())
