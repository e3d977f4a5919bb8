"""``phasmid view``: the live view beside a running system, for Foxglove."""

from __future__ import annotations

import argparse
import os
from typing import Any

import msgspec

from phasmid.shared.settings.config import Config

from ..options import command
from ..orchestration.services import VIEW_PORT
from .layout import SHIPPED as LAYOUT_FILE


def register(sub: Any) -> None:
    """The ``view`` command and its options."""
    vw = command(sub, "view", cmd_view, "a Foxglove WebSocket server showing the running robot live, in 3D")
    vw.add_argument("--host", default="127.0.0.1", help="address to serve on (0.0.0.0: every interface)")
    vw.add_argument("--port", type=int, default=VIEW_PORT, help=f"port (default {VIEW_PORT})")


def cmd_view(cfg: Config, a: argparse.Namespace) -> int:
    """The view node in this process, through the host entry (it joins the run the bus serves)."""
    from phasmid.shared.runtime.host import host_main

    print(f"layout for Foxglove: {LAYOUT_FILE} (phasmid layout --robot {cfg.bus.robot} writes one for this robot)",
          flush=True)
    argv = ["--nodes", "view", "--name", f"view-{os.getpid()}", "--host", a.host, "--port", str(a.port),
            "--bus-json", msgspec.json.encode(cfg.bus).decode()]  # its own name beside `phasmid up --view`'s
    if a.own_config:  # what this command was told must agree with the run it joins
        argv += [x for o in a.overrides for x in ("--set", o)] + (["--config", a.config] if a.config else [])
    return host_main(argv)
