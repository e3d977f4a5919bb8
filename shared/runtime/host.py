"""A process that hosts one or more nodes: builds them, wires them, runs their steps (docs/architecture.md,
Nodes and processes).

Every input of a hosted node comes one of two ways: from another node of this process, handed
over as the message object itself (no bus, no decoding), or from the bus (shared/runtime/lockstep.py).
Every output goes on the bus, so the recorder, the view and other hosts see the same keys and
payloads whatever the packing, and to the nodes of this process that consume it.

Lockstep: a node computes tick k once each of its inputs of tick k - lag is there; the host runs
whichever node is ready, in the order the nodes were given, until none is, then waits for the
bus. So the brain's motor primitives send the commands of tick k + 1 as soon as the behaviours of
tick k are there, while the sim is still stepping, as separate processes do. Realtime: a node that
paces the run (the sim, which owns simulated time) runs on the wall clock; the others run on the
newest tick of their unlagged inputs, with the newest message of each input.

A (re)started process joins the run at the tick its bus inputs allow: the oldest tick received
plus the largest lag of those inputs (the others re-send their last ticks). Inputs from its own
nodes of ticks before that do not exist, as ticks before 0 do not at a run's start.
"""

from __future__ import annotations

import argparse
import os
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import zenoh

from phasmid.shared.runtime.bus import query
from phasmid.shared.runtime.codec import decode_untyped
from phasmid.shared.runtime.lockstep import Exchange, Input, node_inputs
from phasmid.shared.runtime.node import SEND_NOW, NodeBuildError, NodeContext, TickNode, as_tick_node
from phasmid.shared.runtime.process_args import ensure_runtime_dir, parse_service_args
from phasmid.shared.runtime.service import Service
from phasmid.shared.schema import dataflow
from phasmid.shared.schema.messages import MAX_TICK
from phasmid.shared.settings.config import node_params
from phasmid.shared.world import robot as R

# set by the launcher for a process it restarts: the run may be under way (cli/orchestration/launcher.py)
RESTARTED_ENV = "PHASMID_RESTARTED"
RESUME_QUERY_TIMEOUT = 2.0  # s a restarted pacing node waits for the other processes' status
REALTIME_GRACE = 0.5  # of a control tick: how long a realtime step waits for its other unlagged inputs
IDLE_WAIT = 0.1  # s a realtime host sleeps at most before it looks again
QUEUE_LIMIT = 4096  # as-it-comes messages kept per node between two steps (commands, world requests)


@dataclass
class Hosted:
    """One node instance in this process and where it stands."""

    ctx: NodeContext
    node: TickNode
    spec: dataflow.Node
    inputs: list[Input]
    outputs: list[str]
    source: bool  # it owns simulated time and paces the run (the sim: dataflow Node.clock)
    out_keys: dict[str, str] = field(default_factory=dict)  # the topics it may publish -> their keys
    undeclared: set[str] = field(default_factory=set)  # topics it published without declaring them (logged once)
    tick: int = 0  # the next tick it computes
    queue: list[tuple[str, Any]] = field(default_factory=list)  # as-it-comes messages for receive()
    dropped: int = 0  # as-it-comes messages dropped from a full queue, not yet logged
    finished: bool = False
    grace_end: float | None = None  # realtime: when a partly arrived tick runs anyway

    @property
    def name(self) -> str:
        return self.ctx.name

    def enqueue(self, key: str, msg: Any) -> None:
        """An as-it-comes message for the next step; past ``QUEUE_LIMIT`` the oldest goes (a
        flood while the loop stalls must not grow the process without bound)."""
        if len(self.queue) >= QUEUE_LIMIT:
            del self.queue[0]
            self.dropped += 1
        self.queue.append((key, msg))

    @property
    def triggers(self) -> list[Input]:
        """Realtime: the inputs whose arrival starts a step (the unlagged ones, or all)."""
        return [i for i in self.inputs if i.lag == 0 and not i.conditional] or self.inputs


