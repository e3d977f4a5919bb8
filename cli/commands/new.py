"""``phasmid new node NAME`` and ``phasmid new experiment NAME``: a working start in a folder of your
own, outside phasmid's package (docs/dataflow.md, docs/tutorials/).

A node's folder holds its module (its message, topics, parameters and ``build``), a dataflow file
that adds it to phasmid's, a test of its own and a README; ``phasmid run forward --dataflow
DIR/dataflow.toml`` runs it with no edit. An experiment is one commented file.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path
from typing import Any

from phasmid.shared.schema.dataflow import NAME_PATTERN

from ..options import command

NODE_MODULE = '''"""{title}: how many feet are on the ground, and how long this node has run (from phasmid new node).

Reads ``sim/contacts`` of this tick (lag 0) and publishes ``{topic}`` every tick. Replace the
body of ``step`` with your own network: build it once in ``__init__`` (with ``ctx.seed`` for its
random sources and ``ctx.dt``, the tick's length), step it once per tick.
"""

import msgspec

from phasmid.api import Stamped


class {message}(Stamped, kw_only=True):
    """``{topic}``: the feet on the ground and the ticks so far."""

    feet_down: int
    ticks: int
    score: float


TOPICS = {{"{topic}": {message}}}  # the types of the topics this node brings


class Params(msgspec.Struct, forbid_unknown_fields=True):
    """Its parameters: ``--set {name}.gain=2`` (or a [{name}] table in a --config file)."""

    gain: float = 1.0


class {cls}:
    """One step per tick."""

    def __init__(self, ctx):
        self.gain = ctx.params.gain
        self.ticks = 0

    def step(self, tick, stamp, inputs):
        contacts = inputs["sim/contacts"]  # the message of this tick, keyed by its topic
        down = sum(contacts.contact)
        self.ticks += 1
        return [("{topic}", {message}(tick=tick, stamp=stamp, feet_down=down, ticks=self.ticks,
                                     score=self.gain * down / 6))]


def build(ctx):
    """The node for this run; ``ctx.params`` holds its Params."""
    return {cls}(ctx)
'''

NODE_DATAFLOW = '''# phasmid's dataflow with {name} added (docs/dataflow.md). Run it:
#   phasmid run forward --dataflow {folder}/dataflow.toml
extends = "phasmid"

[nodes.{name}]
module = "{module}"                       # {module}.py, beside this file
description = "how many feet are on the ground"
inputs = {{ "sim/contacts" = 0 }}           # topic = lag in ticks (0: this tick's; "as-it-comes": never waited for)
outputs = ["{topic}"]
'''

NODE_TEST = '''"""{title}'s own test: its step, without any process (pytest {folder})."""

from phasmid.api import FootContacts, make_context

import {module}


def test_it_counts_the_feet_on_the_ground():
    node = {module}.build(make_context({module}.Params(gain=2.0)))
    contacts = FootContacts(tick=0, stamp=0.0, contact=[True, False, True, True, False, True],
                            force=[100.0] * 6, body_contact=False)
    [(topic, out)] = node.step(0, 0.0, {{"sim/contacts": contacts}})
    assert topic == "{topic}" and out.feet_down == 4 and out.score == 2.0 * 4 / 6
'''

NODE_PYTEST = """[pytest]
# nengo, which phasmid installs, brings a pytest plugin that fails with current pytest
addopts = -p no:nengo
"""

NODE_README = '''# {name}

A phasmid node of your own (made by `phasmid new node {name}`).

* `{module}.py`: the node: its message `{message}`, `TOPICS`, `Params` and `build(ctx)`.
* `dataflow.toml`: phasmid's dataflow with this node added.
* `test_{module}.py`: its step, tested without any process (`pytest {folder}`).
* `pytest.ini`: keeps nengo's pytest plugin (installed with phasmid) out of your tests.

Run it in the paper's first experiment and look at what it published:

```bash
phasmid run forward --dataflow {folder}/dataflow.toml --out walk.mcap
phasmid eval walk.mcap
```
'''

EXPERIMENT = '''# An experiment of your own (made by `phasmid new experiment {name}`): run it with
#   phasmid run {path}
# Every field: docs/experiments.md. Times are simulated seconds.
name = "{name}"
description = "Walk forward for 20 s, then turn left for 10 s."
duration = 30.0                           # s
pattern = "cpg"                           # cpg, cpg-local or cruse (phasmid run --pattern overrides it)
world = "flat"                            # a world of phasmid's (experiments/worlds/) or a .toml beside this file

# Objects of the world: boxes, cylinders, spheres (size: x, y, z extents; position of the centre).
[[objects]]
name = "marker"
shape = "cylinder"
size = [0.2, 0.2, 0.5]
position = [3.0, 1.0, 0.25]
color = [0.1, 0.3, 0.9, 1.0]

# The schedule: what the experiment commands, and when (at: since the start; after: since the
# previous step; also turned, beyond_x, within: docs/experiments.md).
[[schedule]]
at = 0.5
command = {{ direction = "forward" }}

[[schedule]]
after = 20.0
command = {{ direction = "left", turn = 0.5 }}  # an arc: the inner legs' steps narrowed

# The verdict: each metric of `phasmid eval` within its bounds (phasmid run exits 0 only then).
[criteria]
distance = {{ min = 1.5 }}                  # m from the start
heading_change = {{ min = 20.0 }}           # deg, the turn at the end
roll_abs_max = {{ max = 10.0 }}             # deg
pitch_abs_max = {{ max = 10.0 }}
body_contact_ticks = {{ max = 0 }}
'''


class NewError(ValueError):
    """What cannot be made (the message says why)."""


def _words(name: str) -> tuple[str, str]:
    """A node name's module name (``body_load``) and class-name stem (``BodyLoad``)."""
    module = name.replace("-", "_")
    return module, "".join(w.capitalize() for w in re.split(r"[-_]", name))


def new_node(name: str, folder: Path) -> list[Path]:
    """Write a working node folder; the files written. NewError for a bad name or a folder in use."""
    if not re.match(NAME_PATTERN, name):
        raise NewError(f"{name!r} is no node name: lowercase words joined by '-' (body-load)")
    module, stem = _words(name)
    files = {folder / f"{module}.py": NODE_MODULE, folder / "dataflow.toml": NODE_DATAFLOW,
             folder / f"test_{module}.py": NODE_TEST, folder / "README.md": NODE_README, folder / "pytest.ini": NODE_PYTEST}
    taken = [str(p) for p in files if p.exists()]
    if taken:
        raise NewError(f"not overwriting {', '.join(taken)}")
    fields = {"name": name, "module": module, "cls": f"{stem}Node", "message": f"{stem}Status", "title": name,
              "topic": f"{name}/status", "folder": str(folder)}
    folder.mkdir(parents=True, exist_ok=True)
    for path, template in files.items():
        path.write_text(template.format(**fields))
    return list(files)


def new_experiment(name: str, folder: Path) -> Path:
    """Write a commented experiment file; its path."""
    if not re.match(r"^[A-Za-z0-9_-]+$", name):
        raise NewError(f"{name!r} is no experiment name: letters, digits, '-' and '_'")
    path = folder / f"{name}.toml"
    if path.exists():
        raise NewError(f"not overwriting {path}")
    folder.mkdir(parents=True, exist_ok=True)
    path.write_text(EXPERIMENT.format(name=name, path=path))
    return path


def main_new(kind: str, name: str, folder: str | None) -> int:
    """``phasmid new node|experiment NAME [--dir D]``."""
    try:
        if kind == "node":
            where = Path(folder) if folder else Path(name)
            written = new_node(name, where)
            print(f"wrote {', '.join(str(p) for p in written)}\nrun it: phasmid run forward --dataflow "
                  f"{where / 'dataflow.toml'}")
        else:
            path = new_experiment(name, Path(folder) if folder else Path("."))
            print(f"wrote {path}\nrun it: phasmid run {path}")
    except (NewError, OSError) as e:
        print(f"phasmid new: {e}", file=sys.stderr)
        return 2
    return 0


def register(sub: Any) -> None:
    """The ``new`` command and its options."""
    nw = command(sub, "new", cmd_new, "a working start of your own, outside phasmid's package: a node folder (module, "
                 "message, parameters, dataflow file, test) or a commented experiment file", config=False)
    nw.add_argument("kind", choices=["node", "experiment"])
    nw.add_argument("name", help="the node's name (lowercase words joined by '-') or the experiment's")
    nw.add_argument("--dir", help="where to write it (a node: ./NAME; an experiment: the current folder)")


def cmd_new(_cfg: None, a: argparse.Namespace) -> int:
    """``phasmid new`` from its parsed arguments."""
    return main_new(a.kind, a.name, a.dir)
