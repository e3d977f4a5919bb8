"""``phasmid sweep EXPERIMENT``: many isolated headless runs as tasks on Dask distributed.

Each case of the sweep (variant × pattern × speed × seed × every ``--set`` value × every ``--place``) is
one ``phasmid run`` in a process of its own, on its own bus port (runs are isolated), as a task on
a Dask cluster: a local one by default, an existing scheduler with ``--scheduler ADDRESS``, so the
same command scales from a laptop to a cluster (workers there need phasmid installed and the
sweep folder on a shared file system). A failed run is a row with its exit code, not the end of
the sweep; a sweep started again in the same folder runs only the cases without a result.

Writes into the sweep folder: ``runs/<case>/`` (each run's recording, logs and metrics.json),
``results.json`` and ``results.csv`` (one row per case) and ``summary.html`` (pass rate per case
group and the distribution of each metric).
"""

from __future__ import annotations

import argparse
import csv
import html
import itertools
import json
import re
import shlex
import subprocess
import sys
import time
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any

from phasmid.shared.runtime.process_args import add_dataflow_argument

from ..options import check_dataflow_file, command
from ..orchestration.launcher import _die_with_parent

# The metrics shown in the table and the summary (all of metrics.json stays in each run folder).
TABLE_METRICS = ("distance", "lateral_ratio", "heading_change", "legs_in_stance_mean", "duty_factor_mean",
                 "tripod_coordination", "tetrapod_coordination", "obstacle_cleared", "target_surface_distance_min",
                 "roll_abs_max", "pitch_abs_max", "real_time_factor")
DEFAULT_VARIANT = "default"  # in --variants: the experiment as it is, no variant
RUN_TIMEOUT = 1800.0  # s: a run that hangs this long is a failed case
# Sweeps run packed: the same payloads as one process per layer (tested), in less time per run.
SWEEP_DEPLOYMENT = "packed"


@dataclass(frozen=True)
class Case:
    """One run of the sweep."""

    experiment: str
    variant: str | None = None
    pattern: str | None = None
    seed: int | None = None
    sets: tuple[str, ...] = ()
    place: str | None = None
    speed: float | None = None
    extra: tuple[str, ...] = field(default=())
    deployment: str = SWEEP_DEPLOYMENT  # how each run packs its nodes into processes (not part of the case's id)

    @property
    def id(self) -> str:
        """A folder name that says what the case is."""
        parts = [self.experiment, self.variant or "", self.pattern or "", "" if self.speed is None else f"speed{self.speed:g}",
                 "" if self.seed is None else f"seed{self.seed}", *self.sets, self.place or ""]
        return re.sub(r"[^A-Za-z0-9_.@+-]+", "_", "-".join(p for p in parts if p)).strip("_")

    def argv(self, run_dir: Path) -> list[str]:
        """The ``phasmid run`` command line of this case."""
        a = [sys.executable, "-m", "phasmid.cli.main", "run", self.experiment, "--run-dir", str(run_dir)]
        if self.variant:
            a += ["--variant", self.variant]
        if self.pattern:
            a += ["--pattern", self.pattern]
        if self.seed is not None:
            a += ["--seed", str(self.seed)]
        for s in self.sets:
            a += ["--set", s]
        if self.place:
            a += ["--place", self.place]
        if self.speed is not None:
            a += ["--speed", f"{self.speed:g}"]
        return [*a, "--deployment", self.deployment, *self.extra]


def split_list(text: str | None) -> list[str]:
    """``a,b,c`` -> [a, b, c]; None or empty -> []."""
    return [x.strip() for x in (text or "").split(",") if x.strip()]


def expand_sets(sets: list[str]) -> list[list[str]]:
    """``--set k=v1,v2`` (repeatable) -> every combination of ``k=v`` overrides. A value with a
    comma inside brackets (a list) stays one value."""
    axes = []
    for item in sets:
        if "=" not in item:
            raise ValueError(f"--set {item!r} is not section.key=value[,value...]")
        key, values = item.split("=", 1)
        parts = re.split(r",(?![^\[]*\])", values)
        axes.append([f"{key}={v}" for v in parts if v])
    return [list(c) for c in itertools.product(*axes)] if axes else [[]]


def cases(experiment: str, variants: list[str], patterns: list[str], seeds: list[str], sets: list[str],
          places: list[str], extra: list[str], speeds: list[str] | None = None,
          deployment: str = SWEEP_DEPLOYMENT) -> list[Case]:
    """Every case of the sweep, in a fixed order."""
    out = []
    variants = [None if v == DEFAULT_VARIANT else v for v in variants]
    for v, p, sp, s, st, pl in itertools.product(variants or [None], patterns or [None], speeds or [None],
                                                 seeds or [None], expand_sets(sets), places or [None]):
        out.append(Case(experiment, v, p, int(s) if s is not None else None, tuple(st), pl,
                        float(sp) if sp is not None else None, tuple(extra), deployment))
    return out


