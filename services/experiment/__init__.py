"""experiment: an experiment's command schedule and verdict (node.py, docs/experiments.md)."""

from __future__ import annotations

import argparse
from typing import Any

import msgspec

from phasmid.shared.settings.config import ConfigError
from phasmid.shared.settings.experiment import ExperimentError, load_experiment, with_speed


def add_options(p: argparse.ArgumentParser) -> None:
    """The experiment service's own options, for a runner started by hand (``phasmid run``
    serves the experiment it resolved in the run's configuration instead)."""
    p.add_argument("--experiment", help="experiment name or file (Config.experiment)")
    p.add_argument("--variant", help="a variant of the experiment")
    p.add_argument("--speed", type=float, help="walking speed of every command (default: the schedule's)")


def options_settings(a: argparse.Namespace) -> list[str]:
    """The configuration the options stand for: the experiment, resolved."""
    if not a.experiment:
        return []
    try:
        exp = load_experiment(a.experiment, a.variant)
    except ExperimentError as e:
        raise ConfigError(str(e)) from e
    if a.speed is not None:
        exp = with_speed(exp, a.speed)
    return ["experiment=" + msgspec.json.encode(msgspec.structs.replace(exp, variants={})).decode()]


def build(ctx: Any) -> Any:
    """The node for this run (shared/runtime/node.py)."""
    from .node import ExperimentNode

    return ExperimentNode(ctx)
