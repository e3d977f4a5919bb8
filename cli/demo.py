"""``phasmid demo`` (``make demo``): the main job of this stage, run, recorded and evaluated.

Foundation stage: the robot stands, then a joint sweep is commanded over Zenoh (one leg at a
time lifts and swings while five stand), all in lockstep, recorded to MCAP, and summarised
from the recording read back with the mcap reader.
"""

from __future__ import annotations

import sys
from pathlib import Path

from phasmid.evaluation.stand import summarise
from phasmid.shared.config import Config

from .headless import RunFailed, run_headless
from .services import specs

DEMO_SECONDS = 12.0


def demo(cfg: Config, run_dir: Path) -> int:
    ticks = round(DEMO_SECONDS / cfg.time.control_dt)
    print(f"phasmid demo: standing 2 s, then sweeping each leg in turn; {ticks} lockstep ticks -> {run_dir}",
          flush=True)
    try:
        path, wall = run_headless(cfg, run_dir, specs(["sim", "sweep", "recorder"]), ticks)
    except RunFailed as e:
        print(f"phasmid demo: {e}", file=sys.stderr)
        return 1
    summary = summarise(path)
    print(summary.text())
    print(f"wall time {wall:.1f} s for {DEMO_SECONDS:.0f} s simulated (real-time factor {DEMO_SECONDS / wall:.1f})")
    print(f"recording: {path}")
    return 0 if summary.ok else 1
