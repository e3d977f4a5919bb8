"""The tutorials cannot rot: every file block of docs/tutorials/ is written and every command block
run, in a folder of its own outside the repository, as a reader would (docs/README.md)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.e2e

ROOT = Path(__file__).resolve().parent.parent
PAGES = sorted(p for p in (ROOT / "docs" / "tutorials").glob("*.md") if p.name != "README.md")
# ```python file=mine/x.py  (a file to write)   ```bash run  (commands to run)
BLOCK = re.compile(r"^```(\w+)([^\n]*)\n(.*?)^```", re.S | re.M)


def blocks(page: Path) -> list[tuple[str, dict[str, str], str]]:
    """(language, attributes, text) of each fenced block of a page."""
    out = []
    for lang, info, body in BLOCK.findall(page.read_text()):
        attrs = dict(a.split("=", 1) if "=" in a else (a, "") for a in info.split())
        out.append((lang, attrs, body))
    return out


def test_every_tutorial_has_code_the_suite_runs():
    assert {p.stem for p in PAGES} == {"first-experiment", "first-layer", "replacing-a-layer", "comparing-runs"}
    for page in PAGES:
        kinds = [("file" in a, "run" in a) for _l, a, _b in blocks(page)]
        assert any(f for f, _r in kinds) or page.stem == "comparing-runs", page.name
        assert any(r for _f, r in kinds), page.name


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.stem)
def test_a_tutorial_runs_as_written(page, tmp_path):
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"}
    for lang, attrs, body in blocks(page):
        if "file" in attrs:
            path = tmp_path / attrs["file"]
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(body)
        elif lang == "bash" and "run" in attrs:
            r = subprocess.run(["bash", "-euo", "pipefail", "-c", body], cwd=tmp_path, env=env, capture_output=True,
                               text=True, timeout=900)
            assert r.returncode == 0, f"{page.name}: {body}\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
