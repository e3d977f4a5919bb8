"""The sim node: SAPIEN physics and camera, the only owner of the world and of simulation time.

Publishes sim/clock, sim/joints, sim/contacts, sim/pose, sim/imu, sim/antennae every tick, sim/camera every N ticks,
sim/world at start and on change. Consumes legs/<i>/command, and experiment/end in a run of a
fixed number of ticks (the experiment has its verdict: stop after that tick).
Delay: the commands of tick k are applied between tick k and k + 1 (lag 1). It has no input
of its own tick, so it paces the run: in realtime its host runs it on the wall clock.
Queryables: sim/world (list, add, remove, reset) and sim/urdf.
"""

from __future__ import annotations

import queue
import time
from dataclasses import dataclass, field
from threading import Event
from typing import Any

import zenoh

from phasmid.shared.runtime.codec import Decoder, encode
from phasmid.shared.runtime.node import SEND_NOW, NodeBuildError, NodeContext, Outputs, TickNode
from phasmid.shared.schema import messages as m
from phasmid.shared.world.world import WorldError, load_world

from .run_length import RunLength
from .simulation import Simulation, standing_if_stale, urdf_text

WORLD_QUERY_TIMEOUT = 5.0  # s a world query waits for the main loop to reach a tick boundary


@dataclass
class _Pending:
    request: m.WorldRequest
    done: Event = field(default_factory=Event)
    reply: m.WorldReply | None = None


class WorldRequests:
    """World changes asked over the ``sim/world`` queryable, executed on the sim's own thread
    between ticks (SAPIEN is not thread-safe)."""

    def __init__(self, ctx: NodeContext) -> None:
        self.ctx = ctx
        self.pending: queue.SimpleQueue[_Pending] = queue.SimpleQueue()
        self.decoder = Decoder(m.WorldRequest, ctx.config.bus.max_payload)

    def on_query(self, q: zenoh.Query) -> None:
        payload = q.payload.to_bytes() if q.payload is not None else b'{"op": "list"}'
        req, rejection = self.decoder.decode(payload)
        if rejection is not None:
            self.ctx.reject(str(q.key_expr), rejection)
            q.reply(q.key_expr, encode(m.WorldReply(ok=False, error=rejection.describe()[:256])))
            return
        p = _Pending(req)  # type: ignore[arg-type]
        self.pending.put(p)
        if not p.done.wait(WORLD_QUERY_TIMEOUT):
            q.reply(q.key_expr, encode(m.WorldReply(ok=False, error="the sim did not reach a tick boundary in time")))
            return
        q.reply(q.key_expr, encode(p.reply))

    def process(self, sim: Simulation) -> str:
        """Run the queued requests; returns why the world changed ("" if it did not)."""
        changed = ""
        while True:
            try:
                p = self.pending.get_nowait()
            except queue.Empty:
                return changed
            r = p.request
            try:
                if r.op == "add":
                    if r.object is None:
                        raise ValueError("op 'add' needs an object")
                    # the cap is on what senders add: the world files' own objects (a rough patch) are not counted
                    sim.scene.add(r.object, len(sim.world_file.objects) + self.ctx.config.sim.max_objects)
                    changed = f"added {r.object.name}"
                elif r.op == "remove":
                    sim.scene.remove(r.name)
                    changed = f"removed {r.name}"
                elif r.op == "reset":
                    sim.reset()
                    changed = "reset"
                p.reply = m.WorldReply(ok=True, objects=sim.scene.objects)
            except (ValueError, KeyError) as e:
                msg = str(e).strip("'\"")
                self.ctx.log("warning", "world_request_failed", f"{r.op}: {msg}", key=self.ctx.keys.key("sim/world"))
                p.reply = m.WorldReply(ok=False, error=msg[:256], objects=sim.scene.objects)
            p.done.set()