def build_node(spec: dataflow.Node, ctx: NodeContext) -> TickNode:
    """A node built by its module's ``build(ctx)``; NodeBuildError naming the node for anything it
    raises (a user's module: one line, not a traceback)."""
    try:
        return as_tick_node(spec.source.build(ctx))  # type: ignore[union-attr]
    except NodeBuildError as e:
        raise NodeBuildError(f"node {ctx.name}: {e}") from e
    except Exception as e:
        raise NodeBuildError(f"node {ctx.name}: build(ctx) of {spec.module} failed: {type(e).__name__}: {e}") from e


class Host:
    """The nodes of one process, wired to each other and to the bus."""

    def __init__(self, svc: Service, instances: list[str]) -> None:
        self.svc = svc
        self.config = svc.config
        self.keys = svc.keys
        self.realtime = svc.config.time.mode == "realtime"
        self.nodes: list[Hosted] = []
        self.dataflow = df = dataflow.active()
        specs = []
        for text in instances:
            spec, legs = df.parse_instance(text)
            if spec.own_loop:
                raise ValueError(f"{spec.name} runs a loop of its own: it cannot share a process (run it alone)")
            specs.append((text, spec, legs))
        if len({t for t, _s, _l in specs}) != len(specs):
            raise ValueError(f"a node given twice: {', '.join(instances)}")
        sources = self.config.control.lockstep_sources
        svc.status["nodes"] = [t for t, _s, _l in specs]
        many = len(specs) > 1
        if many:
            svc.status["node_status"] = {}
        for text, spec, legs in specs:
            params = node_params(self.config, spec.section, spec.params) if spec.params is not None else None
            ctx = NodeContext(name=text, node=spec.name, config=self.config, legs=legs, log_fn=svc.log,
                              reject_fn=svc.reject, sections=svc.sections, queryable_fn=svc.queryable,
                              wait_alive_fn=svc.wait_alive, stop_requested=lambda: svc.stopping,
                              status=svc.status if not many else {}, params=params)
            if many:
                svc.status["node_status"][text] = ctx.status
            inputs = node_inputs(self.keys, spec.name, legs=legs, sources=sources)
            outputs = df.outputs(spec.name, self.keys, legs=legs)
            self.nodes.append(Hosted(ctx, build_node(spec, ctx), spec, inputs, outputs, source=spec.clock,
                                     out_keys={self.keys.suffix(k): k for k in outputs}))
        self.produced = {k: h for h in self.nodes for k in h.outputs}  # key -> the node that publishes it
        # outputs a node elsewhere waits for: sent at once; the rest go out in one batch per pass
        here = {h.spec.name for h in self.nodes}
        self._awaited = {k for h in self.nodes for k in h.outputs
                         if any(n not in here for n in df.waiting_consumers(self.keys.suffix(k)))}
        external: dict[str, Input] = {}
        for h in self.nodes:
            for i in h.inputs:
                if i.key not in self.produced:
                    external.setdefault(i.key, i)
        internal = sorted({i.key for h in self.nodes for i in h.inputs if i.key in self.produced})
        self.exchange = Exchange(svc, list(external.values()), internal)
        for h in self.nodes:
            for key in h.outputs:
                self.exchange.output(h.spec.name, key)
        # inputs taken as they come: from this process's own nodes directly, the rest from the bus
        self._lock = threading.Lock()
        self._as_it_comes: list[tuple[zenoh.KeyExpr, Hosted]] = []
        self._takers: dict[str, list[Hosted]] = {}  # output key -> the nodes here that take it as it comes
        for h in self.nodes:
            for key_expr, t in df.as_it_comes(h.spec.name, self.keys):
                self._as_it_comes.append((zenoh.KeyExpr(key_expr), h))
                svc.subscribe(key_expr, t, self._from_bus(h))
        flow = svc.status.setdefault("lockstep", {"inputs": [], "outputs": []})
        flow["inputs"] = [{"key": i.key, "lag": i.lag} for i in external.values()]
        # what this process reads from the bus (the rest its own nodes hand each other in memory)
        svc.status["bus_inputs"] = sorted({self.keys.suffix(k) for k in external}
                                          | {self.keys.suffix(str(e)) for e, _h in self._as_it_comes})
        self._dt = self.config.tick_dt
        self.t0: int | None = None  # the tick this process joined the run at
        self._lead_steps = 0

    def _from_bus(self, h: Hosted) -> Callable[[str, Any], None]:
        def on_message(key: str, msg: Any) -> None:
            if key in self.produced:
                return  # this process's own message, handed over directly already
            self.svc.inputs.taken(key)
            with self._lock:
                h.enqueue(key, msg)

        return on_message

    # --- running -------------------------------------------------------------------------------

    def run(self) -> int:
        """Announce, start the nodes, run their ticks until the process stops or the run is over."""
        self.svc.announce()
        for h in self.nodes:
            self._send(h, h.node.start(), 0)
        self.exchange.flush()
        try:
            if self.realtime:
                self._run_realtime()
            else:
                self._run_lockstep()
        finally:
            self.svc.loop_done()
            for h in self.nodes:
                h.ctx.stalls = self.exchange.stalls
                h.node.finish()
        return 0

    def _over(self) -> bool:
        """The run is over for this process: the nodes that pace it have finished."""
        paced = [h for h in self.nodes if h.source]
        return bool(paced) and all(h.finished for h in paced)

    def _run_lockstep(self) -> None:
        t0 = self._first_tick()
        if t0 is None:
            return
        for h in self.nodes:
            h.tick = t0
        cfg = self.config.time
        while True:
            self.svc.beat()
            self.exchange.drain()
            ran = self._run_ready()
            if self.svc.stopping or (self._over() and not ran):
                self.exchange.drain()  # what came meanwhile: a stop never cuts a computable tick
                while self._run_ready():
                    pass
                return
            if ran:
                continue
            start = time.monotonic()
            next_resend, next_stall = start + cfg.resend_after, start + cfg.stall_timeout
            while not self.svc.stopping:
                self.svc.beat()
                missing = self._missing()
                if not missing:
                    if not self._run_ready():  # waiting only on its own nodes, which wait too
                        self.exchange.wait(IDLE_WAIT)
                    break
                now = time.monotonic()
                if now >= next_resend:
                    self.exchange.resend()
                    next_resend = now + cfg.resend_after
                if now >= next_stall:
                    # every waiting node, not the first alone: in a packed process the one that
                    # holds the run up may be any of them
                    for h, tick, lacking in missing:
                        self.exchange.report_stall(tick, lacking, now - start, h.name)
                    next_stall = now + cfg.stall_timeout
                blocked = time.perf_counter()
                self.exchange.block(lacking_key(missing))  # woken at least every 0.1 s
                self.svc.sections.add("waiting", time.perf_counter() - blocked)
                self.exchange.drain()

    def _first_tick(self) -> int | None:
        """The tick this process starts at: with a node that paces the run, 0, or after a restart
        the tick the run has reached (``_resume_tick``); without inputs from the bus, 0; otherwise
        0 at a run's start, or the oldest tick received plus the largest lag of the bus inputs
        when joining a run under way. None when stopping first."""
        external = self.exchange.external
        if any(h.source for h in self.nodes):
            self.t0 = self._resume_tick() if os.environ.get(RESTARTED_ENV) else 0
            return self.t0
        if not external:
            self.t0 = 0
            return 0
        triggers = [i for i in external if i.lag == 0 and not i.conditional] or external
        max_lag = max(i.lag for i in external)
        while not self.svc.stopping:
            self.svc.beat()
            self.exchange.drain()
            ticks = [t for i in triggers for t in self.exchange.received_ticks(i.key)]
            if ticks:
                oldest = min(ticks)
                self.t0 = 0 if oldest == 0 else oldest + max_lag
                return self.t0
            self.exchange.block(triggers[0].key)
        return None

    def _resume_tick(self) -> int:
        """For a restarted process whose node paces the run: the tick after the newest one the
        other processes report in their status (they wait there, re-sending their last outputs),
        handed to the pacing node's ``resume``; 0 when none has ticked yet."""
        newest = 0
        for reply in query(self.svc.session, self.keys.key("status/*"), timeout=RESUME_QUERY_TIMEOUT, every_reply=True):
            status = decode_untyped(reply.ok.payload.to_bytes(), self.config.bus.max_payload)[0] if reply.ok else None
            if isinstance(status, dict) and status.get("process") != self.svc.name:
                tick = status.get("tick")
                newest = max(newest, tick if isinstance(tick, int) and 0 <= tick <= MAX_TICK else 0)
        if newest == 0:
            return 0
        for h in self.nodes:
            h.tick = newest + 1
            if h.source:
                h.node.resume(newest + 1)
        self.svc.log("warning", "resumed", f"the run is under way at tick {newest}: resuming it at tick {newest + 1}",
                     tick=newest + 1)
        return newest + 1

    def _want(self, i: Input, tick: int) -> int | None:
        """The tick of input ``i`` a node needs at ``tick``; None where none exists (before 0, or of
        this process's own nodes before it joined)."""
        t = tick - i.lag
        if t < 0 or (t < (self.t0 or 0) and not self.exchange.is_external(i.key)):
            return None
        return t

    def _inputs(self, h: Hosted, tick: int) -> tuple[dict[str, Any] | None, list[tuple[Input, int]]]:
        """``h``'s inputs of ``tick``, or None and what it still lacks (the unconditional inputs
        first, then the conditional ones it wants)."""
        out: dict[str, Any] = {}
        lacking: list[tuple[Input, int]] = []
        conditional = []
        for i in h.inputs:
            t = self._want(i, tick)
            if i.conditional:
                conditional.append((i, t))
            elif t is None:
                out[i.topic] = None
            elif self.exchange.has(i.key, t):
                out[i.topic] = self.exchange.get(i.key, t)
            else:
                lacking.append((i, t))
        if lacking:
            return None, lacking
        for i, t in conditional:
            if t is None or not h.node.wants(i.topic, tick, out):
                out[i.topic] = None
            elif self.exchange.has(i.key, t):
                out[i.topic] = self.exchange.get(i.key, t)
            else:
                lacking.append((i, t))
        return (None, lacking) if lacking else (out, [])

    def _missing(self) -> list[tuple[Hosted, int, list[tuple[Input, int]]]]:
        """Per waiting node: its tick and the bus inputs it lacks (empty when one can run)."""
        out = []
        for h in self.nodes:
            if h.finished:
                continue
            inputs, lacking = self._inputs(h, h.tick)
            if inputs is not None:
                return []
            external = [(i, t) for i, t in lacking if self.exchange.is_external(i.key)]
            if external:
                out.append((h, h.tick, external))
        return out

    def _run_ready(self) -> bool:
        """Step every node that can, again and again until none can; True if any did."""
        ran_any = False
        progress = True
        while progress:
            progress = False
            for h in self.nodes:
                while not h.finished:
                    if h.node.done(h.tick):
                        h.finished = True
                        break
                    inputs, _lacking = self._inputs(h, h.tick)
                    if inputs is None:
                        break
                    self._step(h, h.tick, inputs)
                    h.tick += 1
                    progress = ran_any = True
        self.exchange.flush()
        return ran_any

    def _step(self, h: Hosted, tick: int, inputs: dict[str, Any]) -> None:
        lead = h is self.nodes[0]
        if lead and self._lead_steps == 1:
            self.svc.sections.restart()  # start-up (waiting for the others) is not charged to the ticks
        with self._lock:
            arrived, h.queue = h.queue, []
            dropped, h.dropped = h.dropped, 0
        if dropped:
            h.ctx.log("warning", "queue_full", f"dropped the oldest {dropped} of the messages {h.name} takes as they "
                      f"come: more than {QUEUE_LIMIT} since its last step", tick=tick)
        skip = len(self.keys.prefix) + 1
        for key, msg in arrived:
            h.node.receive(key[skip:], msg)
        t0 = time.thread_time()
        self._send(h, h.node.step(tick, round(tick * self._dt, 9), inputs), tick, t0)
        if lead:
            self._lead_steps += 1
            if self._lead_steps > 1:
                self.svc.sections.ticks += 1
            self.svc.status["tick"] = tick

    def _send(self, h: Hosted, outputs: Any, tick: int, t0: float | None = None) -> None:
        """Hand a step's outputs to this process's consumers and queue them for the bus; send them
        now where a node elsewhere waits for one (or the step yields ``SEND_NOW``), else with the
        next batch. The node's own CPU time (the step's code, less the hand-over) is charged to
        ``node:<name>``: the work share of a run (benchmarks)."""
        t0 = time.thread_time() if t0 is None else t0
        handing = 0.0  # time in the hand-over, not the node's
        urgent = False
        for item in outputs:
            t1 = time.perf_counter()
            if item is SEND_NOW:
                self.exchange.flush()
            else:
                topic, msg = item
                key = h.out_keys.get(topic)
                if key is None:  # as dora does: a node publishes only what it declared
                    self._undeclared(h, topic, tick)
                    continue
                t = getattr(msg, "tick", None)
                t = tick if t is None else t
                self.exchange.publish(h.spec.name, t, key, msg)
                if key in self.produced:
                    self.exchange.offer(key, t, msg)
                    self._hand_over(key, msg)
                urgent = urgent or key in self._awaited
            handing += time.perf_counter() - t1
        self.svc.sections.add(f"node:{h.name}", max(0.0, time.thread_time() - t0 - handing))
        if urgent:
            self.exchange.flush()

    def _undeclared(self, h: Hosted, topic: str, tick: int) -> None:
        """A step's output on a topic its node did not declare: dropped, logged once per topic."""
        if topic not in h.undeclared:
            h.undeclared.add(topic)
            outputs = ", ".join(h.spec.publishes) or "none"
            h.ctx.log("error", "undeclared_output", f"node {h.name} published {topic!r}, which its dataflow entry "
                      f"({h.spec.file or self.dataflow.name}) does not list among its outputs ({outputs}): dropped",
                      key=str(topic), tick=tick)

    def _hand_over(self, key: str, msg: Any) -> None:
        """An output to the nodes here that take it as it comes."""
        takers = self._takers.get(key)
        if takers is None:
            k = zenoh.KeyExpr(key)
            takers = self._takers[key] = [h for expr, h in self._as_it_comes if expr.intersects(k)]
        if takers:
            with self._lock:
                for h in takers:
                    h.enqueue(key, msg)

    # --- realtime ------------------------------------------------------------------------------

    def _run_realtime(self) -> None:
        dt = self.config.tick_dt
        grace = self.config.time.realtime_grace * dt
        wall0: float | None = None  # when tick 0 was (or would have been) due
        if any(h.source for h in self.nodes) and os.environ.get(RESTARTED_ENV):
            self.t0 = self._resume_tick()
        while not self.svc.stopping and not self._over():
            self.svc.beat()
            now = time.monotonic()
            wake = now + IDLE_WAIT
            ran = False
            for h in self.nodes:
                if h.finished:
                    continue
                if h.node.done(h.tick):
                    h.finished = True
                    continue
                if h.source:
                    due = now if wall0 is None else wall0 + h.tick * dt
                    if now < due:
                        wake = min(wake, due)
                        continue
                    stale = [i for i in h.inputs if (t := self._want(i, h.tick)) is not None
                             and self.exchange.newest(i.key) < t]
                    if stale and wall0 is not None and now < due + grace:
                        wake = min(wake, due + grace)
                        continue
                    h.ctx.behind = max(0.0, now - due)
                    h.ctx.late_inputs += len(stale)
                    tick = h.tick
                else:
                    tick = self._newer(h, now)
                    if tick is None:
                        if h.grace_end is not None:
                            wake = min(wake, h.grace_end)
                        continue
                self._step(h, tick, self._latest(h, tick))
                self.exchange.flush()
                h.tick = tick + 1
                ran = True
                if h.source and wall0 is None:
                    wall0 = now - tick * dt  # a resumed run's first tick is due now
            if not ran:
                self.exchange.wait(max(0.0, wake - time.monotonic()))

    def _newer(self, h: Hosted, now: float) -> int | None:
        """Realtime: the newest tick to run ``h`` at, once every unlagged input reached its next
        tick, or once one did and ``REALTIME_GRACE`` of a tick passed (a slow publisher must not
        stop the loop; its last message stands in). Never before each arrived at least once: the
        messages of one burst come one by one, and a step must not start with the first alone."""
        newest = [self.exchange.newest(i.key) for i in h.triggers]
        if not newest or min(newest) >= h.tick:
            h.grace_end = None
            return max(newest) if newest else None
        if max(newest) >= h.tick and min(newest) >= 0:
            h.grace_end = h.grace_end or now + REALTIME_GRACE * self.config.time.control_dt
            if now >= h.grace_end:
                h.grace_end = None
                return max(newest)
        return None

    def _latest(self, h: Hosted, tick: int) -> dict[str, Any]:
        """Realtime: the newest message of each input (late ones counted)."""
        out = {}
        for i in h.inputs:
            want = tick - i.lag
            if want >= 0 and self.exchange.newest(i.key) < want and not h.source:
                h.ctx.late_inputs += 1
            out[i.topic] = self.exchange.latest(i.key)
        return out


