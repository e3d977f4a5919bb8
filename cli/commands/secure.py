"""``phasmid secure init``: the certificates and zenoh files of access by role."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from ..options import command


def register(sub: Any) -> None:
    """The ``secure`` command and its options."""
    sc = command(sub, "secure", cmd_secure, "make the certificates and zenoh files of access by role (robot, operator, "
                 "viewer) over mutual TLS", config=False)
    sc.add_argument("action", choices=["init"])
    sc.add_argument("folder", help="where to write them (then: phasmid up --secure FOLDER)")
    sc.add_argument("--address", action="append", metavar="ADDR",
                    help="an address or host name the router is reached at (repeatable; default 127.0.0.1)")
    sc.add_argument("--days", type=int, default=365, help="how long the certificates are valid")


def cmd_secure(_cfg: None, a: argparse.Namespace) -> int:
    """Write an authority, the router's certificate and one per role, with their zenoh files."""
    from ..orchestration.security import ROLES, init

    folder = Path(a.folder)
    try:
        made = init(folder, a.address or ["127.0.0.1"], days=a.days)
    except (RuntimeError, OSError) as e:
        print(f"phasmid secure: {e}", file=sys.stderr)
        return 1
    print(f"wrote an authority, the router's certificate ({', '.join(a.address or ['127.0.0.1'])}) and one per role "
          f"({', '.join(ROLES)}) with their zenoh files to {folder}:\n"
          f"  phasmid up --secure {folder}                                  # the robot\n"
          f"  phasmid cmd forward --router tls/127.0.0.1:7447 --zenoh-config {made.role('operator')}\n"
          f"  phasmid echo sim/pose --router tls/127.0.0.1:7447 --zenoh-config {made.role('viewer')}")
    return 0