def run_case(case: Case, run_dir: str) -> dict[str, Any]:
    """Run one case (on a Dask worker): its row of the results table."""
    folder = Path(run_dir)
    folder.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    try:
        # the run dies with the sweep: a stopped sweep leaves no run behind
        r = subprocess.run(case.argv(folder), capture_output=True, text=True, timeout=RUN_TIMEOUT,
                           preexec_fn=_die_with_parent)
        rc, tail = r.returncode, (r.stdout + r.stderr)[-2000:]
    except subprocess.TimeoutExpired:
        rc, tail = 124, f"timed out after {RUN_TIMEOUT:.0f} s"
    (folder / "run.log").write_text(tail)
    metrics_file = folder / "metrics.json"
    result = json.loads(metrics_file.read_text()) if metrics_file.exists() else {}
    return row(case, rc, result, time.monotonic() - t0, tail if not result else "")


def row(case: Case, rc: int, result: dict[str, Any], wall: float, error: str = "") -> dict[str, Any]:
    """The table row of a finished case."""
    mt = result.get("metrics", {})
    out: dict[str, Any] = {"case": case.id, "experiment": case.experiment, "variant": case.variant or "",
                           "pattern": result.get("pattern", case.pattern or ""), "speed": case.speed or "",
                           "seed": result.get("seed", case.seed),
                           "set": " ".join(case.sets), "place": case.place or "",
                           "deployment": result.get("deployment", case.deployment), "rc": rc,
                           "pass": bool(result.get("pass", False)), "wall_s": round(wall, 1),
                           "recording": result.get("recording", "")}
    for k in TABLE_METRICS:
        if isinstance(mt.get(k), int | float):
            out[k] = round(float(mt[k]), 4)
    failed = [c["metric"] for c in result.get("criteria", []) if not c["pass"]]
    out["failed_criteria"] = " ".join(failed)
    out["error"] = error[-300:].replace("\n", " ") if error else ""
    return out


def group_key(r: dict[str, Any]) -> str:
    """Rows that differ only by seed form one group of the summary."""
    speed = f"speed {r['speed']:g}" if r.get("speed") else ""
    return " ".join(x for x in (r["variant"], r["pattern"], speed, r["set"], r["place"]) if x) or r["experiment"]


