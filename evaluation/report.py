"""``phasmid eval``: metrics and a self-contained HTML report (figures embedded) from recordings.

One recording (a file, or a run folder whose segments are read as one): metrics.json +
report.html. Two: the same for each, plus a comparison page with the metrics side by side and
overlaid trajectories and phases. A file (or segment) cut short (recorder killed) is repaired
into a temporary copy first and the report says so; a file that is not MCAP or has no usable
channels gives one clear line, never a traceback.
"""

from __future__ import annotations

import base64
import html
import io
import json
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt

from phasmid.shared.recording.recover import RecoverError, recover
from phasmid.shared.recording.segments import SegmentError, display_name, resolve
from phasmid.shared.settings.experiment import Bound

from . import figures as F
from .health import HealthBuilder, control_dt
from .metric_catalogue import grouped
from .metrics import SeriesBuilder, compute_series, judge
from .reader import Recording, RecordingError
from .rundata import RunData, RunDataBuilder, spike_thinning

NEEDED = ("sim/pose", "sim/clock")  # without these nothing can be measured


@dataclass
class Video:
    """A film of the run beside its report (``phasmid eval --video``): its file name and a still (PNG)."""

    name: str
    still_png: bytes


@dataclass
class Evaluation:
    path: Path
    metrics: dict[str, Any]
    criteria: list[dict[str, Any]]
    passed: bool | None
    health: dict[str, Any]
    data: RunData
    notes: list[str] = field(default_factory=list)
    info: dict[str, str] = field(default_factory=dict)
    video: Video | None = None


class EvalError(Exception):
    """The recording cannot be evaluated (the message says why, in one line)."""


def _usable(path: Path, notes: list[str], workdir: Path) -> Path:
    """``path`` if it reads as a finished MCAP file, else its salvage (``phasmid recover``)
    in ``workdir``, noted; EvalError when there is nothing to salvage."""
    try:
        Recording([path]).close()  # this file alone (a base name would bring its later segments)
        return path
    except RecordingError as e:
        if not path.exists() or path.stat().st_size == 0:
            raise EvalError(f"{path}: {'empty file' if path.exists() else 'no such file'}") from e
        if "not an MCAP file" in str(e):
            raise EvalError(str(e)) from e
        workdir.mkdir(parents=True, exist_ok=True)
        fixed = workdir / (path.stem + ".recovered.mcap")
        try:
            res = recover(path, fixed)
        except RecoverError as e2:
            raise EvalError(str(e2)) from e2
        notes.append(f"The recording was cut short ({e}); evaluated the {res.messages} messages that "
                     f"`phasmid recover` salvaged into {fixed.name}. The report covers the run up to the cut.")
        return fixed


def _open(path: Path | list[Path], notes: list[str], workdir: Path) -> Recording:
    """The recording (a file, a run folder or segments), each cut-short segment salvaged."""
    try:
        files = resolve(path) if isinstance(path, Path) else path
    except SegmentError as e:
        raise EvalError(str(e)) from e
    name = path if isinstance(path, Path) else display_name(path)
    return Recording([_usable(p, notes, workdir) for p in files], name=name)


def evaluate(path: str | Path | list[Path], leg: int = 0, workdir: Path | None = None,
             progress: Callable[[int, int], None] | None = None) -> Evaluation:
    """Everything the report needs for one recording (a file, a run folder or its segments);
    ``progress(bytes read, bytes in all)`` is called along the one pass over it."""
    path = Path(path) if isinstance(path, str | Path) else [Path(p) for p in path]
    notes: list[str] = []
    workdir = workdir or Path(tempfile.mkdtemp(prefix="phasmid-eval-"))
    with _open(path, notes, workdir) as rec:
        path = rec.path
        missing = [s for s in NEEDED if not rec.has(s)]
        if len(missing) == len(NEEDED):
            have = ", ".join(sorted(rec.channels)) or "none"
            raise EvalError(f"{path}: no sim/pose and no sim/clock: nothing to measure (channels: {have})")
        for s in missing:
            notes.append(f"channel {s} is missing: what depends on it is left out")
        for group, what in (("legs/0/behaviour", "behaviour and gait plots"), ("legs/0/spikes", "spike plots"),
                            ("legs/0/command", "commanded joints"), ("patterns/state", "pattern timeline")):
            if not rec.has(group):
                notes.append(f"channel {group} is missing: no {what}")
        # one pass over the file for everything: metrics, the figures' data and the health
        sb, rb, hb = SeriesBuilder(), RunDataBuilder(leg, spike_thinning(rec, leg)), HealthBuilder(control_dt(rec))
        rec.scan(sb.registrations() + rb.registrations() + hb.registrations(), progress)
        series = sb.build()
        metrics = compute_series(series)
        data = rb.build(series)
        hl = hb.build(rec)
        meta = rec.metadata().get("run", {})
        info = {k: meta[k] for k in ("git_revision", "command_line", "seed", "started", "host") if k in meta}
        info["dataflow"] = _dataflow_name(meta.get("config", ""))
    criteria: list[dict[str, Any]] = []
    passed = None
    if data.criteria:
        bounds = {k: Bound(**v) for k, v in data.criteria.items()}
        passed, criteria = judge(metrics, bounds)
    metrics["real_time_factor"] = hl.get("real_time_factor", 0.0)
    return Evaluation(path, metrics, criteria, passed, hl, data, notes, info)


