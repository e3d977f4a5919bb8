"""legs-local: the leg-local swing and stance behaviours, posture, the Cruse rules (node.py)."""

from __future__ import annotations

import argparse
from typing import Any

from phasmid.shared.world import robot as R

from .params import PostureParams as Params  # noqa: F401 - the node's parameters (shared/runtime/node.py)

SECTION = "posture"  # its parameters' section: what they are, the posture behaviours
PER_LEG = True  # runs all six legs or a subset (legs-local-3, legs-local-0-3-4)


def add_options(p: argparse.ArgumentParser) -> None:
    """The legs-local node's own option."""
    p.add_argument("--disable-leg", type=R.leg_list, metavar="LEGS", help="hold these legs lifted, out of the gait: "
                   "2, or 0,5 (gait.disabled_legs)")


def options_settings(a: argparse.Namespace) -> list[str]:
    """The configuration the option stands for."""
    return [f"gait.disabled_legs={list(a.disable_leg)}"] if a.disable_leg else []


def build(ctx: Any) -> Any:
    """The node for this run (shared/runtime/node.py)."""
    from .node import LegsLocalNode

    return LegsLocalNode(ctx)
