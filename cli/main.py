"""The ``phasmid`` command line (docs/README.md lists the commands; README.md shows them in use).

Each command lives in ``cli/commands/`` and registers its own options; what starts, watches and
secures processes is ``cli/orchestration/``. This module builds the parser from the commands and,
for those that take one, the run configuration they are given.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from phasmid.shared.runtime.process_args import config_from_args, has_own_config
from phasmid.shared.settings.config import DEFAULT_ROUTER, ConfigError
from phasmid.shared.settings.run_config import phasmid_version

from .commands import (
    bus_tools,
    compose,
    demo,
    evaluate,
    export_ros2,
    layout,
    new,
    recover,
    render,
    replay,
    run,
    secure,
    sweep,
    topics,
    up,
    view,
)
from .options import new_run_id, use_dataflow

# in the order `phasmid --help` lists them
COMMANDS = (up, bus_tools, recover, replay, view, secure, layout, run, sweep, evaluate, render, export_ros2, topics,
            compose, new, demo)


def build_parser() -> argparse.ArgumentParser:
    """The ``phasmid`` argument parser with every command's."""
    p = argparse.ArgumentParser(prog="phasmid", description="phasmid: spiking hexapod locomotion over Zenoh")
    p.add_argument("--version", action="version", version=f"phasmid {phasmid_version()}")
    # not required: a bare `phasmid` prints the help (main) instead of an argparse error
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    for module in COMMANDS:
        module.register(sub)
    return p


def _secure(a: argparse.Namespace) -> str | None:
    """``--secure FOLDER``: the services' identity and the router's from that folder, the bus over
    TLS; what is wrong, or None."""
    from .orchestration.security import SecureFolder, as_tls

    folder = SecureFolder(Path(a.secure))
    if why := folder.check():
        return why
    if a.zenoh_config:
        return "give --secure or --zenoh-config, not both"
    a.zenoh_config = str(folder.role("robot"))  # the services' identity; the router's is its own
    a.router_zenoh_config = str(folder.router)
    a.router = as_tls(a.router or [DEFAULT_ROUTER])
    a.listen = as_tls(a.listen) if a.listen else None
    return None


def main(argv: list[str] | None = None) -> int:
    """Run one ``phasmid`` command; the exit status."""
    parser = build_parser()
    a = parser.parse_args(argv)
    if a.command is None:
        parser.print_help()
        return 0
    if not a.needs_config:
        return a.func(None, a)
    # a configuration the user asked for, which must agree with a run this process joins
    a.own_config = bool(has_own_config(a) or getattr(a, "lockstep", False) or getattr(a, "world", None))
    if getattr(a, "secure", None) and (why := _secure(a)):
        print(f"phasmid {a.command}: {why}", file=sys.stderr)
        return 2
    extra = []
    if getattr(a, "lockstep", False):
        extra.append("time.mode=lockstep")
    elif mode := getattr(a, "time_mode", None):
        extra.append(f"time.mode={mode}")
    if getattr(a, "world", None):
        extra.append(f"sim.world={a.world}")
    if getattr(a, "named_bus_joins", False) and a.router:
        extra.append("run.isolated=false")  # --router joins that bus on purpose: no router of its own
    if getattr(a, "owns_run", None) and a.owns_run(a):
        extra.append(f"run.id={new_run_id()}")  # a launcher that owns a run names it; a joining one takes its name
    a.overrides = extra + a.overrides
    try:
        cfg = config_from_args(a)
    except ConfigError as e:
        print(f"phasmid: {e}", file=sys.stderr)
        return 2
    if (why := use_dataflow(cfg.dataflow)) is not None:
        print(f"phasmid {a.command}: {why}", file=sys.stderr)
        return 2
    return a.func(cfg, a)


if __name__ == "__main__":
    sys.exit(main())
