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
    criteria: list[dict[str, Any]] = []
    passed = None
    if data.criteria:
        bounds = {k: Bound(**v) for k, v in data.criteria.items()}
        passed, criteria = judge(metrics, bounds)
    metrics["real_time_factor"] = hl.get("real_time_factor", 0.0)
    return Evaluation(path, metrics, criteria, passed, hl, data, notes, info)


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


def compare_html(a: Evaluation, b: Evaluation) -> str:
    """Two runs side by side: metrics with differences, overlaid trajectories, phases."""
    na, nb = a.data.experiment or a.path.stem, b.data.experiment or b.path.stem
    if na == nb:
        na, nb = f"A: {a.path.name}", f"B: {b.path.name}"
    keys = sorted(set(a.metrics) | set(b.metrics))
    rows = []
    for k in keys:
        va, vb = a.metrics.get(k), b.metrics.get(k)
        diff = vb - va if isinstance(va, int | float) and isinstance(vb, int | float) else ""
        rows.append([k, va if va is not None else "-", vb if vb is not None else "-", diff])
    body = [_table(rows, ["metric", na, nb, "B - A"]),
            _figure(F.trajectory([(na, a.data), (nb, b.data)]), "Both trajectories, overlaid."),
            _figure(F.phases([(na, a.metrics), (nb, b.metrics)]), "Phase of each leg relative to leg 0, per run."),
            _figure(F.coordination_compare([(na, a.metrics), (nb, b.metrics)]),
                    "Coordination of both runs side by side: legs in stance, duty factor, tripod and tetrapod.")]
    if len(a.data.series.phase_t) and len(b.data.series.phase_t):
        body.append('<div style="display:flex;gap:1em">' + "".join(
            _figure(F.footfall(ev.data), f"Footfall: {html.escape(n)}") for n, ev in ((na, a), (nb, b))) + "</div>")
    for ev in (a, b):
        for n in ev.notes:
            body.insert(0, f'<p class="note">{html.escape(ev.path.name)}: {html.escape(n)}</p>')
    return _page(f"phasmid comparison: {na} vs {nb}", "".join(body))


def report_folder(out: Path, k: int, n: int) -> Path:
    """Where the ``k``-th of ``n`` evaluated runs has its report: out/, or out/A and out/B."""
    return out if n == 1 else out / "AB"[k]


def write(evs: list[Evaluation], out: Path) -> list[Path]:
    """metrics.json and report.html per run (in out/, or out/A and out/B), compare.html for two."""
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
    if len(evs) == 2:
        (out / "compare.html").write_text(compare_html(*evs))
        written.append(out / "compare.html")
    return written
