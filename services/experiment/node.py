"""The experiment node: an experiment's command schedule (docs/experiments.md), the state machine of
the paper's neurorobotics-platform experiments.

Consumes sim/pose (lag 0); publishes control/cmd/experiment every tick (control waits for it in
lockstep: the command of tick k acts at k + 1), experiment/events when a step fires, and
experiment/end once when the last step fires, if the experiment ends early (``end_after``).
The experiment is the run's, as ``phasmid run`` resolved it and the configuration serves it
(``Config.experiment``).
"""

from __future__ import annotations

import argparse
from typing import Any

import msgspec

from phasmid.shared.runtime.node import NodeBuildError, NodeContext, Outputs, TickNode
from phasmid.shared.schema import messages as m
from phasmid.shared.settings.config import ConfigError
from phasmid.shared.settings.experiment import ExperimentError, load_experiment, with_speed

from .schedule import ScheduleRunner

STOP = m.ControlCommand(direction="stop")
# In realtime a command stays valid this long: if this process dies, the control deadman stops the robot.
COMMAND_HOLD = 0.5


class ExperimentNode(TickNode):
    """The schedule of the run's experiment, one command per tick."""

    def __init__(self, ctx: NodeContext) -> None:
        exp = ctx.config.experiment
        if exp is None:
            raise NodeBuildError("the run's configuration has no experiment (phasmid run EXPERIMENT serves one)")
        self.ctx = ctx
        self.keys = ctx.keys
        self.exp = exp
        self.end_ticks = round(exp.end_after / ctx.config.tick_dt) if exp.end_after is not None else None
        # the objects as the run placed them (the configuration's: the experiment's, maybe moved)
        self.runner = ScheduleRunner(exp.expanded_schedule(),
                                     objects={o.name: o for o in [*exp.objects, *ctx.config.sim.objects]})
        ctx.status.update(experiment=exp.name)
        self.started = self.ended = False

    def step(self, tick: int, stamp: float, inputs: dict[str, Any]) -> Outputs:
        k, exp, runner = self.keys, self.exp, self.runner
        pose = inputs[k.sim_pose]
        t = pose.stamp
        cmd = runner.update(t, pose) or STOP
        out: list[tuple[str, Any]] = []
        if not self.started:
            out.append((k.experiment_events, m.ExperimentEvent(tick=tick, stamp=t, event="start", detail={
                "experiment": exp.name, "description": exp.description, "duration": exp.duration,
                "criteria": msgspec.to_builtins(exp.criteria)})))
            self.started = True
        out += [(k.experiment_events, m.ExperimentEvent(tick=tick, stamp=t, event=name, detail=detail))
                for name, detail in runner.events]
        runner.events.clear()
        if self.end_ticks is not None and not self.ended and runner.finished:
            # before this tick's command: the sim has it before the commands that it causes
            out.append((k.experiment_end, m.RunEnd(tick=tick, stamp=t, end_tick=tick + self.end_ticks,
                                                   reason=f"{runner.steps[-1].label or 'the last step'} + "
                                                          f"{exp.end_after:g} s")))
            self.ended = True
        out.append((k.control_cmd("experiment"), msgspec.structs.replace(cmd, hold=COMMAND_HOLD, tick=tick, stamp=t)))
        return out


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


def build(ctx: NodeContext) -> ExperimentNode:
    """The node for this run (shared/runtime/node.py)."""
    return ExperimentNode(ctx)
