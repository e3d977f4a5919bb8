"""The project's documentation stands alone: the topic table is generated from the code, and
nothing refers to documents outside the repository."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

from phasmid.cli.commands.topics import render_markdown, with_nodes_table

ROOT = Path(__file__).resolve().parent.parent

# Files another change is rewriting right now; they still cite the old outside notes (the list of
# what to replace is in that change's hand-over). Remove an entry once its file is clean: the goal
# is an empty tuple.
NOT_YET_CLEANED: tuple[str, ...] = ()

# References to documents that are not part of the project: the two working notes by name (the
# all-caps words alone, so "the <NAME>'s variant" counts as well as "<NAME> §2"), the design
# file, the notes' sections and the folder beside the repository. Spelled in pieces so that this
# file does not match itself.
_SPEC, _DESIGN = "SP" + "EC", "DES" + "IGN"
OUTSIDE_REFERENCE = re.compile("|".join([
    rf"\b{_SPEC}\b", rf"\b{_DESIGN}\b", rf"{_DESIGN}\.md", "notes" + " §", r"\.\./" + "shared",
]))


def test_topics_doc_is_generated_from_the_code():
    committed = (ROOT / "docs" / "topics.md").read_text()
    assert committed == render_markdown(), "docs/topics.md is stale: run .venv/bin/python scripts/gen_topics_doc.py"


def test_the_architecture_docs_node_table_is_the_dataflow_s():
    doc = (ROOT / "docs" / "architecture.md").read_text()
    assert doc == with_nodes_table(doc), "docs/architecture.md's nodes table is stale: run scripts/gen_topics_doc.py"


def _figures():
    import sys

    sys.path.insert(0, str(ROOT / "scripts"))
    import figures  # scripts/figures.py

    return figures


def test_every_generated_figure_in_readme_and_docs_is_its_results_files():
    figures = _figures()
    stale = [str(p.relative_to(ROOT)) for p in figures.pages() if figures.render(p.read_text(), p.name) != p.read_text()]
    assert not stale, f"figures out of date in {stale}: run .venv/bin/python scripts/figures.py"


def test_a_figure_edited_by_hand_or_naming_a_missing_result_fails_the_check():
    figures = _figures()
    readme = (ROOT / "README.md").read_text()
    for pattern in (figures.INLINE, figures.BLOCK):
        m = pattern.search(readme)
        assert m, "the README has generated figures of both forms"
        edited = readme[:m.end("open")] + "12345" + readme[m.start("close"):]
        assert figures.render(edited) == figures.render(readme) != edited  # written again from its file
    with pytest.raises(figures.FigureError, match=r"no 'nothing\.here'"):
        figures.render("<!-- fig:bench:nothing.here -->1<!-- /fig -->")
    with pytest.raises(figures.FigureError, match="unknown figures block"):
        figures.render("<!-- figures:nothing -->\n<!-- /figures:nothing -->")


def test_a_node_added_to_the_dataflow_without_its_docs_row_fails_the_drift_check(user_dataflow):
    doc = (ROOT / "docs" / "architecture.md").read_text()
    user_dataflow('extends = "phasmid"\n[nodes.idle]\nmodule = "idle"\noutputs = []\n',
                  idle="def build(ctx):\n    return None\n")
    assert doc != with_nodes_table(doc)


def _tracked_files() -> list[str]:
    try:
        out = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    return [f for f in out.split("\0") if f]


def test_no_file_refers_to_documents_outside_the_project():
    offenders = []
    for name in _tracked_files():
        if name.startswith("docs/") or name.startswith(NOT_YET_CLEANED):
            continue
        path = ROOT / name
        if not path.is_file():
            continue  # deleted in the work tree, not yet in the index
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue  # binary
        offenders += [f"{name}:{n}: {line.strip()}" for n, line in enumerate(text.splitlines(), 1)
                      if OUTSIDE_REFERENCE.search(line)]
    assert not offenders, "point these at docs/ instead:\n" + "\n".join(offenders)


def test_every_docs_link_to_a_project_file_exists():
    missing = []
    for doc in sorted((ROOT / "docs").glob("*.md")):
        for target in re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", doc.read_text()):
            if "://" in target:
                continue
            if not (doc.parent / target).exists():
                missing.append(f"{doc.name}: {target}")
    assert not missing, "broken links:\n" + "\n".join(missing)


def test_the_readme_stays_a_front_door_of_at_most_250_lines():
    lines = (ROOT / "README.md").read_text().count("\n")
    assert lines <= 250, f"README.md has {lines} lines: move details to docs/"
