"""The built motor network on disk: Nengo's builder costs ~9 s for six legs on every start, and
its output depends only on the configuration, the seed, the leg and the code.

One file per leg (a leg's neurons do not depend on which other legs a process runs, see
``network.describe``), named by a digest of everything the build depends on: the motor and gait
configuration, the seed, the step, the leg, the versions of Nengo and NumPy, and the source of
the modules that describe and build the network. A changed input is a new file, never a stale
one. Files are written atomically (a temporary name, then a rename), so processes starting side
by side at worst build the same leg twice.
"""

from __future__ import annotations

import functools
import hashlib
import os
import tempfile
import zipfile
from collections.abc import Callable
from pathlib import Path

import msgspec
import nengo
import numpy as np

from phasmid.shared.settings.config import Config
from phasmid.shared.world import robot as R

from . import executor, network
from .executor import Parameters, build_model, built_parameters
from .params import MotorParams

# The code whose change changes the built network.
_SOURCES = (network.__file__, executor.__file__, R.__file__)


def cache_dir() -> Path:
    """``$PHASMID_CACHE_DIR``, else ``$XDG_CACHE_HOME/phasmid``, else ``~/.cache/phasmid``; ``motor/`` below it."""
    base = os.environ.get("PHASMID_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "phasmid")
    return Path(base) / "motor"


@functools.cache
def _code_digest() -> bytes:
    """The versions and source the build depends on (read once per process)."""
    h = hashlib.sha256(f"{nengo.__version__} {np.__version__}".encode())
    for src in _SOURCES:
        h.update(Path(src).read_bytes())
    return h.digest()


def leg_key(leg: int, cfg: Config, motor: MotorParams) -> str:
    """The digest naming leg ``leg``'s built network under ``cfg`` and the node's parameters."""
    h = hashlib.sha256(_code_digest())
    h.update(msgspec.json.encode([motor, cfg.gait, cfg.run.seed, cfg.time.snn_dt, leg]))
    return h.hexdigest()[:24]


def _save(path: Path, params: Parameters) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.stem, suffix=".tmp.npz")
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez(f, **params)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _load(path: Path) -> Parameters | None:
    try:
        with np.load(path) as z:
            return {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile):
        return None  # missing or unreadable (a half-written file from a killed process): build again


def leg_parameters(legs: tuple[int, ...], cfg: Config, motor: MotorParams, use_cache: bool = True,
                   say: Callable[[str], None] = lambda _s: None) -> tuple[Parameters, list[int]]:
    """The fast executor's parameters of ``legs`` (primitives in leg order, as ``describe``
    orders them) and the legs that had to be built (not found in the cache).

    The missing legs are built together in one network (one Nengo build costs about what one
    leg's does) and split per leg, two primitives each, for the cache."""
    paths = {leg: cache_dir() / f"leg{leg}-{leg_key(leg, cfg, motor)}.npz" for leg in legs}
    per_leg = {leg: _load(paths[leg]) if use_cache else None for leg in legs}
    missing = tuple(leg for leg in legs if per_leg[leg] is None)
    if missing:
        where = f" (cached in {cache_dir()} for the next start)" if use_cache else ""
        say(f"building the motor network of legs {list(missing)}{where}")
        mn = network.describe(missing, motor, cfg.gait, cfg.run.seed)
        params = built_parameters(mn, build_model(mn, cfg.time.snn_dt))
        for i, leg in enumerate(missing):
            per_leg[leg] = {k: v[2 * i:2 * i + 2] for k, v in params.items()}  # swing and stance of this leg
            if use_cache:
                _save(paths[leg], per_leg[leg])  # type: ignore[arg-type]
    return {k: np.concatenate([per_leg[leg][k] for leg in legs]) for k in per_leg[legs[0]]}, list(missing)  # type: ignore[index]