def lacking_key(missing: list[tuple[Hosted, int, list[tuple[Input, int]]]]) -> str:
    """The first bus input a waiting node lacks: the one to block on."""
    return missing[0][2][0][0].key


def host_main(argv: list[str] | None = None) -> int:
    """Entry point of every phasmid process: ``python -m phasmid.services --nodes a,b`` hosts
    those node instances (``legs-local-3`` for one leg of a leg node, ``--legs`` for the leg nodes
    of a process); a node with a loop of its own (the recorder) runs alone. The nodes' modules may
    add options of their own (``add_options(parser)``, ``options_settings(args)``: the configuration
    overrides they stand for), which the process takes once it knows its run's dataflow."""
    ensure_runtime_dir()
    chosen: dict[str, Any] = {}

    def extra(p: argparse.ArgumentParser) -> None:
        p.add_argument("--nodes", required=True, help="comma-separated node instances, e.g. "
                       "legs-local,legs-motor,patterns or legs-local-3,legs-motor-3")
        p.add_argument("--legs", help="the legs of the leg nodes this process hosts, e.g. 0,3,4")

    def node_options(cfg: Any, a: argparse.Namespace) -> tuple[Callable[[argparse.ArgumentParser], None],
                                                               Callable[[argparse.Namespace], list[str]]]:
        df = dataflow.use(dataflow.from_spec(cfg.dataflow))
        if problems := df.check():
            raise ValueError(problems[0])
        names = [n.strip() for n in a.nodes.split(",") if n.strip()]
        if a.legs:
            legs = R.parse_leg_subset(a.legs)
            names = [df.instance(n, legs) if df.has(n) and df.node(n).per_leg else n for n in names]
        specs = [df.parse_instance(n)[0] for n in names]
        chosen.update(instances=names, specs=specs)
        modules = [s.source for s in dict.fromkeys(specs)]

        def add(p: argparse.ArgumentParser) -> None:
            for mod in modules:
                if hasattr(mod, "add_options"):
                    mod.add_options(p)

        def settings(b: argparse.Namespace) -> list[str]:
            return [o for mod in modules if hasattr(mod, "options_settings") for o in mod.options_settings(b)]

        return add, settings

    try:
        cfg, args = parse_service_args("host", argv, extra, node_options=node_options)
    except (KeyError, ValueError) as e:
        print(f"phasmid: {str(e).strip(chr(39))}", file=sys.stderr)
        return 2
    instances, specs = chosen["instances"], chosen["specs"]
    if args.name == "host":
        args.name = instances[0] if len(instances) == 1 else "-".join(instances)
    own = [s for s in specs if s.own_loop]
    with Service(args.name, cfg) as svc:
        if own:
            if len(specs) > 1:
                print(f"phasmid: {own[0].name} runs a loop of its own: it cannot share a process (run it alone)",
                      file=sys.stderr)
                return 2
            return own[0].source.own_loop(svc, args)  # type: ignore[union-attr]
        try:
            host = Host(svc, instances)
        except NodeBuildError as e:
            svc.log("error", "bad_node", str(e))
            return 2
        return host.run()
