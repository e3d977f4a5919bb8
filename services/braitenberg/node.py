"""The braitenberg node: camera -> spiking Braitenberg vehicle -> the control interface (docs/braitenberg.md).

Consumes sim/clock every tick and sim/camera on the ticks that carry a frame (lag 0); publishes
braitenberg/neurons (rates, membrane potentials, spikes of the 8 neurons) and
control/cmd/braitenberg every tick. The network runs one control tick (10 ms) per tick in NEST
(in one run context per input: circuit.py); a new frame changes its Poisson inputs. Delays: the
frame of tick k drives the network from tick k on; its command acts at tick k + 1 (control's lag).

Without a camera (the sim found no render device) or with unusable frames the node says so
in an error log event and sends ``release`` commands — "nothing from me" — never a motion
computed from no input; the control interface then stops the robot or lets another source drive.
"""

from __future__ import annotations

from typing import Any

from phasmid.shared.runtime.node import NodeContext, Outputs, TickNode
from phasmid.shared.schema import messages as m

from .circuit import BraitenbergCircuit, command
from .vision import Fractions, fractions, frame_problem

COMMAND_HOLD = 0.5  # s a command stays valid (realtime): if this process dies, the deadman stops the robot
REPEAT_PROBLEM_EVERY = 5.0  # s (simulated) between reminders that the camera is still missing
BLIND = Fractions(red_left=0.0, red_right=0.0, non_red=0.0)


class BraitenbergNode(TickNode):
    """The 8-neuron vehicle, one control tick of NEST per tick; a new frame every N ticks."""

    def __init__(self, ctx: NodeContext) -> None:
        cfg = ctx.config
        self.ctx = ctx
        self.keys = ctx.keys
        self.cfg = ctx.params
        self.circuit = BraitenbergCircuit(ctx.params, cfg.run.seed)
        self.every = cfg.sim.camera.every
        self.view: Fractions | None = None
        self.reported, self.reported_at = "", -1e9

    def wants(self, key: str, tick: int, inputs: dict[str, Any]) -> bool:
        """The camera's frame on the ticks that carry one, when the sim has a camera."""
        clock = inputs["sim/clock"]
        return clock is not None and clock.camera and tick % self.every == 0

    def step(self, tick: int, stamp: float, inputs: dict[str, Any]) -> Outputs:
        k, ctx = self.keys, self.ctx
        clock = inputs["sim/clock"]
        problem = ""
        if not clock.camera:
            problem = "the sim has no camera (no render device): no frames, no commands from the Braitenberg vehicle"
            self.view = None
        elif tick % self.every == 0:
            img = inputs["sim/camera"]
            if img is None:
                problem = "no camera frame"
            else:
                bad = frame_problem(img)
                if bad:
                    ctx.log("warning", "rejected_input", f"unusable camera frame of tick {tick}: {bad}",
                            key=k.key("sim/camera"), tick=tick)
                    problem = f"unusable camera frames ({bad})"
                else:
                    self.view = fractions(img)
        if problem and (problem != self.reported or clock.stamp - self.reported_at >= REPEAT_PROBLEM_EVERY):
            ctx.log("error", "camera_lost", problem, key=k.key("sim/camera"), tick=tick)
            self.reported_at = clock.stamp
        self.reported = problem
        view = self.view
        self.circuit.set_input(view or BLIND)
        reading = self.circuit.step(clock.control_dt)
        direction, turn, fwd, turning = command(reading.left, reading.right, self.cfg)
        shown = view or BLIND
        neurons = m.BraitenbergNeurons(
            tick=tick, stamp=clock.stamp, rate=[round(r, 3) for r in reading.rates], v=[round(v, 4) for v in reading.v],
            spikes=reading.spikes, red_left=round(shown.red_left, 6), red_right=round(shown.red_right, 6),
            non_red=round(shown.non_red, 6), forward=round(fwd, 6), turn=round(turning, 6))
        cmd = (m.ControlCommand(release=True, tick=tick, stamp=clock.stamp) if view is None else
               m.ControlCommand(direction=direction, turn=turn, hold=COMMAND_HOLD, tick=tick, stamp=clock.stamp))  # type: ignore[arg-type]
        ctx.status.update(tick=tick, direction=direction if view else "released", left=reading.left,
                          right=reading.right)
        return [("braitenberg/neurons", neurons), ("control/cmd/braitenberg", cmd)]

    def finish(self) -> None:
        self.circuit.close()
