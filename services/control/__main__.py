"""control: the high-level control interface (docs/architecture.md).

Consumes control/cmd/<source> from any number of sources (validated; garbage is logged and
ignored) and sim/clock (lag 0); publishes control/drive every tick with the winning source.
Sources named in ``control.lockstep_sources`` are waited for in lockstep (lag 1) and then pace
control by themselves (no sim/clock: one link and its wake-ups less per tick); the others are
taken when they arrive (their time is the tick at which control sees them).
"""

from __future__ import annotations

import sys
import threading

from phasmid.shared.runtime.node import run_lockstep
from phasmid.shared.runtime.process_args import parse_service_args
from phasmid.shared.runtime.service import Service
from phasmid.shared.schema import messages as m

from .arbiter import Arbiter


def main(argv: list[str] | None = None) -> int:
    cfg, args = parse_service_args("control", argv)
    with Service(args.name, cfg) as svc:
        k = svc.keys
        arbiter = Arbiter(cfg.control)
        lock = threading.Lock()
        inbox: list[tuple[str, m.ControlCommand]] = []
        synced = set(cfg.control.lockstep_sources)

        def on_command(key: str, cmd: m.ControlCommand) -> None:
            source = key.rsplit("/", 1)[-1]
            if source not in synced:
                with lock:
                    inbox.append((source, cmd))

        svc.subscribe(k.key("control/cmd/*"), m.ControlCommand, on_command)
        last_source = "none"

        def step(tick: int, stamp: float, inputs: dict) -> list:
            nonlocal last_source
            with lock:
                arrived, inbox[:] = list(inbox), []
            for source, cmd in arrived:
                arbiter.offer(source, cmd, stamp)
            for s in sorted(synced):
                cmd = inputs[k.control_cmd(s)]
                if cmd is not None:
                    arbiter.offer(s, cmd, stamp)
            with svc.sections.time("arbitration"):
                drive = arbiter.resolve(tick, stamp)
            if drive.source != last_source:
                svc.log("info", "source_changed", f"tick {tick}: {last_source} -> {drive.source} ({drive.direction})",
                        tick=tick)
                last_source = drive.source
            svc.status.update(source=drive.source, direction=drive.direction)
            return [(k.control_drive, drive)]

        # inputs: the paced sources, or the clock
        return run_lockstep(svc, "control", [k.control_drive], step, sources=synced)


if __name__ == "__main__":
    sys.exit(main())
