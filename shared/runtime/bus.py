"""Zenoh sessions, typed publishers and validating subscribers.

``open_session`` builds a session from ``BusConfig`` (router endpoints from configuration, no
multicast scouting, so two runs on one machine never mix). Publishers block rather than drop
(a recorder must get every message); subscribers decode with validation and hand bad input to a
rejection callback instead of raising.
"""

from __future__ import annotations

import ctypes
import json
import sys
import threading
import time
from collections.abc import Callable
from typing import Any, TypeVar

import zenoh

from phasmid.shared.runtime import bundle
from phasmid.shared.runtime.codec import Decoder, Rejection, encode
from phasmid.shared.runtime.run_identity import foreign_run, run_attachment
from phasmid.shared.runtime.timing import Sections
from phasmid.shared.schema import messages as m
from phasmid.shared.schema.keys import ROOT, Keys, keys_of
from phasmid.shared.schema.topics import topic_for
from phasmid.shared.settings.config import BusConfig, ConfigError

T = TypeVar("T")
RejectFn = Callable[[str, Rejection], None]

MESSAGE_OVERHEAD = 65_536  # bytes of a zenoh message beside its payload: key expression, headers
_log_initialised = False


def zenoh_config(bus: BusConfig, mode: str | None = None, listen: list[str] | None = None) -> zenoh.Config:
    """A zenoh configuration for this bus (``mode``/``listen`` override the bus's own)."""
    global _log_initialised
    if not _log_initialised:
        zenoh.init_log_from_env_or("error")
        _log_initialised = True
    try:  # the user's file first, phasmid's settings on top of it
        conf = zenoh.Config.from_file(bus.zenoh_config) if bus.zenoh_config else zenoh.Config()
    except (zenoh.ZError, OSError) as e:
        raise ConfigError(f"zenoh configuration {bus.zenoh_config}: {e}") from e
    conf.insert_json5("mode", json.dumps(mode or bus.mode))
    conf.insert_json5("scouting/multicast/enabled", "false")
    eps = bus.listen if listen is None else listen
    if (mode or bus.mode) == "router":
        conf.insert_json5("listen/endpoints", json.dumps(eps or bus.connect))
        conf.insert_json5("adminspace", json.dumps({"enabled": True, "permissions": {"read": True, "write": False}}))
    else:
        conf.insert_json5("connect/endpoints", json.dumps(bus.connect))
        if eps:
            conf.insert_json5("listen/endpoints", json.dumps(eps))
        elif (mode or bus.mode) == "peer":
            conf.insert_json5("listen/endpoints", json.dumps(peer_listeners(bus, conf)))
    # zenoh reassembles a message up to this size (its default is 1 GiB) and drops a larger one
    # on arrival, the link staying up. Twice the codec's limit: a payload somewhat too big still
    # reaches the codec, which names it in a rejected_input event; a huge one never takes memory.
    conf.insert_json5("transport/link/rx/max_message_size", str(2 * bus.max_payload + MESSAGE_OVERHEAD))
    # A router that is not up yet must not make the process fail: keep trying to connect.
    conf.insert_json5("connect/timeout_ms", "-1")
    conf.insert_json5("connect/exit_on_failure", "false")
    return conf


def peer_listeners(bus: BusConfig, conf: zenoh.Config) -> list[str]:
    """Where a peer listens so others can reach it directly: an ephemeral port on loopback when
    the router is there (a run's own bus), on every interface otherwise. Over TLS only when the
    bus is TLS (never a plaintext listener beside it): with the file's listening certificate, or
    none at all (the peer is then reached through the links it opens)."""
    local = all(e.split("/", 1)[-1].startswith(("127.0.0.1:", "localhost:")) for e in bus.connect)
    host = "127.0.0.1" if local else "0.0.0.0"
    if any(e.startswith(("tls/", "quic/")) for e in bus.connect):
        has_certificate = json.loads(conf.get_json("transport/link/tls/listen_certificate")) is not None
        return [f"tls/{host}:0"] if has_certificate else []
    return [f"tcp/{host}:0"]


def open_session(bus: BusConfig, mode: str | None = None, wait_router: float = 10.0) -> zenoh.Session:
    """Open a zenoh session on this bus. Always close it (``with`` or ``close()``).

    A client or peer waits up to ``wait_router`` seconds until it is connected to a router, so
    what it declares and publishes next reaches the others (zenoh keeps retrying after that).
    """
    conf = zenoh_config(bus, mode)
    if (mode or bus.mode) == "router":
        return zenoh.open(conf)
    # a client's open itself waits until a router accepts it (for ever: connect/timeout_ms -1),
    # as when a TLS router refuses its certificate: say so once while it keeps trying
    opened: list[zenoh.Session] = []
    failed: list[BaseException] = []

    def open_it() -> None:
        try:
            opened.append(zenoh.open(conf))
        except BaseException as e:  # handed to the caller's thread
            failed.append(e)

    opener = threading.Thread(target=open_it, name="zenoh-open", daemon=True)
    opener.start()
    opener.join(wait_router)
    still_opening = opener.is_alive()
    if still_opening:
        _say_no_router(bus, wait_router)
        opener.join()
    if failed:
        raise failed[0]
    if not still_opening and not wait_connected(opened[0], wait_router):
        _say_no_router(bus, wait_router)
    return opened[0]