def _dataflow_name(config_json: str) -> str:
    """The dataflow a run was recorded with: "phasmid", or the user's file."""
    try:
        spec = json.loads(config_json).get("dataflow") if config_json else None
    except (ValueError, AttributeError):
        return "unknown"
    return spec.get("name", "unknown") if isinstance(spec, dict) else "phasmid"


# --- HTML -----------------------------------------------------------------------------------


def _png(fig: plt.Figure) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    plt.close(fig)
    return base64.b64encode(buf.getvalue()).decode()


def _figure(fig: plt.Figure, caption: str) -> str:
    return (f'<figure><img alt="{html.escape(caption)}" src="data:image/png;base64,{_png(fig)}">'
            f"<figcaption>{html.escape(caption)}</figcaption></figure>")


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, list):
        return "[" + ", ".join(_fmt(x) for x in v[:12]) + (", ..." if len(v) > 12 else "") + "]"
    return html.escape(str(v))


def _table(rows: list[list[Any]], head: list[str]) -> str:
    th = "".join(f"<th>{html.escape(h)}</th>" for h in head)
    body = "".join("<tr>" + "".join(f"<td>{_fmt(c)}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><thead><tr>{th}</tr></thead><tbody>{body}</tbody></table>"


STYLE = """body{font-family:system-ui,sans-serif;margin:2em;max-width:1100px;color:#222}
table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #ccc;padding:3px 8px;font-size:13px;text-align:left}
th{background:#f0f0f0}.pass{color:#070;font-weight:bold}.fail{color:#b00;font-weight:bold}
figure{margin:1.5em 0}figcaption{font-size:13px;color:#555}img{max-width:100%}.note{background:#fff6d5;padding:6px}"""


def _page(title: str, body: str) -> str:
    return (f'<!DOCTYPE html><html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>'
            f"<style>{STYLE}</style></head><body><h1>{html.escape(title)}</h1>{body}</body></html>\n")


def report_html(ev: Evaluation) -> str:
    """The single-run report."""
    d, parts = ev.data, []
    name = d.experiment or ev.path.stem
    if ev.notes:
        parts.append("".join(f'<p class="note">{html.escape(n)}</p>' for n in ev.notes))
    parts.append(_table([[k, v] for k, v in ev.info.items()] + [["recording", str(ev.path)]], ["run", ""]))
    if ev.criteria:
        verdict = '<span class="pass">PASS</span>' if ev.passed else '<span class="fail">FAIL</span>'
        parts.append(f"<h2>Criteria: {verdict}</h2>")
        parts.append(_table([[c["metric"], c["value"] if c["value"] is not None else "missing", c["bound"],
                              "pass" if c["pass"] else "FAIL"] for c in ev.criteria], ["metric", "value", "bound", "verdict"]))
    parts.append("<h2>Figures</h2>")
    parts.append(_figure(F.trajectory([(name, d)]), "Body trajectory from above: start (circle), end (square), "
                         "objects, and the commanded direction changes with their source."))
    if ev.video is not None:
        still = base64.b64encode(ev.video.still_png).decode()
        caption = (f"The walk on video ({ev.video.name}, beside this report): the recorded joints and pose played back "
                   "into the sim's scene, with the time, the command and the pattern.")
        parts.append(f'<figure><video controls width="640" src="{html.escape(ev.video.name)}" '
                     f'poster="data:image/png;base64,{still}"></video>'
                     f"<figcaption>{html.escape(caption)}</figcaption></figure>")
    if len(d.series.phase_t):
        parts.append(_figure(F.footfall(d), "Footfall diagram: stance of each leg as bars."))
        parts.append(_figure(F.coordination(d, ev.metrics), "Coordination: legs in stance over the walk, duty "
                             "factor per leg, tripod and tetrapod coordination strengths (docs/experiments.md); "
                             "with a leg lost, where the remaining legs of its side lift off relative to each "
                             "other (R = 1: locked in one phase)."))
    if len(d.series.profile_tick):
        parts.append(_figure(F.ground_profile(d), "The ground ahead as the ground-sensing node reported it (its "
                             "confident bins, placed by the true pose) over the ground the robot met."))
    if d.legs:
        parts.append(_figure(F.behaviours(d), f"Leg {d.leg}: motivation, activity and reflection of swing (orange) "
                             "and stance (blue), alternating."))
    if d.patterns:
        parts.append(_figure(F.pattern_timeline(d), "Activity of the coordination patterns (complementary: one at a time)."))
    if len(d.commands) or len(d.joints):
        parts.append(_figure(F.joints(d), f"Leg {d.leg}: joint angles commanded by the spiking primitives vs measured."))
    if d.spikes:
        parts.append(_figure(F.motor_spikes(d), f"Leg {d.leg}: mean firing rate of each population of its primitives."))
    if len(d.brait_t):
        parts.append(_figure(F.braitenberg(d), "Braitenberg: red fractions of the camera halves (top) and the "
                             "spikes of the 8 neurons (bottom)."))
    # the metrics that mean something for this run, by kind (metrics.json keeps every one)
    parts.append("<h2>Metrics</h2>")
    for group, rows in grouped(ev.metrics, name, ev.criteria).items():
        parts.append(f"<h3>{html.escape(group)}</h3>")
        parts.append(_table(rows, ["metric", "value", "unit", "meaning"]))
    parts.append("<h2>Recording health</h2>")
    h = ev.health
    parts.append(_table([[k, v.get("count"), v.get("missing_ticks", "-"), v.get("duplicates", "-"), v.get("rejected", "-"),
                          v.get("lost", "-"), v.get("schema")] for k, v in h["channels"].items()],
                        ["channel", "messages", "missing ticks", "duplicates dropped", "rejected",
                         "lost (disk)", "schema"]))
    parts.append(_table([["mode", h.get("mode")], ["real-time factor", h.get("real_time_factor", "n/a")],
                         ["lockstep stalls", len(h["stalls"])], ["rejected inputs (log events)", h["rejected_inputs"]],
                         ["errors", len(h["errors"])]], ["", ""]))
    if len(h["segments"]) > 1:  # a restarted recorder: what each segment holds, and the gaps
        parts.append(_table([[g["file"], g["messages"], g["first_s"], g["last_s"],
                              "-" if g["gap_before_s"] is None else g["gap_before_s"]] for g in h["segments"]],
                            ["segment", "messages", "first message (s)", "last message (s)", "gap before (s)"]))
    if h["hop_latency"]:
        parts.append(_table([[k, v["median_ms"], v["p95_ms"]] for k, v in h["hop_latency"].items()],
                            ["hop (receive-time difference)", "median (ms)", "p95 (ms)"]))
    for st in h["stalls"][:20]:
        parts.append(f'<p class="note">stall: {html.escape(st["process"])} at tick {st["tick"]}: {html.escape(st["message"])}</p>')
    return _page(f"phasmid report: {name}", "".join(parts))


def labels(evs: list[Evaluation]) -> list[str]:
    """A name per run for a comparison: its experiment, or its letter and file where they share one."""
    names = [ev.data.experiment or ev.path.stem for ev in evs]
    if len(set(names)) < len(names):
        names = [f"{run_letter(k)}: {_run_name(ev)}" for k, ev in enumerate(evs)]
    return names


def _run_name(ev: Evaluation) -> str:
    """A recording's name for people: its run folder for ``run.mcap`` files, else the file's."""
    return ev.path.parent.name if ev.path.stem == "run" else ev.path.name


def compare_html(evs: list[Evaluation]) -> str:
    """Two runs or more side by side: the criteria and metrics with their differences from the
    first, the trajectories overlaid, the legs' phases and coordination, the footfalls beside each other."""
    names = labels(evs)
    first = names[0]
    head = ["", *names]
    info = [["recording", *(html.escape(str(ev.path)) for ev in evs)],
            ["dataflow", *(html.escape(ev.info.get("dataflow", "phasmid")) for ev in evs)],
            ["verdict", *("-" if ev.passed is None else ("PASS" if ev.passed else "FAIL") for ev in evs)]]
    body = ["<h2>Runs</h2>", _table(info, head)]
    criteria = list(dict.fromkeys(c["metric"] for ev in evs for c in ev.criteria))
    if criteria:
        by_run = [{c["metric"]: c for c in ev.criteria} for ev in evs]
        rows = []
        for k in criteria:
            cells = []
            for run in by_run:
                c = run.get(k)
                cells.append("-" if c is None else f"{_fmt(c['value'])} ({'pass' if c['pass'] else 'FAIL'})")
            bound = next(run[k]["bound"] for run in by_run if k in run)
            rows.append([k, bound, *cells])
        body += ["<h2>Criteria</h2>", _table(rows, ["metric", "bound", *names])]
    keys = sorted(set().union(*(ev.metrics for ev in evs)))
    rows = []
    for k in keys:
        values = [ev.metrics.get(k) for ev in evs]
        diffs = [v - values[0] if isinstance(v, int | float) and isinstance(values[0], int | float) else ""
                 for v in values[1:]]
        rows.append([k, *("-" if v is None else v for v in values), *diffs])
    body += ["<h2>Metrics</h2>", _table(rows, ["metric", *names, *(f"{n} − {first}" for n in names[1:])])]
    body += [_figure(F.trajectory(list(zip(names, (ev.data for ev in evs), strict=True))), "The trajectories, overlaid."),
             _figure(F.phases(list(zip(names, (ev.metrics for ev in evs), strict=True))),
                     "Phase of each leg relative to leg 0, per run."),
             _figure(F.coordination_compare(list(zip(names, (ev.metrics for ev in evs), strict=True))),
                     "Coordination side by side: legs in stance, duty factor, tripod and tetrapod.")]
    if all(len(ev.data.series.phase_t) for ev in evs):
        body.append('<div style="display:flex;flex-wrap:wrap;gap:1em">' + "".join(
            _figure(F.footfall(ev.data), f"Footfall: {html.escape(n)}") for n, ev in zip(names, evs, strict=True))
            + "</div>")
    for ev in evs:
        for n in ev.notes:
            body.insert(0, f'<p class="note">{html.escape(ev.path.name)}: {html.escape(n)}</p>')
    return _page(f"phasmid comparison: {' vs '.join(names)}", "".join(body))


def run_letter(k: int) -> str:
    """The letter of the ``k``-th run of a comparison: A, B, … Z, then R27, R28, …"""
    return chr(ord("A") + k) if k < 26 else f"R{k + 1}"


def report_folder(out: Path, k: int, n: int) -> Path:
    """Where the ``k``-th of ``n`` evaluated runs has its report: out/, or out/A, out/B, …"""
    return out if n == 1 else out / run_letter(k)


def write(evs: list[Evaluation], out: Path) -> list[Path]:
    """metrics.json and report.html per run (in out/, or out/A, out/B, …), compare.html for two or more."""
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for k, ev in enumerate(evs):
        d = report_folder(out, k, len(evs))
        d.mkdir(parents=True, exist_ok=True)
        (d / "metrics.json").write_text(json.dumps({"recording": str(ev.path), "pass": ev.passed, "criteria": ev.criteria,
                                                    "metrics": ev.metrics, "health": ev.health, "notes": ev.notes},
                                                   indent=2, default=str) + "\n")
        (d / "report.html").write_text(report_html(ev))
        written += [d / "metrics.json", d / "report.html"]
    if len(evs) >= 2:
        (out / "compare.html").write_text(compare_html(evs))
        written.append(out / "compare.html")
    return written