class SimNode(TickNode):
    """The simulated world, advanced one control tick per step."""

    def __init__(self, ctx: NodeContext) -> None:
        cfg = ctx.config
        self.ctx = ctx
        self.keys = k = ctx.keys
        try:
            world = load_world(cfg.sim.world)
            self.sim = sim = Simulation(cfg, world, lambda level, event, msg: ctx.log(level, event, msg))
        except WorldError as e:  # the file, or the file's and the experiment's objects together
            raise NodeBuildError(str(e)) from e
        self.requests = WorldRequests(ctx)
        ctx.queryable(k.key("sim/world"), self.requests.on_query)
        urdf = urdf_text()
        ctx.queryable(k.key("sim/urdf"), lambda q: q.reply(q.key_expr, urdf))
        ctx.status.update(mode=cfg.time.mode, camera=sim.camera is not None, tick=0)
        self.every = cfg.sim.camera.every
        self.length = RunLength(cfg.time.max_ticks, lambda: sim.tick, ctx.log)
        self.realtime = cfg.time.mode == "realtime"
        self.stale_ticks = round(cfg.sim.stale_command_after / sim.control_dt)
        self.stale_legs: list[int] = []
        self.wall0 = 0.0
        # the real-time factor counts from the first tick whose inputs all arrived (the loop closed),
        # so the other services' start-up is not charged to the loop
        self.loop0: tuple[float, int] | None = None

    def start(self) -> Outputs:
        cfg = self.ctx.config
        if cfg.sim.start_after:  # e.g. the run's recorder: the recording starts with the world and tick 0
            t0 = time.monotonic()
            missing = self.ctx.wait_alive(cfg.sim.start_after, cfg.sim.start_after_timeout)
            if missing:
                self.ctx.log("warning", "started_without", f"started after {time.monotonic() - t0:.1f} s without "
                             f"{', '.join(missing)} (sim.start_after)", value=",".join(missing))
        return [("sim/world", self.sim.world("start"))]

    def resume(self, tick: int) -> None:
        # restarted mid-run: the clock goes on from the others' tick (step() then advances the
        # physics to ``tick``), the world from its initial state (the old physics state is lost)
        self.sim.tick = tick - 1
        self.ctx.log("warning", "world_restarted", f"restarted at tick {tick}: the world starts again from its "
                     "initial state, the robot where the run started", tick=tick)

    def receive(self, key: str, msg: Any) -> None:
        self.length.on_end(key, msg)  # experiment/end

    def done(self, tick: int) -> bool:
        return tick > 0 and not self.length.running(tick - 1)

    def step(self, tick: int, stamp: float, inputs: dict[str, Any]) -> Outputs:
        sim = self.sim
        if tick > 0:
            if self.loop0 is None:  # the loop has closed: from here on the ticks' time is the loop's
                self.loop0 = (time.monotonic(), sim.tick)
            commands = [inputs[f"legs/{i}/command"] for i in range(6)]
            if self.realtime:
                commands, stale = standing_if_stale(commands, sim.tick, self.stale_ticks)
                if bool(stale) != bool(self.stale_legs):
                    self.ctx.log("warning" if stale else "info", "commands_stale" if stale else "commands_fresh",
                                 f"no fresh command for legs {stale}: standing until they come" if stale else
                                 "fresh commands again: walking on", tick=sim.tick)
                self.stale_legs = stale
            with self.ctx.sections.time("physics"):
                sim.apply(commands)
                sim.step()
            changed = self.requests.process(sim)
            if changed:
                yield "sim/world", sim.world(changed)
        yield "sim/clock", sim.clock(self.ctx.late_inputs, self.ctx.behind)
        yield "sim/joints", sim.joints()
        yield "sim/contacts", sim.foot_contacts()
        yield "sim/pose", sim.pose()
        yield "sim/imu", sim.imu_reading()
        yield "sim/antennae", sim.antenna_ranges()
        yield SEND_NOW  # the per-tick state first: rendering must not delay it
        if sim.camera is not None and sim.tick % self.every == 0:
            with self.ctx.sections.time("camera"):
                yield "sim/camera", sim.image()
        self.ctx.status["tick"] = sim.tick
        if tick == 0:
            self.wall0 = time.monotonic()

    def finish(self) -> None:
        sim, loop0 = self.sim, self.loop0
        now = time.monotonic()
        wall = now - self.wall0 if self.wall0 else 0.0
        loop_wall = now - loop0[0] if loop0 else 0.0
        rtf = (sim.tick - loop0[1]) * sim.control_dt / loop_wall if loop0 and loop_wall > 0 else 0.0
        self.ctx.log("info", "finished", f"{sim.tick} ticks ({sim.stamp:.2f} s simulated) in {wall:.2f} s wall "
                     f"({loop_wall:.2f} s since the loop closed): "
                     f"real-time factor {rtf:.2f}; {self.ctx.stalls} stall events, {self.ctx.late_inputs} late inputs",
                     value=f"{rtf:.4f}", tick=sim.tick)
