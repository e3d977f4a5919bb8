"""``phasmid eval`` (and the end of ``phasmid demo``): reports from recordings, errors in one line."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from phasmid.shared.recording.segments import base_path, group

from ..options import command, film_config

if TYPE_CHECKING:
    from phasmid.evaluation.report import Evaluation
    from phasmid.shared.settings.config import Config


def _describe(recording: str | Path | list[Path]) -> str | None:
    """``NAME (N messages, M segments)`` from the files' summaries (cheap); None when it does not
    open (the evaluation then says why, in one line)."""
    from phasmid.evaluation.reader import Recording, RecordingError

    try:
        with Recording(recording) as rec:
            n = sum(seg.messages for seg in rec.segments())
            return f"{rec.path} ({n:,} messages in {len(rec.segments())} segment(s))"
    except (RecordingError, OSError, ValueError):
        return None


PROGRESS_EVERY = 5.0  # s between progress lines when not on a terminal
PROGRESS_EVERY_TTY = 0.3  # s between updates of the progress line on a terminal


def _read_text(done: int, total: int, seconds: float) -> str:
    return f"  read {100 * done / max(total, 1):.0f} % ({done / 1e6:.0f} of {total / 1e6:.0f} MB) in {seconds:.0f} s"


class ReadProgress:
    """``progress(done, total)``: a line rewritten in place on a terminal, a plain line every
    ``PROGRESS_EVERY`` s otherwise. ``text(done, total, seconds)`` says it (default: bytes of a
    recording read); ``quiet_when_quick``: a job done before its first line shows none (the
    caller's closing line says it all)."""

    def __init__(self, text: Callable[[int, int, float], str] = _read_text, quiet_when_quick: bool = True) -> None:
        self.tty = sys.stderr.isatty()
        self.t0 = self.last = time.monotonic()
        self.shown = False
        self.text, self.quiet_when_quick = text, quiet_when_quick

    def __call__(self, done: int, total: int) -> None:
        now = time.monotonic()
        final = done >= total
        if not final and now - self.last < (PROGRESS_EVERY_TTY if self.tty else PROGRESS_EVERY):
            return
        if final and not self.shown and self.quiet_when_quick:
            return  # a quick file: the closing line says it all
        self.last, self.shown = now, True
        text = self.text(done, total, now - self.t0)
        if self.tty:
            print("\r" + text, end="\n" if final else "", file=sys.stderr, flush=True)
        else:
            print(text, file=sys.stderr, flush=True)


VIDEO_NAME = "walk.mp4"  # the film of ``--video``, beside the report that shows it


def _film(cfg: Config, recording: str | Path | list[Path], folder: Path, ev: Evaluation) -> None:
    """Render ``recording`` into ``folder``/walk.mp4 for the report ``ev`` (``cfg.render``: how);
    a render that fails (no render device, say) becomes a note of the report, which is written anyway."""
    from phasmid.evaluation.report import Video

    from .render import RenderError, frame_progress, render

    out = folder / VIDEO_NAME
    try:
        done = render(cfg, recording, out, progress=frame_progress(out))
    except RenderError as e:
        ev.notes.append(f"no video: {e}")
        return
    print(f"  filmed {done.frames} frames in {done.wall_s:.1f} s", file=sys.stderr, flush=True)
    ev.video = Video(VIDEO_NAME, done.still_png)


def evaluate_recordings(recordings: list[str | Path | list[Path]], out: Path, leg: int = 0, film: Config | None = None) -> int:
    """Write metrics.json and report.html for one recording (or a comparison of two) into
    ``out``; print what was written, notes and verdicts. 0 when written, 1 when not. A
    recording is a file, a run folder, or a list of its segment files. ``film``: each run is
    also filmed (with its ``render`` settings) into walk.mp4 beside its report, which shows it."""
    from phasmid.evaluation.report import EvalError, evaluate, report_folder, write

    try:
        evs = []
        for p in recordings:
            t0 = time.monotonic()
            what = _describe(p)
            if what:
                print(f"evaluating {what} ...", file=sys.stderr, flush=True)
            evs.append(evaluate(p, leg=leg, workdir=out, progress=ReadProgress()))
            if what:
                print(f"  read and measured in {time.monotonic() - t0:.1f} s", file=sys.stderr, flush=True)
        if film is not None:
            for k, (p, ev) in enumerate(zip(recordings, evs, strict=True)):
                _film(film, p, report_folder(out, k, len(evs)), ev)
        written = write(evs, out)
    except EvalError as e:
        print(f"phasmid eval: {e}", file=sys.stderr)
        return 1
    except Exception as e:  # a recording damaged in a way nobody foresaw: say so in one line
        names = ", ".join(" ".join(map(str, r)) if isinstance(r, list) else str(r) for r in recordings)
        print(f"phasmid eval: cannot evaluate {names}: {type(e).__name__}: {e}", file=sys.stderr)
        return 1
    for path in written:
        print(path)
    for k, ev in enumerate(evs):
        if ev.video is not None:
            print(report_folder(out, k, len(evs)) / ev.video.name)
    for ev in evs:
        for n in ev.notes:
            print(f"note: {n}", file=sys.stderr)
        if ev.passed is not None:
            print(f"{ev.path.name}: {'PASS' if ev.passed else 'FAIL'}")
    return 0


def register(sub: Any) -> None:
    """The ``eval`` command and its options."""
    ev = command(sub, "eval", cmd_eval, "metrics.json and report.html from a recording; two or more: side by side in "
                 "compare.html (criteria and metrics with their differences, trajectories, gaits)", config=False)
    ev.add_argument("recordings", nargs="+", metavar="RECORDING",
                    help="a file (its restart segments X.001.mcap, … follow), a run folder or segment files; several "
                    "recordings: a comparison")
    ev.add_argument("--out", help="folder for the report (default: <folder>/eval; for X.mcap, X/eval when phasmid run "
                    "left its folder X beside it, else X_eval)")
    ev.add_argument("--leg", type=int, default=0, choices=range(6), help="the leg of the joint and spike plots")
    ev.add_argument("--video", action="store_true", help="also film the walk (phasmid render) into walk.mp4 beside "
                    "the report, which shows it")
    ev.add_argument("--set", dest="film_settings", action="append", default=[], metavar="render.KEY=VALUE",
                    help="with --video: a setting of the film, e.g. render.camera=side (repeatable)")


def cmd_eval(_cfg: None, a: argparse.Namespace) -> int:
    """The report of one recording, or the comparison of several, where the run keeps its results."""
    recordings = group(a.recordings)  # segment files of one base are one recording
    first = recordings[0][0]
    base = base_path(first) if len(recordings[0]) > 1 else first
    if a.out:
        out = Path(a.out)
    elif first.is_dir():
        out = first / "eval"
    elif (base.parent / base.stem / "metrics.json").is_file():  # phasmid run --out X.mcap: its folder X beside it
        out = base.parent / base.stem / "eval"
    else:
        out = base.parent / (base.stem + "_eval")
    film = film_config(a, "eval") if a.video else None
    if a.video and film is None:
        return 2
    return evaluate_recordings([r if len(r) > 1 else r[0] for r in recordings], out, leg=a.leg, film=film)
