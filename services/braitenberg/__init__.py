"""braitenberg: camera -> the spiking Braitenberg vehicle -> the control interface (node.py)."""

from __future__ import annotations

from typing import Any

from .params import BraitenbergParams as Params  # noqa: F401 - the node's parameters (shared/runtime/node.py)


def build(ctx: Any) -> Any:
    """The node for this run (shared/runtime/node.py)."""
    from .node import BraitenbergNode

    return BraitenbergNode(ctx)