def _say_no_router(bus: BusConfig, waited: float) -> None:
    # zenoh keeps trying; say once why nothing arrives yet (a refused handshake is only in zenoh's log)
    print(f"phasmid: no router answered on {', '.join(bus.connect)} within {waited:g} s (still trying): "
          "is it running, and does it accept this process's credentials (--zenoh-config)?",
          file=sys.stderr, flush=True)


def alive_names(session: zenoh.Session, keys: Keys, timeout: float = 0.5) -> set[str]:
    """Names of the processes whose liveliness tokens are present now.

    A session that has just connected learns the others' tokens over a few milliseconds, and
    a liveliness get answers at once with what is known, so ask repeatedly for ``timeout``."""
    names: set[str] = set()
    deadline = time.monotonic() + timeout
    while True:
        for r in session.liveliness().get(keys.alive_all, timeout=timeout):
            if r.ok is not None:
                names.add(str(r.ok.key_expr).rsplit("/", 1)[-1])
        if time.monotonic() >= deadline:
            return names
        time.sleep(0.05)


class AliveWatch:
    """The names of the processes whose liveliness tokens are present, kept current by a
    liveliness subscriber (with history: the tokens declared before it count too).

    Waiting on it sees a process the moment its token arrives; polling ``alive_names`` saw it
    only at the end of a 0.3 s round (start-up took 0.4 s more for that: docs/architecture.md,
    Launching)."""

    def __init__(self, session: zenoh.Session, keys: Keys) -> None:
        self._names: set[str] = set()
        self._changes = 0
        self._cond = threading.Condition()
        self._sub = session.liveliness().declare_subscriber(keys.alive_all, self._on_change, history=True)

    def _on_change(self, sample: zenoh.Sample) -> None:
        keep_thread_state()
        name = str(sample.key_expr).rsplit("/", 1)[-1]
        with self._cond:
            if sample.kind == zenoh.SampleKind.PUT:
                self._names.add(name)
            else:
                self._names.discard(name)
            self._changes += 1
            self._cond.notify_all()

    def names(self) -> set[str]:
        """The names present now."""
        with self._cond:
            return set(self._names)

    def wait(self, timeout: float) -> set[str]:
        """The names present once the next change came, or after ``timeout`` s without one."""
        with self._cond:
            seen = self._changes
            self._cond.wait_for(lambda: self._changes != seen, timeout)
            return set(self._names)

    def close(self) -> None:
        self._sub.undeclare()

    def __enter__(self) -> AliveWatch:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def wait_connected(session: zenoh.Session, timeout: float) -> bool:
    """True once the session has a router (or a peer) to talk to."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if list(session.info.routers_zid()) or list(session.info.peers_zid()):
            return True
        time.sleep(0.02)
    return False


QUERYABLE_FIND_WITHIN = 2.0  # s a fresh session may take to hear of a queryable declared elsewhere


def query(session: zenoh.Session, key: str, payload: bytes | str | None = None, timeout: float = 10.0,
          find_within: float = QUERYABLE_FIND_WITHIN, every_reply: bool = False) -> list[zenoh.Reply]:
    """The replies of ``key``'s queryables, asked once they are known.

    A session that just opened may not have heard yet of a queryable declared by another process;
    a get sent then goes nowhere and returns no reply. So wait (at most ``find_within`` s) until
    the querier matches one, and ask once (a request such as adding an object is not repeated).
    """
    # every_reply: each matching queryable's answer, not one per key (queryables that reply on
    # the query's own key, as the status ones do, would otherwise be merged into one reply)
    querier = (session.declare_querier(key, target=zenoh.QueryTarget.ALL, consolidation=zenoh.ConsolidationMode.NONE,
                                       timeout=timeout) if every_reply else session.declare_querier(key, timeout=timeout))
    try:
        deadline = time.monotonic() + find_within
        while not querier.matching_status.matching and time.monotonic() < deadline:
            time.sleep(0.01)
        return list(querier.get(payload=payload))
    finally:
        querier.undeclare()


def encoding_for(key: str) -> zenoh.Encoding:
    """JSON with the topic's schema name (``application/json;phasmid.JointState``), so any zenoh
    subscriber can tell what a payload is; plain JSON for a key no topic declares."""
    parts = key.split("/", 2)
    t = topic_for(parts[2]) if len(parts) == 3 and parts[0] == ROOT else None
    return zenoh.Encoding.APPLICATION_JSON.with_schema(m.schema_name(t.type)) if t else zenoh.Encoding.APPLICATION_JSON


class TypedPublisher:
    """Publishes msgspec messages as JSON on one key (the encoding names the schema), each
    sample with the run's id attached (``run_id``, shared/runtime/run_identity.py)."""

    def __init__(self, session: zenoh.Session, key: str, run_id: str = "") -> None:
        self.key = key
        self._pub = session.declare_publisher(
            key,
            encoding=encoding_for(key),
            congestion_control=zenoh.CongestionControl.BLOCK,
        )
        self._attachment = run_attachment(run_id)

    def put(self, msg: Any) -> bytes:
        """Encode and publish; returns the bytes sent."""
        data = encode(msg)
        self._pub.put(data, attachment=self._attachment)
        return data

    def wait_matched(self, timeout: float) -> bool:
        """True once a subscriber somewhere matches this key (within ``timeout`` s)."""
        deadline = time.monotonic() + timeout
        while not self._pub.matching_status.matching:
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.01)
        return True

    def put_bytes(self, data: bytes) -> None:
        """Publish already-encoded bytes (a re-send)."""
        self._pub.put(data, attachment=self._attachment)

    def undeclare(self) -> None:
        self._pub.undeclare()


