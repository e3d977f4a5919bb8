#!/usr/bin/env python3
"""Write docs/topics.md from the code: shared/schema/keys.py's TOPICS and shared/schema/messages.py's Structs.

Run it after changing a topic or a message (``.venv/bin/python scripts/gen_topics_doc.py``);
``--check`` only compares and exits 1 when the committed file is out of date. tests/test_docs.py
does the same check, so a stale table fails the test suite.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from phasmid.cli.topics import render_markdown

DOC = Path(__file__).resolve().parent.parent / "docs" / "topics.md"


def main(argv: list[str] | None = None) -> int:
    """Write (or with ``--check`` compare) docs/topics.md; the exit status says whether it was current."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--check", action="store_true", help="do not write; exit 1 if docs/topics.md is out of date")
    a = p.parse_args(argv)
    text = render_markdown()
    current = DOC.read_text() if DOC.exists() else ""
    if a.check:
        if current != text:
            print(f"{DOC} is out of date: run scripts/gen_topics_doc.py", file=sys.stderr)
            return 1
        return 0
    if current != text:
        DOC.parent.mkdir(exist_ok=True)
        DOC.write_text(text)
        print(f"wrote {DOC}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
