"""The experiment node: an experiment's command schedule (docs/experiments.md), the state machine of
the paper's neurorobotics-platform experiments.

Consumes sim/pose (lag 0); publishes control/cmd/experiment every tick (control waits for it in
lockstep: the command of tick k acts at k + 1), experiment/events when a step fires, and
experiment/end once when the last step fires, if the experiment ends early (``end_after``).
The experiment is the run's, as ``phasmid run`` resolved it and the configuration serves it
(``Config.experiment``).
"""

from __future__ import annotations

from typing import Any

import msgspec

from phasmid.shared.runtime.node import NodeBuildError, NodeContext, Outputs, TickNode
from phasmid.shared.schema import messages as m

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
        self.exp = exp
        self.end_ticks = round(exp.end_after / ctx.config.tick_dt) if exp.end_after is not None else None
        # the objects as the run placed them (the configuration's: the experiment's, maybe moved)
        self.runner = ScheduleRunner(exp.expanded_schedule(),
                                     objects={o.name: o for o in [*exp.objects, *ctx.config.sim.objects]})
        ctx.status.update(experiment=exp.name)
        self.started = self.ended = False

    def step(self, tick: int, stamp: float, inputs: dict[str, Any]) -> Outputs:
        exp, runner = self.exp, self.runner
        pose = inputs["sim/pose"]
        t = pose.stamp
        cmd = runner.update(t, pose) or STOP
        out: list[tuple[str, Any]] = []
        if not self.started:
            out.append(("experiment/events", m.ExperimentEvent(tick=tick, stamp=t, event="start", detail={
                "experiment": exp.name, "description": exp.description, "duration": exp.duration,
                "criteria": msgspec.to_builtins(exp.criteria)})))
            self.started = True
        out += [("experiment/events", m.ExperimentEvent(tick=tick, stamp=t, event=name, detail=detail))
                for name, detail in runner.events]
        runner.events.clear()
        if self.end_ticks is not None and not self.ended and runner.finished:
            # before this tick's command: the sim has it before the commands that it causes
            out.append(("experiment/end", m.RunEnd(tick=tick, stamp=t, end_tick=tick + self.end_ticks,
                                                   reason=f"{runner.steps[-1].label or 'the last step'} + "
                                                          f"{exp.end_after:g} s")))
            self.ended = True
        out.append(("control/cmd/experiment", msgspec.structs.replace(cmd, hold=COMMAND_HOLD, tick=tick, stamp=t)))
        return out