_thread_state = threading.local()


def keep_thread_state() -> None:
    """Keep this (zenoh) thread's Python thread state from one callback to the next.

    A direct callback (``Callback(..., indirect=False)``) runs on zenoh's own receive thread,
    which has no Python thread state: each call made a fresh one and destroyed it on return,
    mapping and unmapping its 16 KiB frame stack every time (measured: 6,631 mmap calls for
    6,557 messages, against 76 with this; one message's callback cost ~40 µs more CPU, and
    the walking loop made ~6,600 such calls per second across its processes). One extra
    ``PyGILState_Ensure``, never released, keeps the state for the thread's life; a fresh state
    has an empty ``threading.local``, so this happens once per thread."""
    if not getattr(_thread_state, "kept", False):
        ctypes.pythonapi.PyGILState_Ensure()
        _thread_state.kept = True


def subscribe(session: zenoh.Session, key: str, t: type[T], on_message: Callable[[str, T], None],
              on_reject: RejectFn, max_payload: int, sections: Sections | None = None,
              bundles: bool = True, run_id: str = "") -> list[zenoh.Subscriber]:
    """Subscribe to ``key`` (may be a wildcard); valid messages go to ``on_message(key, msg)``
    (decoding time charged to ``sections`` as ``decode``), whether they come as samples of their
    own or (``bundles``) inside the bundles of the nodes that publish them (shared/runtime/bundle.py).
    Undeclare every subscriber returned."""
    decoder = Decoder(t, max_payload)

    def callback(sample: zenoh.Sample) -> None:
        keep_thread_state()
        deliver(sample, decoder, on_message, on_reject, sections, run_id)

    subs = [session.declare_subscriber(key, zenoh.handlers.Callback(callback, indirect=False))]
    keys = keys_of(key)
    if bundles and keys is not None:
        wanted = zenoh.KeyExpr(key)

        def decoder_for(item_key: str) -> Decoder | None:
            return decoder if wanted.intersects(zenoh.KeyExpr(item_key)) else None

        subs += [subscribe_bundles(session, keys, c, decoder_for, on_message, on_reject, max_payload, sections, run_id)
                 for c in bundle.carriers(keys, key)]
    return subs


def subscribe_bundles(session: zenoh.Session, keys: Keys, key_expr: str, decoder_for: Callable[[str], Decoder | None],
                      on_message: Callable[[str, Any], None], on_reject: RejectFn, max_payload: int,
                      sections: Sections | None = None, run_id: str = "") -> zenoh.Subscriber:
    """Subscribe to bundles on ``key_expr``: each item ``decoder_for`` has a decoder for goes, decoded,
    to ``on_message(item key, msg)``; the others are not decoded."""
    unpacker = bundle.Unpacker(keys, max_payload)

    def on_bundle(sample: zenoh.Sample) -> None:
        keep_thread_state()
        if not is_nudge(sample):
            bundle.deliver(sample, unpacker, decoder_for, on_message, on_reject, sections, run_id)

    return session.declare_subscriber(key_expr, zenoh.handlers.Callback(on_bundle, indirect=False))


NUDGE = b"phasmid-inbox-nudge"  # the attachment of a session-local sample that wakes a blocked wait (shared/runtime/inbox.py)


def is_nudge(sample: zenoh.Sample) -> bool:
    """True for an inbox's wake-up sample: no message, never handed to a subscriber's handler."""
    attachment = sample.attachment
    return attachment is not None and attachment.to_bytes() == NUDGE


def deliver(sample: zenoh.Sample, decoder: Decoder, on_message: Callable[[str, Any], None], on_reject: RejectFn,
            sections: Sections | None = None, run_id: str = "") -> None:
    """Decode one sample: the message to ``on_message(key, msg)``, bad input and a sample of
    another run than ``run_id`` to ``on_reject`` (decoding time charged to ``sections`` as
    ``decode``); an inbox's nudge is skipped."""
    if is_nudge(sample):
        return
    k = str(sample.key_expr)
    if (foreign := foreign_run(sample, run_id)) is not None:
        on_reject(k, foreign)
        return
    t0 = time.perf_counter()
    msg, rejection = decoder.decode(sample.payload.to_bytes())
    if sections is not None:
        sections.add("decode", time.perf_counter() - t0)
    if rejection is not None:
        on_reject(k, rejection)
    else:
        on_message(k, msg)
