"""view: a Foxglove WebSocket server showing one robot live, in 3D, in a loop of its own (live.py,
docs/recording-and-evaluation.md)."""

from __future__ import annotations

import argparse
import importlib.util
from typing import Any

DEFAULT_PORT = 8765  # Foxglove's own default for a WebSocket data source


def add_options(p: argparse.ArgumentParser) -> None:
    """The view's own options."""
    p.add_argument("--host", default="127.0.0.1", help="address to serve on (0.0.0.0: every interface)")
    p.add_argument("--port", type=int, default=DEFAULT_PORT, help=f"port (default {DEFAULT_PORT}; 0: any free one)")


def missing_sdk() -> str:
    """Why the view cannot run here ("" when it can): foxglove-sdk is the `view` extra."""
    if importlib.util.find_spec("foxglove") is None:
        return "the live view needs the foxglove-sdk package: pip install 'phasmid[view]'"
    return ""


def own_loop(svc: Any, args: argparse.Namespace) -> int:
    """Serve until stopped."""
    if why := missing_sdk():
        svc.log("error", "view_unavailable", why)
        print(f"view: {why}", flush=True)
        return 2
    from .live import run

    return run(svc, args.host, args.port)
