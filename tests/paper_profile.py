"""The paper's experiments profile (``make paper``): each experiment of the paper, and its variants,
with each pattern the docs say it passes with, as a real ``phasmid run`` (packed, lockstep) in a
``phasmid sweep``, judged by the experiment's own criteria.

* forward, circle, zigzag, obstacle and braitenberg (its ``left``, ``right``, ``far`` and
  ``distractor`` variants too) with the CPG tripod and with Cruse;
* forward_long with CPG Local: the paper's drift out of the tripod, as the tripod synchrony of
  the first and the last 10 s window (judged by the experiment's criteria);

and, reported beside them, not counted in the pass count (the forward criteria are for speed 1):
forward with both patterns at speeds 0.3 and 0.6 (how the coordination changes with speed; speed
1 is the judged run), Cruse from a seeded random start (seed 3), and CPG Local's drift on seeds 1
and 2 too.

Writes ``summary.json`` into ``--out`` (one run folder per case beside it; the same folder
resumes) and, with ``--results``, there too (``make paper``: results/paper.json, which the docs'
figures of these runs come from: scripts/figures.py). Exits 1 when a case fails its criteria.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from phasmid.cli.commands.sweep import Case, sweep

PATTERNS = ("cpg", "cruse")
JUDGED = [("forward", None), ("circle", None), ("zigzag", None), ("obstacle", None), ("braitenberg", None),
          ("braitenberg", "left"), ("braitenberg", "right"), ("braitenberg", "far"), ("braitenberg", "distractor")]
DRIFT = ("forward_long", None, "cpg-local")
SPEEDS = (0.3, 0.6)  # the coordination's speeds besides the judged runs' 1
RANDOM_START_SEED = 3
DRIFT_SEEDS = (1, 2)  # besides the run's own seed
REPORTED = ("distance", "tripod_sync", "tripod_sync_first", "tripod_sync_last", "turns", "heading_reversals", "target_reached_at",
            "legs_in_stance_mean", "duty_factor_mean", "tripod_coordination", "tetrapod_coordination",
            "roll_abs_max", "pitch_abs_max")


def paper_cases(seed: int | None = None) -> list[Case]:
    """The judged cases, in a fixed order (``seed``: the runs' seed; None: the default)."""
    cases = [Case(e, v, p, seed) for e, v in JUDGED for p in PATTERNS]
    return [*cases, Case(DRIFT[0], DRIFT[1], DRIFT[2], seed)]


def reported_cases(seed: int | None = None) -> dict[str, Case]:
    """The cases reported beside them, by the name the docs' figures use, in a fixed order."""
    out = {f"{p}_speed_{sp:g}".replace(".", "p"): Case("forward", None, p, seed, speed=sp) for p in PATTERNS for sp in SPEEDS}
    out["random_start"] = Case("forward", None, "cruse", RANDOM_START_SEED, sets=("gait.random_start=true",))
    return out | {f"drift_seed{s}": Case(DRIFT[0], DRIFT[1], DRIFT[2], s) for s in DRIFT_SEEDS}


def result_of(case: Case, folder: Path) -> dict[str, Any]:
    """One case's verdict, failed criteria and the reported metrics it has (None: no run result)."""
    metrics = folder / "runs" / case.id / "metrics.json"
    row: dict[str, Any] = {"case": case.id, "experiment": case.experiment, "variant": case.variant,
                           "pattern": case.pattern, "speed": case.speed, "seed": case.seed, "sets": list(case.sets)}
    if not metrics.exists():
        return {**row, "passed": False, "failed": ["no result (see its run.log)"], "metrics": {}}
    body = json.loads(metrics.read_text())
    mt = body.get("metrics", {})
    return {**row, "passed": bool(body.get("pass")), "failed": [c["metric"] for c in body.get("criteria", []) if not c["pass"]],
            "metrics": {k: mt[k] for k in REPORTED if isinstance(mt.get(k), int | float)}}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="runs/paper", help="profile folder (the same folder resumes)")
    ap.add_argument("--seed", type=int, help="the runs' seed (default: the configuration's)")
    ap.add_argument("--workers", type=int, default=2, help="runs at once")
    ap.add_argument("--results", help="also write summary.json here (make paper: results/paper.json)")
    a = ap.parse_args(argv)
    from phasmid.shared.settings.config import build_config

    folder = Path(a.out)
    cases, reported = paper_cases(a.seed), reported_cases(a.seed)
    sweep(cases + list(reported.values()), folder, a.workers, None)
    rows = [result_of(c, folder) for c in cases]
    extra = {name: result_of(c, folder) for name, c in reported.items()}
    body = {"seed": build_config().run.seed if a.seed is None else a.seed, "passed": sum(r["passed"] for r in rows),
            "cases": rows, "reported": extra}
    for path in [folder / "summary.json", *([Path(a.results)] if a.results else [])]:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(body, indent=2) + "\n")
    for r in rows:
        print(f"{r['case']:<40} {'pass' if r['passed'] else 'FAIL ' + ' '.join(r['failed'])}")
    print(f"paper profile: {body['passed']} of {len(rows)} pass")
    return 0 if body["passed"] == len(rows) else 1


if __name__ == "__main__":
    sys.exit(main())
