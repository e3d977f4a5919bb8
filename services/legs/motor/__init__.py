"""legs-motor: the spiking swing and stance motor primitives of each leg (node.py)."""

from __future__ import annotations

import argparse
from typing import Any

PER_LEG = True  # runs all six legs or a subset (legs-local-3, legs-local-0-3-4)


def add_options(p: argparse.ArgumentParser) -> None:
    """The legs-motor service's own option (``python -m phasmid.services.legs.motor``)."""
    p.add_argument("--snn-backend", choices=["fast", "nengo"], help="the network's simulator (motor.backend)")


def options_settings(a: argparse.Namespace) -> list[str]:
    """The configuration the option stands for."""
    return [f"motor.backend={a.snn_backend}"] if a.snn_backend else []


def build(ctx: Any) -> Any:
    """The node for this run (shared/runtime/node.py)."""
    from .node import LegsMotorNode

    return LegsMotorNode(ctx)
