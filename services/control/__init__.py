"""control: the high-level control interface that arbitrates command sources (node.py)."""

from __future__ import annotations

from typing import Any


def build(ctx: Any) -> Any:
    """The node for this run (shared/runtime/node.py)."""
    from .node import ControlNode

    return ControlNode(ctx)
