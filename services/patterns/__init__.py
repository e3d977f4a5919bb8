"""patterns: the multi-leg coordination patterns (node.py, docs/patterns.md)."""

from __future__ import annotations

from typing import Any


def build(ctx: Any) -> Any:
    """The node for this run (shared/runtime/node.py)."""
    from .node import PatternsNode

    return PatternsNode(ctx)
