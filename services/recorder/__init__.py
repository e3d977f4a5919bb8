"""recorder: every topic under phasmid/<robot>/ into MCAP, in a loop of its own (loop.py,
docs/recording-and-evaluation.md).

``--out runs/x/run.mcap`` names the recording; the process writes its next free segment (that
file first, then ``runs/x/run.001.mcap``, …), and never truncates a file: a recorder restarted
after a crash leaves its predecessor's segment as it was.
"""

from __future__ import annotations

import argparse
import os
import sys
from typing import Any

from .params import RecorderParams as Params


def add_options(p: argparse.ArgumentParser) -> None:
    """The recorder's own options."""
    p.add_argument("--out", help="recording to write: X.mcap (X.001.mcap, … after a restart), a folder DIR/run.mcap "
                                "(default: recorder.out or runs/<time>/run.mcap)")
    p.add_argument("--command-line", default=os.environ.get("PHASMID_COMMAND_LINE", " ".join(sys.argv)),
                   help="the command line to store as metadata")


def own_loop(svc: Any, args: argparse.Namespace) -> int:
    """Record until stopped into the segments of ``--out``."""
    from phasmid.shared.recording.segments import base_path
    from phasmid.shared.settings.config import node_params

    from .loop import default_out_path, run

    out = args.out or node_params(svc.config, "recorder", Params).out or default_out_path()
    return run(svc, base_path(out), args.command_line)
