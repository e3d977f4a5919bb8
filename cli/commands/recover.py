"""``phasmid recover``: a recording whose recorder was killed, repaired into one finished file."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from phasmid.shared.recording.segments import base_path
from phasmid.shared.settings.config import Config

from ..options import command, recording_files


def register(sub: Any) -> None:
    """The ``recover`` command and its options."""
    rc = command(sub, "recover", cmd_recover, "repair a recording whose recorder was killed (a file, a run folder or "
                 "its segments: one finished file)")
    rc.add_argument("files", nargs="+", metavar="RECORDING")
    rc.add_argument("-o", "--output")


def cmd_recover(cfg: Config, a: argparse.Namespace) -> int:
    """Every argument is part of one recording: files, a run folder, a base with segments."""
    from phasmid.shared.recording.recover import RecoverError, recover

    srcs = recording_files(a.files, "recover")
    if srcs is None:
        return 1
    if a.output:
        dst = Path(a.output)
    elif len(a.files) == 1 and Path(a.files[0]).is_file():
        dst = srcs[0].with_suffix(".recovered.mcap")
    else:  # several segments into one file beside them: runs/x/run.recovered.mcap
        dst = base_path(srcs[0]).with_suffix(".recovered.mcap")
    try:
        res = recover(srcs, dst)
    except (OSError, RecoverError) as e:
        print(f"phasmid recover: {e}", file=sys.stderr)
        return 1
    print(f"recovered {res.messages} messages from {len(srcs)} file(s) in {res.channels} channels ({res.metadata} metadata, "
          f"{res.attachments} attachments) into {dst}" + (f"; the tail was cut: {res.stopped_by}" if res.stopped_by else ""))
    return 0
