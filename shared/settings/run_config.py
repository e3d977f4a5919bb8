"""One configuration per run, served on the bus (docs/deployment.md, one run configuration).

The launcher that owns a run (the one that started its router, or the first on the bus) serves
its resolved configuration on ``phasmid/<robot>/run/config``; every other process, on any host,
fetches it at start instead of receiving it on its command line. A process that was given a
configuration of its own (``--config``, ``--set``) must arrive at the same digest, and one of
another phasmid version is refused: the check that keeps two hosts from running two experiments.

The digest leaves out what is legitimately per host: where the process finds its router
(``bus.connect``, ``bus.listen``) and how it talks to it (``bus.mode``, ``bus.zenoh_config``).
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import os
import socket
import time

import msgspec
import zenoh

from phasmid.shared.runtime.bus import open_session, query
from phasmid.shared.schema.keys import Keys
from phasmid.shared.settings.config import BusConfig, Config

# s a process waits for the served configuration: when it was told one is served (a launcher's
# child, which asks again until then), when it joins a router that may serve one (phasmid up
# --no-router), and when it only looks whether one is (a process started by hand).
FETCH_EXPECTED_WITHIN = 30.0
FETCH_ROUTER_WITHIN = 10.0
FETCH_OPTIONAL_WITHIN = 1.0
QUERY_TIMEOUT = 5.0  # s one ask waits for its answers
QUERY_RETRY_PAUSE = 0.2  # s between asks while one is expected


class ServedConfig(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """What the run's owner answers on ``run/config``."""

    version: str
    digest: str
    owner: str  # host:pid of the launcher that serves it
    config: Config


class ConfigMismatch(RuntimeError):
    """This process's configuration or version is not the run's."""


def phasmid_version() -> str:
    """The installed distribution's version."""
    try:
        return importlib.metadata.version("phasmid")
    except importlib.metadata.PackageNotFoundError:
        return "unknown (not installed)"


def host_neutral(cfg: Config) -> Config:
    """``cfg`` without its per-host bus settings (what the digest covers)."""
    bus = msgspec.structs.replace(cfg.bus, connect=[], listen=[], mode=BusConfig().mode, zenoh_config="")
    return msgspec.structs.replace(cfg, bus=bus)


def config_digest(cfg: Config) -> str:
    """A short, stable digest of the run-wide part of a configuration."""
    data = msgspec.json.encode(host_neutral(cfg))
    return hashlib.sha256(data).hexdigest()[:16]


def served(cfg: Config) -> ServedConfig:
    """The reply a run's owner gives for ``cfg``."""
    return ServedConfig(version=phasmid_version(), digest=config_digest(cfg),
                        owner=f"{socket.gethostname()}:{os.getpid()}", config=cfg)


def serve(session: zenoh.Session, cfg: Config) -> zenoh.Queryable:
    """Declare the ``run/config`` queryable answering with ``cfg`` (undeclare it, or close the session)."""
    body = msgspec.json.encode(served(cfg))
    key = Keys(cfg.bus.robot).run_config

    def answer(q: zenoh.Query) -> None:
        q.reply(key, body)

    return session.declare_queryable(key, answer)


def with_local_bus(run: Config, local: Config) -> Config:
    """The run's configuration with this host's way onto the bus."""
    bus = msgspec.structs.replace(run.bus, connect=local.bus.connect, listen=local.bus.listen, mode=local.bus.mode,
                                  zenoh_config=local.bus.zenoh_config)
    return msgspec.structs.replace(run, bus=bus)


def fetch_with(session: zenoh.Session, robot: str, within: float, persist: bool = False) -> ServedConfig | None:
    """The configuration served on this session's bus, or None if nobody serves one.

    ``persist``: one is known to be served (a launcher's child), so ask again until ``within`` s
    have passed: on a loaded host a first ask can find the queryable and still get no answer
    (seen once in ~450 launcher runs). Asking is read-only, so repeating it is safe.
    Raises ConfigMismatch when two owners serve different configurations."""
    deadline = time.monotonic() + within
    while True:
        left = max(deadline - time.monotonic(), QUERY_RETRY_PAUSE)
        answers: dict[str, ServedConfig] = {}
        for reply in query(session, Keys(robot).run_config, timeout=QUERY_TIMEOUT, find_within=left):
            if reply.ok is None:
                continue
            try:
                s = msgspec.json.decode(reply.ok.payload.to_bytes(), type=ServedConfig)
            except Exception as e:  # any payload: malformed, of the wrong shape, nested too deeply
                raise ConfigMismatch(f"the run configuration served on the bus is not valid: {e}") from e
            answers[s.digest] = s
        if len(answers) > 1:
            raise ConfigMismatch("two runs serve a configuration on this bus: "
                                 + ", ".join(f"{s.owner} (digest {d})" for d, s in answers.items()))
        if answers or not persist or time.monotonic() >= deadline:
            return next(iter(answers.values()), None)
        time.sleep(QUERY_RETRY_PAUSE)


def fetch(bus: BusConfig, within: float, persist: bool = False) -> ServedConfig | None:
    """Open a session on ``bus`` just to fetch the served configuration (``persist``: fetch_with)."""
    with open_session(bus) as session:
        return fetch_with(session, bus.robot, within, persist)


def join(local: Config, found: ServedConfig | None, *, explicit: bool, expect: str | None = None,
         who: str = "this process") -> Config:
    """The configuration a process runs with, given what the bus serves.

    ``explicit``: the process was given a configuration of its own, which must match the run's.
    ``expect``: the digest the process's launcher told it to find. Raises ConfigMismatch with a
    one-line message naming both sides when they differ."""
    mine = phasmid_version()
    if found is None:
        if expect is not None:
            raise ConfigMismatch(f"{who}: no run configuration is served on {', '.join(local.bus.connect)} "
                                 f"(its launcher serves digest {expect})")
        return local
    if found.version != mine:
        raise ConfigMismatch(f"{who}: refusing to join: the run of {found.owner} is phasmid {found.version} "
                             f"(digest {found.digest}), this process is phasmid {mine}")
    if expect is not None and found.digest != expect:
        raise ConfigMismatch(f"{who}: refusing to join: the bus serves configuration digest {found.digest} "
                             f"({found.owner}), its launcher serves {expect}")
    if explicit:
        own = config_digest(local)
        if own != found.digest:
            raise ConfigMismatch(f"{who}: refusing to join: the run of {found.owner} has configuration digest "
                                 f"{found.digest}, this process's is {own} (phasmid {mine}); "
                                 f"drop --config/--set to take the run's")
    return with_local_bus(found.config, local)


def identity(cfg: Config) -> dict[str, str]:
    """The version and configuration digest a process shows in its status."""
    return {"version": phasmid_version(), "config_digest": config_digest(cfg)}
