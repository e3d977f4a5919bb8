"""Writing a generated page, or with ``--check`` only comparing it: what scripts/gen_topics_doc.py
and scripts/figures.py share."""

from __future__ import annotations

import sys
from pathlib import Path


def update(path: Path, text: str, check: bool, how: str) -> bool:
    """Write ``text`` to ``path`` unless it holds it already; with ``check``, write nothing and say
    on stderr that it is out of date (``how``: the command that brings it up to date). Returns
    whether it was out of date."""
    current = path.read_text() if path.exists() else ""
    if current == text:
        return False
    if check:
        print(f"{path} is out of date: run {how}", file=sys.stderr)
    else:
        path.write_text(text)
        print(f"wrote {path}")
    return True
