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

from generated_page import update

from phasmid.cli.commands.topics import render_markdown, with_nodes_table

DOC = Path(__file__).resolve().parent.parent / "docs" / "topics.md"
ARCHITECTURE = DOC.parent / "architecture.md"


def main(argv: list[str] | None = None) -> int:
    """Write (or with ``--check`` compare) the generated docs; the exit status says whether they were current."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--check", action="store_true", help="do not write; exit 1 if a generated doc is out of date")
    a = p.parse_args(argv)
    pages = ((DOC, render_markdown()), (ARCHITECTURE, with_nodes_table(ARCHITECTURE.read_text())))
    stale = [update(path, text, a.check, "scripts/gen_topics_doc.py") for path, text in pages]
    return int(any(stale))


if __name__ == "__main__":
    sys.exit(main())
