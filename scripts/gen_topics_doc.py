#!/usr/bin/env python3
"""Write docs/topics.md and the nodes table of docs/architecture.md from the code: shared/schema/topics.py's
TOPICS, shared/schema/messages.py's Structs and phasmid's dataflow, services/dataflow.toml.

Run it after changing a topic, a message or a node (``.venv/bin/python scripts/gen_topics_doc.py``);
``--check`` only compares and exits 1 when a committed file is out of date. tests/test_docs.py
does the same check, so a stale table fails the test suite.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from phasmid.cli.commands.topics import render_markdown, with_nodes_table

DOC = Path(__file__).resolve().parent.parent / "docs" / "topics.md"
ARCHITECTURE = DOC.parent / "architecture.md"


def main(argv: list[str] | None = None) -> int:
    """Write (or with ``--check`` compare) the generated docs; the exit status says whether they were current."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--check", action="store_true", help="do not write; exit 1 if a generated doc is out of date")
    a = p.parse_args(argv)
    stale = 0
    for path, text in ((DOC, render_markdown()), (ARCHITECTURE, with_nodes_table(ARCHITECTURE.read_text()))):
        current = path.read_text() if path.exists() else ""
        if current == text:
            continue
        if a.check:
            print(f"{path} is out of date: run scripts/gen_topics_doc.py", file=sys.stderr)
            stale = 1
        else:
            path.write_text(text)
            print(f"wrote {path}")
    return stale


if __name__ == "__main__":
    sys.exit(main())
