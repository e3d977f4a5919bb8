"""ground: the ground ahead of the front legs, sensed by the head's antennae (node.py)."""

from __future__ import annotations

from typing import Any

from .params import GroundParams as Params  # noqa: F401 - the node's parameters (shared/runtime/node.py)


def build(ctx: Any) -> Any:
    """The node for this run (shared/runtime/node.py)."""
    from .node import GroundNode

    return GroundNode(ctx)
