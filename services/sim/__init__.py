"""sim: SAPIEN physics and camera, the only owner of the world and of simulation time (node.py)."""

from __future__ import annotations

from typing import Any

CLOCK = True  # owns simulated time: the run's ticks are its ticks


def build(ctx: Any) -> Any:
    """The sim node for this run (SAPIEN is imported here, not when the dataflow is checked)."""
    from .node import SimNode

    return SimNode(ctx)
