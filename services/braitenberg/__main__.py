"""braitenberg: camera -> spiking Braitenberg vehicle -> the control interface (docs/braitenberg.md).

Consumes sim/clock every tick and sim/camera on the ticks that carry a frame (lag 0); publishes
braitenberg/neurons (rates, membrane potentials, spikes of the 8 neurons) and
control/cmd/braitenberg every tick. The network runs one control tick (10 ms) per tick in NEST;
a new frame changes its Poisson inputs. Delays: the frame of tick k drives the network from
tick k on; its command acts at tick k + 1 (control's lag).

Without a camera (the sim found no render device) or with unusable frames the service says so
in an error log event and sends ``release`` commands — "nothing from me" — never a motion
computed from no input; the control interface then stops the robot or lets another source drive.
"""

from __future__ import annotations

import sys

from phasmid.shared.runtime.lockstep import Participant, node_inputs
from phasmid.shared.runtime.process_args import ensure_runtime_dir, parse_service_args
from phasmid.shared.runtime.service import Service
from phasmid.shared.schema import messages as m

from .circuit import BraitenbergCircuit, command
from .vision import Fractions, fractions, frame_problem

COMMAND_HOLD = 0.5  # s a command stays valid (realtime): if this process dies, the deadman stops the robot
REPEAT_PROBLEM_EVERY = 5.0  # s (simulated) between reminders that the camera is still missing
BLIND = Fractions(red_left=0.0, red_right=0.0, non_red=0.0)


def main(argv: list[str] | None = None) -> int:
    ensure_runtime_dir()
    cfg, args = parse_service_args("braitenberg", argv)
    with Service(args.name, cfg) as svc:
        k = svc.keys
        circuit = BraitenbergCircuit(cfg.braitenberg, cfg.run.seed)
        clock_part = Participant(svc, node_inputs(svc, "braitenberg"), "braitenberg")
        camera_part = Participant(svc, node_inputs(svc, "braitenberg", participant="camera"), "braitenberg")
        clock_part.output(k.braitenberg_neurons)
        clock_part.output(k.control_cmd("braitenberg"))
        every = cfg.sim.camera.every
        view: Fractions | None = None
        reported, reported_at = "", -1e9
        svc.announce()
        for tick, inputs in clock_part.ticks():
            clock = inputs[k.sim_clock]
            problem = ""
            if not clock.camera:
                problem = "the sim has no camera (no render device): no frames, no commands from the Braitenberg vehicle"
                view = None
            elif tick % every == 0:
                frame = camera_part.wait(tick)
                if frame is None:
                    break
                img = frame[k.sim_camera]
                if img is None:
                    problem = "no camera frame"
                else:
                    bad = frame_problem(img)
                    if bad:
                        svc.log("warning", "rejected_input", f"unusable camera frame of tick {tick}: {bad}",
                                key=k.sim_camera, tick=tick)
                        problem = f"unusable camera frames ({bad})"
                    else:
                        view = fractions(img)
            if problem and (problem != reported or clock.stamp - reported_at >= REPEAT_PROBLEM_EVERY):
                svc.log("error", "camera_lost", problem, key=k.sim_camera, tick=tick)
                reported_at = clock.stamp
            reported = problem
            circuit.set_input(view or BLIND)
            reading = circuit.step(clock.control_dt)
            direction, turn, fwd, turning = command(reading.left, reading.right, cfg.braitenberg)
            shown = view or BLIND
            clock_part.publish(tick, k.braitenberg_neurons, m.BraitenbergNeurons(
                tick=tick, stamp=clock.stamp, rate=[round(r, 3) for r in reading.rates], v=[round(v, 4) for v in reading.v],
                spikes=reading.spikes, red_left=round(shown.red_left, 6), red_right=round(shown.red_right, 6),
                non_red=round(shown.non_red, 6), forward=round(fwd, 6), turn=round(turning, 6)))
            cmd = (m.ControlCommand(release=True, tick=tick, stamp=clock.stamp) if view is None else
                   m.ControlCommand(direction=direction, turn=turn, hold=COMMAND_HOLD, tick=tick, stamp=clock.stamp))  # type: ignore[arg-type]
            clock_part.publish(tick, k.control_cmd("braitenberg"), cmd)
            svc.status.update(tick=tick, direction=direction if view else "released", left=reading.left,
                              right=reading.right)
    return 0


if __name__ == "__main__":
    sys.exit(main())
