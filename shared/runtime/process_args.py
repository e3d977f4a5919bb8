"""The command line every service process shares: configuration file, overrides, process name.

A service fetches the run's configuration from the bus at start (``shared/settings/run_config.py``):
its launcher gives it only the way onto the bus (``--bus-json``) and the digest to expect. A
user starting a service by hand may give ``--config FILE`` and ``--set section.key=value``;
those must then agree with the configuration the run serves, if one is served.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Callable
from pathlib import Path

import msgspec

from phasmid.shared.settings.config import Config, ConfigError, build_config, config_from_json
from phasmid.shared.settings.run_config import FETCH_EXPECTED_WITHIN, FETCH_OPTIONAL_WITHIN, ConfigMismatch, fetch, join


def ensure_runtime_dir() -> None:
    """SAPIEN's Vulkan loader wants XDG_RUNTIME_DIR; give it a private one when it is unset."""
    if os.environ.get("XDG_RUNTIME_DIR"):
        return
    path = f"/tmp/phasmid-runtime-{os.getuid()}"
    os.makedirs(path, mode=0o700, exist_ok=True)
    os.environ["XDG_RUNTIME_DIR"] = path


def add_config_arguments(p: argparse.ArgumentParser) -> None:
    """``--config``, ``--set``, ``--router`` (or ``$PHASMID_ROUTER``), ``--robot``, ``--zenoh-config``."""
    p.add_argument("--config", metavar="FILE", help="TOML configuration file")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override one configuration value (repeatable)")
    p.add_argument("--config-json", help=argparse.SUPPRESS)
    p.add_argument("--bus-json", help=argparse.SUPPRESS)  # this host's bus section (a launcher's child)
    p.add_argument("--router", action="append", metavar="ENDPOINT", help="zenoh router endpoint(s) to connect to")
    p.add_argument("--robot", help="robot id (key prefix phasmid/<robot>/)")
    p.add_argument("--zenoh-config", metavar="FILE",
                   help="zenoh configuration file (json5) for TLS, credentials, access control ($PHASMID_ZENOH_CONFIG)")
    add_dataflow_argument(p)


def add_dataflow_argument(p: argparse.ArgumentParser) -> None:
    """``--dataflow FILE``: the run's dataflow (a file extending phasmid's; docs/dataflow.md)."""
    p.add_argument("--dataflow", metavar="FILE", help="the run's dataflow: a file that extends phasmid's own, adding, "
                   "replacing or removing nodes (default: phasmid's)")


def config_from_args(a: argparse.Namespace) -> Config:
    """The configuration the parsed arguments describe."""
    extra = list(a.overrides)
    if getattr(a, "bus_json", None):
        extra.append("bus=" + a.bus_json)
    # the environment (containers) counts only where no launcher gave the child its bus
    env = {} if getattr(a, "bus_json", None) or a.config_json else os.environ
    router = a.router or ([env["PHASMID_ROUTER"]] if env.get("PHASMID_ROUTER") else None)
    if router:
        extra.append("bus.connect=" + json.dumps(router))
    zenoh_file = a.zenoh_config or env.get("PHASMID_ZENOH_CONFIG")
    if zenoh_file:
        if not Path(zenoh_file).is_file():
            raise ConfigError(f"zenoh configuration file {zenoh_file} does not exist")
        extra.append("bus.zenoh_config=" + json.dumps(str(Path(zenoh_file).resolve())))
    if a.robot:
        extra.append(f"bus.robot={a.robot}")
    if getattr(a, "dataflow", None):
        extra.append("dataflow=" + json.dumps(str(Path(a.dataflow).resolve())))
    if a.config_json:
        base = config_from_json(a.config_json)
        return build_config(a.config, extra, base=msgspec.to_builtins(base))
    return build_config(a.config, extra)


# Overrides of these say how this host reaches the bus, not what the run is (not in the digest).
HOST_LOCAL = ("bus.connect", "bus.listen", "bus.mode", "bus.zenoh_config")


def has_own_config(a: argparse.Namespace) -> bool:
    """True when the command line gives a configuration of its own (not just the way onto the bus)."""
    run_wide = [o for o in a.overrides if o.split("=", 1)[0].strip() not in HOST_LOCAL]
    return bool(a.config or a.config_json or run_wide or getattr(a, "dataflow", None))


NodeOptions = Callable[[Config, argparse.Namespace],
                       tuple[Callable[[argparse.ArgumentParser], None], Callable[[argparse.Namespace], list[str]]]]


def parse_service_args(name: str, argv: list[str] | None = None,
                       extra: Callable[[argparse.ArgumentParser], None] | None = None,
                       join_run: bool = True, node_options: NodeOptions | None = None
                       ) -> tuple[Config, argparse.Namespace]:
    """Parse a process's command line and take the run's configuration from the bus
    (``join_run``); exits with a one-line message on a bad or mismatching configuration.
    ``node_options``: given the run's configuration (the served one, else this process's own),
    the options of the nodes it hosts and the configuration overrides they stand for (``--hold``
    is ``sweep.hold=true``), applied like ``--set``: the nodes, and so their options, are known
    only once the run's dataflow is."""
    p = argparse.ArgumentParser(prog=f"phasmid-{name}", description=f"phasmid {name} process")
    add_config_arguments(p)
    p.add_argument("--name", default=name, help="process name (liveliness token, log topic)")
    p.add_argument("--expect-digest", help=argparse.SUPPRESS)  # the run configuration its launcher serves
    if extra:
        extra(p)
    a, rest = p.parse_known_args(argv) if node_options else (p.parse_args(argv), [])
    try:
        cfg = config_from_args(a)
        found = None
        if join_run:
            within = FETCH_EXPECTED_WITHIN if a.expect_digest else FETCH_OPTIONAL_WITHIN
            found = fetch(cfg.bus, within, persist=bool(a.expect_digest))
        if node_options:
            add, settings = node_options(found.config if found else cfg, a)
            own = argparse.ArgumentParser(prog=p.prog, parents=[], add_help=False)
            add(own)
            b = own.parse_args(rest)
            vars(a).update(vars(b))
            if more := settings(a):
                a.overrides = [*more, *a.overrides]
                cfg = config_from_args(a)
        if join_run:
            cfg = join(cfg, found, explicit=has_own_config(a), expect=a.expect_digest, who=a.name)
    except (ConfigError, ConfigMismatch) as e:
        print(f"{name}: {e}", file=sys.stderr)
        raise SystemExit(2) from e
    return cfg, a
