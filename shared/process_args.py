"""The command line every service process shares: configuration file, overrides, process name.

The launcher passes the run's resolved configuration as ``--config-json``; a user starting a
service by hand uses ``--config FILE`` and ``--set section.key=value``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Callable

import msgspec

from .config import Config, ConfigError, build_config, config_from_json


def ensure_runtime_dir() -> None:
    """SAPIEN's Vulkan loader wants XDG_RUNTIME_DIR; give it a private one when it is unset."""
    if os.environ.get("XDG_RUNTIME_DIR"):
        return
    path = f"/tmp/phasmid-runtime-{os.getuid()}"
    os.makedirs(path, mode=0o700, exist_ok=True)
    os.environ["XDG_RUNTIME_DIR"] = path


def add_config_arguments(p: argparse.ArgumentParser) -> None:
    """``--config``, ``--set``, ``--config-json``, ``--router``, ``--robot``."""
    p.add_argument("--config", metavar="FILE", help="TOML configuration file")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override one configuration value (repeatable)")
    p.add_argument("--config-json", help=argparse.SUPPRESS)
    p.add_argument("--router", action="append", metavar="ENDPOINT", help="zenoh router endpoint(s) to connect to")
    p.add_argument("--robot", help="robot id (key prefix phasmid/<robot>/)")


def config_from_args(a: argparse.Namespace) -> Config:
    """The configuration the parsed arguments describe."""
    extra = list(a.overrides)
    if a.router:
        extra.append("bus.connect=" + json.dumps(a.router))
    if a.robot:
        extra.append(f"bus.robot={a.robot}")
    if a.config_json:
        base = config_from_json(a.config_json)
        return build_config(a.config, extra, base=msgspec.to_builtins(base))
    return build_config(a.config, extra)


def parse_service_args(name: str, argv: list[str] | None = None,
                       extra: Callable[[argparse.ArgumentParser], None] | None = None
                       ) -> tuple[Config, argparse.Namespace]:
    """Parse a service's command line; exits with a clear message on a bad configuration."""
    p = argparse.ArgumentParser(prog=f"phasmid-{name}", description=f"phasmid {name} service")
    add_config_arguments(p)
    p.add_argument("--name", default=name, help="process name (liveliness token, log topic)")
    if extra:
        extra(p)
    a = p.parse_args(argv)
    try:
        cfg = config_from_args(a)
    except ConfigError as e:
        print(f"{name}: {e}", file=sys.stderr)
        raise SystemExit(2) from e
    return cfg, a
