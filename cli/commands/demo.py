"""``phasmid demo`` (``make demo``): the main job — the robot walks, recorded and evaluated.

Runs the paper's first experiment (walk forward 30 s, CPG tripod) headless in lockstep with the
whole hierarchy (SAPIEN sim with camera, spiking motor primitives, leg behaviours, patterns,
control interface, experiment schedule, MCAP recorder), then measures the recording, judges
it against the experiment's criteria and films it (``phasmid render``). ``--sweep`` runs the foundation's joint sweep instead.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from phasmid.evaluation.stand import summarise
from phasmid.shared.recording.segments import display_name
from phasmid.shared.settings.config import Config
from phasmid.shared.settings.deployment import DeploymentError, load_deployment

from ..options import add_deployment_argument, command, new_run_dir
from ..orchestration.headless import RunFailed, run_headless
from ..orchestration.services import specs
from .evaluate import VIDEO_NAME, evaluate_recordings
from .run import run_experiment

SWEEP_SECONDS = 12.0


def demo(cfg: Config, run_dir: Path, sweep: bool = False, deployment: str | None = None) -> int:
    """The main job (``make demo``): walk forward, recorded, judged and reported; ``sweep``: the
    foundation's joint sweep instead. ``deployment`` packs the nodes into processes."""
    if not sweep:
        rc = run_experiment(cfg, "forward", run_dir=run_dir, deployment=deployment)
        if rc != 0:
            return rc
        # then the report with the walk on video, as `phasmid eval --video` writes it
        recording = json.loads((run_dir / "metrics.json").read_text())["recording"]
        rc = evaluate_recordings([recording], run_dir / "eval", film=cfg)
        video = run_dir / "eval" / VIDEO_NAME
        if rc == 0 and video.exists():
            print(f"the walk on video: {video}")
        return rc
    ticks = round(SWEEP_SECONDS / cfg.time.control_dt)
    print(f"phasmid demo --sweep: standing 2 s, then sweeping each leg in turn; {ticks} lockstep ticks -> {run_dir}",
          flush=True)
    try:
        ran = run_headless(cfg, run_dir, specs(["sim", "sweep", "recorder"], deployment=load_deployment(deployment)),
                           ticks)
    except (RunFailed, DeploymentError) as e:
        print(f"phasmid demo: {e}", file=sys.stderr)
        return 1
    segments, wall = ran.segments, ran.wall
    path = display_name(segments)
    summary = summarise(segments)
    print(summary.text())
    print(f"wall time {wall:.1f} s for {SWEEP_SECONDS:.0f} s simulated (real-time factor {SWEEP_SECONDS / wall:.1f})")
    print(f"recording: {path}")
    return ran.exit_code or (0 if summary.ok else 1)


def register(sub: Any) -> None:
    """The ``demo`` command and its options."""
    d = command(sub, "demo", cmd_demo, "the main job: run, record and evaluate", owns_run=lambda a: True,
                named_bus_joins=True)
    d.add_argument("--run-dir")
    d.add_argument("--sweep", action="store_true", help="the foundation demo: stand and sweep the joints")
    add_deployment_argument(d)


def cmd_demo(cfg: Config, a: argparse.Namespace) -> int:
    """The demo in a run folder of its own."""
    return demo(cfg, new_run_dir(a.run_dir), sweep=a.sweep, deployment=a.deployment)
