"""Recording segments: a recorder never overwrites a file; each (re)start writes the next one.

A recording is the file it was named: ``--out runs/x/walk.mcap`` writes ``runs/x/walk.mcap``. A
recorder that ``phasmid up`` restarts after a crash, or that resumes after a disk fault, opens
the next segment, ``walk.001.mcap``, ``walk.002.mcap``, …, so what its predecessor wrote stays on
disk. Readers take a folder holding one recording, the name given (its segments follow), or
segment files of one recording as one recording. A segment named ``walk.000.mcap`` (how the
first one was named before) is read as the first as well.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from pathlib import Path
from typing import IO

SEGMENT_RE = re.compile(r"^(?P<stem>.+)\.(?P<index>\d{3,})\.mcap$")
DEFAULT_NAME = "run.mcap"  # the base inside a folder given as --out
RECOVERED_SUFFIX = ".recovered.mcap"  # what `phasmid recover` writes beside a recording: not one of its segments


class SegmentError(ValueError):
    """The path does not name one recording (the message says why)."""


def split(path: Path) -> tuple[Path, int] | None:
    """(base, index) of a segment file name such as ``run.003.mcap``; None for other names."""
    m = SEGMENT_RE.match(path.name)
    return (path.with_name(m["stem"] + ".mcap"), int(m["index"])) if m else None


def base_path(out: str | Path) -> Path:
    """The base of the segments that ``--out`` names: ``x.mcap`` itself, the base of a segment
    name (``x.002.mcap`` -> ``x.mcap``), or ``run.mcap`` inside a folder."""
    out = Path(out)
    if out.suffix != ".mcap":
        return out / DEFAULT_NAME
    parts = split(out)
    return parts[0] if parts else out


def segment_path(base: Path, index: int) -> Path:
    """The file of segment ``index`` of ``base``: the base itself first, then ``x.001.mcap``, …."""
    return base if index == 0 else base.with_name(f"{base.stem}.{index:03d}.mcap")


def segment_pattern(base: Path) -> str:
    """How to show where the segments of ``base`` go."""
    return f"{base} (after a restart {base.stem}.001.mcap, …)"


def segments_of(base: Path) -> list[Path]:
    """The existing segment files of ``base``, in segment order."""
    if not base.parent.is_dir():
        return []
    found = [(parts[1], p) for p in base.parent.glob(f"{base.stem}.*.mcap")
             if (parts := split(p)) is not None and parts[0] == base]
    if base.is_file():
        found.append((0, base))
    return [p for _i, p in sorted(found, key=lambda ip: (ip[0], ip[1] != base))]


def open_next_segment(base: Path) -> tuple[Path, IO[bytes]]:
    """Create and open the segment after the last existing one of ``base``. Exclusive
    creation: a file that exists is never truncated, even if another recorder raced us to it."""
    base.parent.mkdir(parents=True, exist_ok=True)
    existing = segments_of(base)
    last = split(existing[-1]) if existing else None
    index = last[1] + 1 if last else 0  # after the last, not into a gap: segments stay in time order
    while True:
        path = segment_path(base, index)
        try:
            return path, open(path, "xb")  # the caller closes it
        except FileExistsError:
            index += 1


def resolve(path: str | Path) -> list[Path]:
    """The files of the recording that ``path`` names: a folder with one recording, a recording
    with the segments a restart added, one segment file, or a base whose segments exist;
    otherwise ``[path]`` as it is (so opening it fails with the usual message)."""
    path = Path(path)
    if path.is_dir():
        bases = sorted({parts[0] if (parts := split(p)) is not None else p for p in path.glob("*.mcap")
                        if not p.name.endswith(RECOVERED_SUFFIX)})
        if not bases:
            raise SegmentError(f"{path}: no recording (*.mcap) in this folder")
        if len(bases) > 1:
            raise SegmentError(f"{path}: holds several recordings ({', '.join(b.name for b in bases)}); name one")
        return segments_of(bases[0])
    if path.exists():  # the name given: its later segments follow; a segment's own name is that file alone
        return segments_of(path) if split(path) is None else [path]
    return segments_of(path) or [path]


def group(paths: Iterable[str | Path]) -> list[list[Path]]:
    """Command-line arguments as recordings: segment files of the same base (``run.mcap
    run.001.mcap``, as a shell glob gives them) are one recording; any other argument is one."""
    groups: dict[Path, list[Path]] = {}
    for p in map(Path, paths):
        parts = split(p)
        key = parts[0] if parts and p.is_file() else p
        groups.setdefault(key, []).append(p)  # the base itself (segment 0) has its own name as key
    return [sorted(ps, key=lambda q: (split(q) or (q, 0))[1]) for ps in groups.values()]


def display_name(files: list[Path]) -> Path:
    """How to name a recording of these files: the file itself, or the base of its segments."""
    if len(files) == 1:
        return files[0]
    parts = split(files[0])
    return parts[0] if parts else files[0]