def write_results(folder: Path, rows: list[dict[str, Any]]) -> None:
    """results.json, results.csv and summary.html."""
    rows = sorted(rows, key=lambda r: r["case"])
    (folder / "results.json").write_text(json.dumps(rows, indent=1) + "\n")
    columns = list(dict.fromkeys(k for r in rows for k in r))
    with open(folder / "results.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=columns)
        w.writeheader()
        w.writerows(rows)
    (folder / "summary.html").write_text(summary_html(rows))


def summary_html(rows: list[dict[str, Any]]) -> str:
    """Pass rate per group and the spread of each metric, as one self-contained page."""
    groups: dict[str, list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault(group_key(r), []).append(r)
    metrics = [k for k in TABLE_METRICS if any(k in r for r in rows)]
    head = "".join(f"<th>{html.escape(k)}<br><small>min / median / max</small></th>" for k in metrics)
    body = []
    for name, rs in sorted(groups.items()):
        passed = sum(r["pass"] for r in rs)
        cells = []
        for k in metrics:
            vals = sorted(r[k] for r in rs if k in r)
            cells.append(f"<td>{vals[0]:.3g} / {vals[len(vals) // 2]:.3g} / {vals[-1]:.3g}</td>" if vals else "<td>-</td>")
        colour = "#d4edda" if passed == len(rs) else "#f8d7da" if passed == 0 else "#fff3cd"
        body.append(f"<tr><td>{html.escape(name)}</td><td style='background:{colour}'>{passed}/{len(rs)}</td>{''.join(cells)}</tr>")
    total = sum(r["pass"] for r in rows)
    return (f"<!doctype html><html><head><meta charset='utf-8'><title>phasmid sweep</title><style>"
            "body{font-family:sans-serif} table{border-collapse:collapse} td,th{border:1px solid #ccc;padding:3px 6px}"
            f"</style></head><body><h1>phasmid sweep: {total}/{len(rows)} runs pass</h1>"
            f"<table><tr><th>case</th><th>pass</th>{head}</tr>{''.join(body)}</table></body></html>\n")


FINISHED = (0, 1)  # phasmid run's exit codes with a verdict (pass, fail); others are errors, run again


def load_done(folder: Path) -> dict[str, dict[str, Any]]:
    """Rows of the cases finished before (the results table is rewritten after every run), so a
    sweep started again resumes; a case that ended in an error (no verdict) runs again."""
    previous = folder / "results.json"
    rows = json.loads(previous.read_text()) if previous.exists() else []
    return {r["case"]: r for r in rows if r["rc"] in FINISHED and r.get("recording")}  # a recording: it ran


def sweep(case_list: list[Case], folder: Path, workers: int, scheduler: str | None, out=print) -> list[dict[str, Any]]:
    """Run the cases not yet done on Dask; returns every row (old and new) and writes the results."""
    from dask.distributed import Client, LocalCluster, as_completed

    folder.mkdir(parents=True, exist_ok=True)
    done = load_done(folder)
    todo = [c for c in case_list if c.id not in done]
    rows = [done[c.id] for c in case_list if c.id in done]
    out(f"phasmid sweep: {len(case_list)} cases, {len(rows)} done before, {len(todo)} to run -> {folder}")
    if not todo:
        write_results(folder, rows)
        return rows
    # threads are enough: each task waits on a run in its own process
    cluster = None if scheduler else LocalCluster(n_workers=workers, threads_per_worker=1, processes=False,
                                                  dashboard_address=None)
    with Client(scheduler or cluster) as client:
        futures = {client.submit(run_case, c, str(folder / "runs" / c.id), key=f"run-{c.id}", pure=False): c
                   for c in todo}
        for fut in as_completed(futures):
            case = futures[fut]
            try:
                r = fut.result()
            except Exception as e:  # a worker that failed is one failed case, not the sweep's end
                r = row(case, -1, {}, 0.0, f"{type(e).__name__}: {e}")
            rows.append(r)
            write_results(folder, rows)  # after every run: an interrupted sweep keeps what it has
            verdict = "pass" if r["pass"] else f"FAIL (rc {r['rc']}{': ' + r['failed_criteria'] if r['failed_criteria'] else ''})"
            out(f"[{len(rows)}/{len(case_list)}] {case.id}: {verdict} ({r['wall_s']:.0f} s)")
    if cluster is not None:
        cluster.close()
    return rows


def register(sub: Any) -> None:
    """The ``sweep`` command and its options."""
    sw = command(sub, "sweep", cmd_sweep, "many isolated runs of an experiment as tasks on Dask (a results table)",
                 config=False)
    sw.add_argument("experiment")
    sw.add_argument("--variants", help="comma-separated variants ('default': the experiment without one)")
    sw.add_argument("--patterns", help="comma-separated patterns")
    sw.add_argument("--seeds", help="comma-separated seeds")
    sw.add_argument("--speeds", help="comma-separated walking speeds (phasmid run --speed)")
    sw.add_argument("--set", dest="sweep_sets", action="append", default=[], metavar="KEY=V1,V2",
                    help="a configuration value to sweep (repeatable: every combination)")
    sw.add_argument("--places", help="semicolon-separated NAME=BEARING@RANGE placements (phasmid run --place)")
    sw.add_argument("--run-args", default="", help="more phasmid run arguments for every case, e.g. '--speed 0.5'")
    sw.add_argument("--workers", type=int, default=1, help="runs at once on the local cluster")
    sw.add_argument("--scheduler", help="address of an existing Dask scheduler (default: a local cluster)")
    sw.add_argument("--out", help="sweep folder (default runs/sweep-<experiment>-<time>); the same folder resumes")
    sw.add_argument("--deployment", metavar="NAME|FILE", help="how each run packs its nodes into processes "
                    "(default packed; layers: one process per layer)")
    add_dataflow_argument(sw)


def cmd_sweep(_cfg: None, a: argparse.Namespace) -> int:
    """The cases of the arguments, run; a results table and a summary page."""
    places = [p.strip() for p in (a.places or "").split(";") if p.strip()]
    run_args = shlex.split(a.run_args)
    if a.dataflow:  # every run of the sweep with it, checked once here first
        if (why := check_dataflow_file(a.dataflow)) is not None:
            print(f"phasmid sweep: {why}", file=sys.stderr)
            return 2
        run_args += ["--dataflow", str(Path(a.dataflow).resolve())]
    try:
        todo = cases(a.experiment, split_list(a.variants), split_list(a.patterns), split_list(a.seeds), a.sweep_sets,
                     places, run_args, split_list(a.speeds), a.deployment or SWEEP_DEPLOYMENT)
    except ValueError as e:
        print(f"phasmid sweep: {e}", file=sys.stderr)
        return 2
    folder = Path(a.out) if a.out else Path("runs") / f"sweep-{Path(a.experiment).stem}-{datetime.now():%Y%m%d-%H%M%S}"
    rows = sweep(todo, folder, a.workers, a.scheduler, out=lambda s: print(s, flush=True))
    passed = sum(r["pass"] for r in rows)
    print(f"phasmid sweep: {passed}/{len(rows)} runs pass; {folder / 'results.csv'}, {folder / 'summary.html'}")
    return 0
