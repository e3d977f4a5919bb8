"""patterns: the high-level control layer, multi-leg coordination patterns (docs/patterns.md).

Consumes legs/<i>/behaviour of all six legs and sim/imu (lag 0), control/drive (lag 1); publishes
patterns/motivation and patterns/state every tick.
Delays: a drive of tick k - 1 acts at tick k; the motivation of tick k reaches the legs at k + 1.
"""

from __future__ import annotations

import sys

from phasmid.shared.runtime.node import run_lockstep
from phasmid.shared.runtime.process_args import parse_service_args
from phasmid.shared.runtime.service import Service
from phasmid.shared.world import robot as R

from .coordinator import Coordinator


def main(argv: list[str] | None = None) -> int:
    cfg, args = parse_service_args("patterns", argv)
    with Service(args.name, cfg) as svc:
        k = svc.keys
        coord = Coordinator(cfg.gait, cfg.time.control_dt, cfg.patterns)

        def step(tick: int, stamp: float, inputs: dict) -> list:
            legs = [inputs[k.leg_behaviour(i)] for i in range(R.LEG_COUNT)]
            stamp = next((b.stamp for b in legs if b is not None), stamp)
            with svc.sections.time("coordination"):
                motivation, state = coord.step(tick, stamp, inputs[k.control_drive], legs, inputs[k.sim_imu])
            svc.status.update(walking=state.walking, pattern=state.active, flips=getattr(coord.cpg, 'flips', 0))
            return [(k.pattern_motivation, motivation), (k.pattern_state, state)]

        return run_lockstep(svc, "patterns", [k.pattern_motivation, k.pattern_state], step)


if __name__ == "__main__":
    sys.exit(main())
