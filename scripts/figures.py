#!/usr/bin/env python3
"""The figures in README.md and docs/ that runs produce, written from the results files the make
targets write; ``--check`` only compares and exits 1 when a committed page is out of date
(tests/test_docs.py does the same, so a stale figure fails the suite).

Two forms, both invisible once the Markdown is rendered:

* a block, ``<!-- figures:NAME -->`` … ``<!-- /figures:NAME -->``: a table or paragraph that
  ``BLOCKS[NAME]`` renders;
* an inline figure, ``<!-- fig:SOURCE:PATH -->`` value ``<!-- /fig -->``: one value of a results
  file (SOURCE in ``SOURCES``; PATH dotted, list items by index), formatted by ``value``.

The results files: benchmarks/results.json (``make bench``), results/fuzz.json (``make fuzz``),
results/terrain.json (``make terrain``), results/paper.json (``make paper``). Run it after any of them (the make targets do):
``.venv/bin/python scripts/figures.py``.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from generated_page import update

ROOT = Path(__file__).resolve().parent.parent
SOURCES = {
    "bench": (ROOT / "benchmarks" / "results.json", "make bench"),
    "fuzz": (ROOT / "results" / "fuzz.json", "make fuzz"),
    "terrain": (ROOT / "results" / "terrain.json", "make terrain"),
    "paper": (ROOT / "results" / "paper.json", "make paper"),
}
PAGES = ("README.md", "docs/*.md")

BLOCK = re.compile(r"(?P<open><!-- figures:(?P<name>[\w-]+) -->\n)(?P<body>.*?)(?P<close><!-- /figures:(?P=name) -->)", re.S)
INLINE = re.compile(r"(?P<open><!-- fig:(?P<source>\w+):(?P<path>[\w.\-]+) -->)(?P<body>.*?)(?P<close><!-- /fig -->)")


class FigureError(ValueError):
    """A figure names a results file, a path or a block that does not exist."""


def load(source: str) -> Any:
    """The results file of ``source`` (SOURCES), decoded."""
    if source not in SOURCES:
        raise FigureError(f"unknown results source {source!r} (known: {', '.join(SOURCES)})")
    path, target = SOURCES[source]
    if not path.exists():
        raise FigureError(f"{path.relative_to(ROOT)} is missing: `{target}` writes it")
    return json.loads(path.read_text())


def lookup(data: Any, path: str) -> Any:
    """The value at a dotted ``path`` (``runs.0.payloads``)."""
    node = data
    for part in path.split("."):
        if isinstance(node, list) and part.lstrip("-").isdigit():
            node = node[int(part)]
        elif isinstance(node, dict) and part in node:
            node = node[part]
        else:
            raise FigureError(f"no {path!r} in the results (at {part!r})")
    return node


def value(v: Any) -> str:
    """How a figure is written: integers with thousands separators, floats to 3 significant
    digits (whole numbers from 100 up), lists joined with commas."""
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return f"{v:,}"
    if isinstance(v, float):
        return f"{v:,.0f}" if abs(v) >= 100 else f"{v:.3g}"
    if isinstance(v, list):
        return ", ".join(value(x) for x in v)
    return str(v)


# --- blocks -------------------------------------------------------------------------------------

def fuzz_table(fuzz: dict[str, Any]) -> str:
    """The fuzzer's four runs: what was sent where, what the consumers did, and the verdicts."""
    lines = [f"`make fuzz` (seed {fuzz['seed']}): {value(fuzz['payloads'])} payloads in four runs, "
             f"{'all passed' if fuzz['passed'] else 'NOT all passed'}. Keys: those the deployment's processes read "
             "from the bus, each with every per-key kind; rejected and taken: what those processes did with "
             "what came on them meanwhile (taken counts the run's own messages too).",
             "",
             "| deployment | mode | payloads | keys | rejected | taken | crashes | wedges | sim/joints identical "
             "| walked | memory growth, most |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in fuzz["runs"]:
        identical = ("—" if r["identical_sim_joints"] is None
                     else f"{value(r['identical_sim_joints'])}, {value(r['ticks_compared'])} ticks")
        walked = "—" if r["walked_m"] is None else f"{value(r['walked_m'])} m"
        grow = max(r["memory_growth_mb"].values(), default=0.0)
        lines.append(f"| {r['deployment']} | {r['mode']} | {value(r['payloads'])} | {len(r['keys'])} | "
                     f"{value(r['rejected'])} | {value(r['taken'])} | {sum(r['crashes'].values())} | {r['wedges']} | "
                     f"{identical} | {walked} | {value(float(grow))} MB |")
    kinds: dict[str, int] = {}
    real: dict[str, int] = {}
    for r in fuzz["runs"]:
        for k, n in r["by_kind"].items():
            kinds[k] = kinds.get(k, 0) + n
        for k, n in r["from_real_by_kind"].items():
            real[k] = real.get(k, 0) + n
    lines += ["", "By kind (of them made from a real message of the run): "
              + ", ".join(f"{k} {value(n)}" + (f" ({value(real[k])})" if k in real else "") for k, n in sorted(kinds.items()))
              + "."]
    return "\n".join(lines) + "\n"


def terrain_table(terrain: dict[str, Any]) -> str:
    """``make terrain``'s cases with their checks, and how many were within their bounds."""
    cases = terrain["cases"]
    within = sum(1 for c in cases if c["passed"])
    lines = [f"`make terrain`: **{within} of {len(cases)} cases within their bounds** (roll and pitch ±"
             f"{value(terrain['bound_deg'])}°, on the ramp the pitch relative to its slope; terrain and two legs lost "
             f"at seeds {value(terrain.get('terrain_seeds', [terrain.get('terrain_seed')]))}, five legs at seeds "
             f"{value(terrain['five_legs_seeds'])}; no setting was tuned on these seeds).",
             "", "| group | case | pattern | seed | checks (✓ within, ✗ out) |", "|---|---|---|---|---|"]
    for c in cases:
        checks = ", ".join(f"{what} {'✓' if ok else '✗'}" for what, ok in c["checks"])
        lines.append(f"| {c['group']} | {c['case']} | {c['pattern']} | {c['seed']} | {checks} |")
    return "\n".join(lines) + "\n"


def paper_table(paper: dict[str, Any]) -> str:
    """``make paper``'s experiments: each with each pattern, by its own criteria."""
    by: dict[tuple[str, str], dict[str, Any]] = {}
    for c in paper["cases"]:
        by[(c["experiment"] + (f" --variant {c['variant']}" if c["variant"] else ""), c["pattern"])] = c
    patterns = list(dict.fromkeys(p for _e, p in by))
    lines = [f"`make paper` (seed {paper['seed']}): **{paper['passed']} of {len(paper['cases'])} runs pass their "
             "experiment's criteria**.", "",
             "| experiment | " + " | ".join(patterns) + " |", "|---|" + "---|" * len(patterns)]
    for experiment in dict.fromkeys(e for e, _p in by):
        cells = []
        for p in patterns:
            c = by.get((experiment, p))
            cells.append("—" if c is None else "pass" if c["passed"] else "FAIL: " + ", ".join(c["failed"]))
        lines.append(f"| `{experiment}` | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def coordination_table(paper: dict[str, Any]) -> str:
    """``make paper``'s forward runs at three speeds with both patterns: how the legs coordinate."""
    judged = {(c["pattern"], 1.0): c for c in paper["cases"] if c["experiment"] == "forward" and not c["variant"]}
    rows = {**judged, **{(r["pattern"], r["speed"]): r for r in paper["reported"].values()
                         if r["experiment"] == "forward" and r["speed"] is not None}}
    names = {"cpg": "CPG", "cruse": "Cruse"}
    lines = [f"`make paper` (forward, 30 s, seed {paper['seed']}; the forward criteria are for speed 1, so the slower "
             "runs are reported, not judged):", "",
             "| pattern, speed | distance | legs in stance (mean) | duty factor | tripod coordination | tetrapod coordination |",
             "|---|---|---|---|---|---|"]
    for (pattern, speed), r in sorted(rows.items(), key=lambda kv: (kv[0][0] != "cruse", kv[0][1])):
        mt = r["metrics"]
        cells = [f"{value(mt['distance'])} m" if "distance" in mt else "—",
                 *(value(mt[k]) if k in mt else "—" for k in ("legs_in_stance_mean", "duty_factor_mean",
                                                             "tripod_coordination", "tetrapod_coordination"))]
        lines.append(f"| {names.get(pattern, pattern)}, {value(float(speed))} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


BLOCKS: dict[str, tuple[str, Callable[[Any], str]]] = {
    "fuzz": ("fuzz", fuzz_table),
    "terrain": ("terrain", terrain_table),
    "paper": ("paper", paper_table),
    "coordination": ("paper", coordination_table),
}


# --- pages --------------------------------------------------------------------------------------

def render(text: str, where: str = "") -> str:
    """``text`` with every block and inline figure written from the results."""
    cache: dict[str, Any] = {}

    def data(source: str) -> Any:
        if source not in cache:
            cache[source] = load(source)
        return cache[source]

    def block(m: re.Match) -> str:
        name = m["name"]
        if name not in BLOCKS:
            raise FigureError(f"{where}: unknown figures block {name!r} (known: {', '.join(BLOCKS)})")
        source, fn = BLOCKS[name]
        return m["open"] + fn(data(source)) + m["close"]

    def inline(m: re.Match) -> str:
        try:
            return m["open"] + value(lookup(data(m["source"]), m["path"])) + m["close"]
        except FigureError as e:
            raise FigureError(f"{where}: {e}") from None

    return INLINE.sub(inline, BLOCK.sub(block, text))


def pages() -> list[Path]:
    """README.md and the pages of docs/."""
    return sorted({p for pattern in PAGES for p in ROOT.glob(pattern)})


def main(argv: list[str] | None = None) -> int:
    """Write (or with ``--check`` compare) every page's figures; exit 1 when one was stale."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--check", action="store_true", help="do not write; exit 1 if a page's figures are out of date")
    a = p.parse_args(argv)
    stale = False
    for page in pages():
        try:
            new = render(page.read_text(), str(page.relative_to(ROOT)))
        except FigureError as e:
            print(e, file=sys.stderr)
            return 2
        stale |= update(page, new, a.check, ".venv/bin/python scripts/figures.py")
    return int(stale)


if __name__ == "__main__":
    sys.exit(main())
