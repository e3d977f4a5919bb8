"""legs-motor: the spiking swing and stance motor primitives of each leg (node.py)."""

from __future__ import annotations

import argparse
from typing import Any

from .params import MotorParams as Params  # noqa: F401 - the node's parameters (shared/runtime/node.py)

SECTION = "motor"  # its parameters' section: what they are, the motor network

PER_LEG = True  # runs all six legs or a subset (legs-local-3, legs-local-0-3-4)


def add_options(p: argparse.ArgumentParser) -> None:
    """The legs-motor node's own option."""
    p.add_argument("--snn-backend", choices=["fast", "nengo"], help="the network's simulator (motor.backend)")


def options_settings(a: argparse.Namespace) -> list[str]:
    """The configuration the option stands for."""
    return [f"motor.backend={a.snn_backend}"] if a.snn_backend else []


def build(ctx: Any) -> Any:
    """The node for this run (shared/runtime/node.py)."""
    from .node import LegsMotorNode

    return LegsMotorNode(ctx)
