"""sweep: a joint-sweep commander that stands in for the leg layers (node.py)."""

from __future__ import annotations

import argparse
from typing import Any

from .params import SweepParams as Params  # noqa: F401 - the node's parameters (shared/runtime/node.py)


def add_options(p: argparse.ArgumentParser) -> None:
    """The sweep node's own options."""
    p.add_argument("--stand", type=float, help="seconds of standing before the sweep (sweep.stand)")
    p.add_argument("--per-leg", type=float, help="seconds per leg (sweep.per_leg)")
    p.add_argument("--hold", action="store_true", help="never sweep: stand still (sweep.hold)")


def options_settings(a: argparse.Namespace) -> list[str]:
    """The configuration the options stand for."""
    return ([f"sweep.stand={a.stand}"] if a.stand is not None else []) + (
        [f"sweep.per_leg={a.per_leg}"] if a.per_leg is not None else []) + (["sweep.hold=true"] if a.hold else [])


def build(ctx: Any) -> Any:
    """The node for this run (shared/runtime/node.py)."""
    from .node import SweepNode

    return SweepNode(ctx)
