"""experiment: runs an experiment's command schedule (docs/experiments.md), the state machine of the paper's
neurorobotics-platform experiments.

Consumes sim/pose (lag 0); publishes control/cmd/experiment every tick (control waits for it in
lockstep: the command of tick k acts at k + 1), experiment/events when a step fires, and
experiment/end once when the last step fires, if the experiment ends early (``end_after``).
"""

from __future__ import annotations

import sys

import msgspec

from phasmid.shared.runtime.node import run_lockstep
from phasmid.shared.runtime.process_args import parse_service_args
from phasmid.shared.runtime.service import Service
from phasmid.shared.schema import messages as m
from phasmid.shared.settings.experiment import ExperimentError, load_experiment, with_speed

from .schedule import ScheduleRunner

STOP = m.ControlCommand(direction="stop")
# In realtime a command stays valid this long: if this process dies, the control deadman stops the robot.
COMMAND_HOLD = 0.5


def main(argv: list[str] | None = None) -> int:
    def extra(p):
        p.add_argument("--experiment", required=True, help="experiment name or file")
        p.add_argument("--variant", help="a variant of the experiment")
        p.add_argument("--speed", type=float, help="walking speed of every command (default: the schedule's)")

    cfg, args = parse_service_args("experiment", argv, extra)
    with Service(args.name, cfg) as svc:
        try:
            exp = load_experiment(args.experiment, args.variant)
            if args.speed is not None:
                exp = with_speed(exp, args.speed)
        except ExperimentError as e:
            svc.log("error", "bad_experiment", str(e))
            return 2
        k = svc.keys
        events = svc.publisher(k.experiment_events)
        end = svc.publisher(k.experiment_end)
        end_ticks = round(exp.end_after / cfg.tick_dt) if exp.end_after is not None else None
        # the objects as the run placed them (the configuration's: the experiment's, maybe moved)
        runner = ScheduleRunner(exp.expanded_schedule(), objects={o.name: o for o in [*exp.objects, *cfg.sim.objects]})
        svc.status.update(experiment=exp.name)
        started = ended = False

        def step(tick: int, _stamp: float, inputs: dict) -> list:
            nonlocal started, ended
            pose = inputs[k.sim_pose]
            t = pose.stamp
            cmd = runner.update(t, pose) or STOP
            if not started:
                events.put(m.ExperimentEvent(tick=tick, stamp=t, event="start", detail={
                    "experiment": exp.name, "description": exp.description, "duration": exp.duration,
                    "criteria": msgspec.to_builtins(exp.criteria)}))
                started = True
            for name, detail in runner.events:
                events.put(m.ExperimentEvent(tick=tick, stamp=t, event=name, detail=detail))
            runner.events.clear()
            if end_ticks is not None and not ended and runner.finished:
                # before this tick's command: the sim has it before the commands that it causes
                end.put(m.RunEnd(tick=tick, stamp=t, end_tick=tick + end_ticks,
                                 reason=f"{runner.steps[-1].label or 'the last step'} + {exp.end_after:g} s"))
                ended = True
            return [(k.control_cmd("experiment"), msgspec.structs.replace(cmd, hold=COMMAND_HOLD, tick=tick, stamp=t))]

        return run_lockstep(svc, "experiment", [k.control_cmd("experiment")], step)


if __name__ == "__main__":
    sys.exit(main())
