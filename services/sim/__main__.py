"""sim: SAPIEN physics and camera, the only owner of the world and of simulation time.

Publishes sim/clock, sim/joints, sim/contacts, sim/pose, sim/imu every tick, sim/camera every N ticks,
sim/world at start and on change. Consumes legs/<i>/command, and experiment/end in a run of a
fixed number of ticks (the experiment has its verdict: stop after that tick).
Delay: the commands of tick k are applied between tick k and k + 1 (lag 1).
Queryables: sim/world (list, add, remove, reset) and sim/urdf.
"""

from __future__ import annotations

import queue
import sys
import time
from dataclasses import dataclass, field
from threading import Event

import zenoh

from phasmid.shared.runtime.codec import Decoder, encode
from phasmid.shared.runtime.lockstep import Participant, node_inputs
from phasmid.shared.runtime.process_args import ensure_runtime_dir, parse_service_args
from phasmid.shared.runtime.service import Service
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

    def __init__(self, svc: Service) -> None:
        self.svc = svc
        self.pending: queue.SimpleQueue[_Pending] = queue.SimpleQueue()
        self.decoder = Decoder(m.WorldRequest, svc.config.bus.max_payload)

    def on_query(self, q: zenoh.Query) -> None:
        payload = q.payload.to_bytes() if q.payload is not None else b'{"op": "list"}'
        req, rejection = self.decoder.decode(payload)
        if rejection is not None:
            self.svc.reject(str(q.key_expr), rejection)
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
                    sim.scene.add(r.object)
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
                self.svc.log("warning", "world_request_failed", f"{r.op}: {msg}", key=self.svc.keys.sim_world)
                p.reply = m.WorldReply(ok=False, error=msg[:256], objects=sim.scene.objects)
            p.done.set()


def run(svc: Service) -> int:
    """The sim's main loop."""
    cfg, keys = svc.config, svc.keys
    try:
        world = load_world(cfg.sim.world)
    except WorldError as e:
        svc.log("error", "bad_world", str(e))
        return 2
    sim = Simulation(cfg, world, lambda level, event, msg: svc.log(level, event, msg))
    part = Participant(svc, node_inputs(svc, "sim"), "sim")
    outputs = [keys.sim_clock, keys.sim_joints, keys.sim_contacts, keys.sim_pose, keys.sim_imu]
    for k in outputs:
        part.output(k)
    # the camera is a lockstep output too: braitenberg waits for its frames, so they must be
    # among what the sim re-sends while it waits (a frame lost at start-up stopped a run for good)
    part.output(keys.sim_camera)
    world_pub = svc.publisher(keys.sim_world)
    requests = WorldRequests(svc)
    svc.queryable(keys.sim_world, requests.on_query)
    urdf = urdf_text()
    svc.queryable(keys.sim_urdf, lambda q: q.reply(q.key_expr, urdf))
    svc.status.update(mode=cfg.time.mode, camera=sim.camera is not None, tick=0)

    every = cfg.sim.camera.every
    length = RunLength(cfg.time.max_ticks, lambda: sim.tick, svc.log)
    svc.subscribe(keys.experiment_end, m.RunEnd, length.on_end)
    realtime = cfg.time.mode == "realtime"
    stale_ticks = round(cfg.sim.stale_command_after / sim.control_dt)
    grace = cfg.time.realtime_grace * sim.control_dt
    stale_legs: list[int] = []

    behind = 0.0  # realtime: how late the current tick started against its schedule

    def publish_tick() -> None:
        t = sim.tick
        part.publish(t, keys.sim_clock, sim.clock(part.late_inputs, behind))
        part.publish(t, keys.sim_joints, sim.joints())
        part.publish(t, keys.sim_contacts, sim.foot_contacts())
        part.publish(t, keys.sim_pose, sim.pose())
        part.publish(t, keys.sim_imu, sim.imu_reading())
        part.flush()  # the per-tick state first: rendering must not delay it
        if sim.camera is not None and t % every == 0:
            with svc.sections.time("camera"):
                part.publish(t, keys.sim_camera, sim.image())
                part.flush()
        svc.status["tick"] = t

    svc.announce()
    if cfg.sim.start_after:  # e.g. the run's recorder: the recording starts with the world and tick 0
        t0 = time.monotonic()
        missing = svc.wait_alive(cfg.sim.start_after, cfg.sim.start_after_timeout)
        if missing:
            svc.log("warning", "started_without", f"started after {time.monotonic() - t0:.1f} s without "
                    f"{', '.join(missing)} (sim.start_after)", value=",".join(missing))
    world_pub.put(sim.world("start"))
    publish_tick()
    wall0 = time.monotonic()
    # the real-time factor counts from the first tick whose inputs all arrived (the loop closed),
    # so the other services' start-up is not charged to the loop
    loop0: tuple[float, int] | None = None
    while not svc.stopping and length.running(sim.tick):
        deadline = None
        if realtime:
            scheduled = wall0 + (sim.tick + 1) * sim.control_dt
            delay = scheduled - time.monotonic()
            if delay > 0:
                svc.stop_event.wait(delay)
            deadline = scheduled + grace
        inputs = part.wait(sim.tick + 1, deadline)
        if realtime:
            behind = max(0.0, time.monotonic() - scheduled)
        if inputs is None:
            break
        if loop0 is None:  # the loop has closed: from here on the ticks' time is the loop's
            loop0 = (time.monotonic(), sim.tick)
            svc.sections.restart()
        commands = [inputs[keys.leg_command(i)] for i in range(6)]
        if realtime:
            commands, stale = standing_if_stale(commands, sim.tick, stale_ticks)
            if bool(stale) != bool(stale_legs):
                svc.log("warning" if stale else "info", "commands_stale" if stale else "commands_fresh",
                        f"no fresh command for legs {stale}: standing until they come" if stale else
                        "fresh commands again: walking on", tick=sim.tick)
            stale_legs = stale
        with svc.sections.time("physics"):
            sim.apply(commands)
            sim.step()
        svc.sections.ticks += 1
        changed = requests.process(sim)
        if changed:
            world_pub.put(sim.world(changed))
        publish_tick()
    wall = time.monotonic() - wall0
    loop_wall = time.monotonic() - loop0[0] if loop0 else 0.0
    rtf = (sim.tick - loop0[1]) * sim.control_dt / loop_wall if loop0 and loop_wall > 0 else 0.0
    svc.log("info", "finished", f"{sim.tick} ticks ({sim.stamp:.2f} s simulated) in {wall:.2f} s wall "
            f"({loop_wall:.2f} s since the loop closed): "
            f"real-time factor {rtf:.2f}; {part.stalls} stall events, {part.late_inputs} late inputs",
            value=f"{rtf:.4f}", tick=sim.tick)
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point: ``python -m phasmid.services.sim``."""
    ensure_runtime_dir()
    cfg, args = parse_service_args("sim", argv)
    with Service(args.name, cfg) as svc:
        return run(svc)


if __name__ == "__main__":
    sys.exit(main())
