"""Experiments as data (docs/experiments.md): world, start pose, a command schedule and pass criteria.

```toml
name = "zigzag"
description = "Experiment 3: alternate left and right arcs"
duration = 40.0
pattern = "cpg"
world = "flat"                       # a world file; [[objects]], [[stairs]], [[rough]] below are added to it
start = { position = [0.0, 0.0], yaw = 0.0 }

[[schedule]]                          # time-triggered: at (s) or after (s since the last step)
at = 0.0
command = { direction = "left", turn = 0.35 }

[[schedule]]                          # event-triggered: once the body turned this much (deg)
turned = 30.0
command = { direction = "right", turn = 0.35 }
repeat = 6                            # fire this step and the previous one alternately

[criteria]                            # metric name -> { min = ..., max = ... }
heading_reversals = { min = 3 }
```

The schedule runs like the state machine of the neurorobotics platform: one step is current;
the next fires when its trigger holds. ``repeat`` makes the last ``cycle`` steps loop.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Annotated, Literal

import msgspec
from msgspec import Meta, Struct

from phasmid.shared.schema.messages import ControlCommand, PatternName, WorldObject
from phasmid.shared.world.terrain import Rough, Stairs
from phasmid.shared.world.world import World, WorldError, check_names

EXPERIMENTS_DIR = Path(__file__).resolve().parents[2] / "experiments"


class Start(Struct, forbid_unknown_fields=True):
    position: Annotated[list[float], Meta(min_length=2, max_length=2)] = msgspec.field(default_factory=lambda: [0.0, 0.0])
    yaw: float = 0.0


class Step(Struct, forbid_unknown_fields=True, kw_only=True):
    """One schedule step: a command and the trigger that makes it current."""

    command: ControlCommand
    at: Annotated[float, Meta(ge=0)] | None = None  # simulated seconds since the start
    after: Annotated[float, Meta(ge=0)] | None = None  # seconds since the previous step fired
    turned: Annotated[float, Meta(gt=0)] | None = None  # degrees of heading change since the previous step fired
    beyond_x: float | None = None  # once the body's x exceeds this (m)
    within: Annotated[float, Meta(ge=0)] | None = None  # once the body's front is this close to `target`'s surface (m)
    target: str = "target"  # the object `within` measures to
    label: str = ""

    def trigger(self) -> str:
        kinds = [k for k in ("at", "after", "turned", "beyond_x", "within") if getattr(self, k) is not None]
        return kinds[0] if kinds else "after"


class Bound(Struct, forbid_unknown_fields=True):
    min: float | None = None
    max: float | None = None

    def check(self, value: float | None) -> bool:
        if value is None:
            return False
        return (self.min is None or value >= self.min) and (self.max is None or value <= self.max)

    def describe(self) -> str:
        parts = []
        if self.min is not None:
            parts.append(f">= {self.min:g}")
        if self.max is not None:
            parts.append(f"<= {self.max:g}")
        return " and ".join(parts)


class Experiment(Struct, forbid_unknown_fields=True, kw_only=True):
    """An experiment file."""

    name: str
    description: str = ""
    duration: Annotated[float, Meta(gt=0, le=3600)]
    pattern: PatternName = "cpg"
    world: str = "flat"
    objects: list[WorldObject] = msgspec.field(default_factory=list)
    stairs: list[Stairs] = msgspec.field(default_factory=list)  # terrain generators (shared/world/terrain.py)
    rough: list[Rough] = msgspec.field(default_factory=list)  # ...expanded by the sim with the run's seed
    start: Start = msgspec.field(default_factory=Start)
    schedule: list[Step]
    repeat: Annotated[int, Meta(ge=0)] = 0  # extra passes over the last `cycle` steps
    cycle: Annotated[int, Meta(ge=1)] = 2
    criteria: dict[str, Bound] = msgspec.field(default_factory=dict)
    kind: Literal["walk", "braitenberg"] = "walk"
    # s after the schedule's last step fires, the run ends (None: it runs its whole duration).
    # At least 0.1 s: the end reaches the sim over the bus while it is still ticks ahead.
    end_after: Annotated[float, Meta(ge=0.1, le=3600)] | None = None
    variants: dict[str, dict] = msgspec.field(default_factory=dict)  # name -> overrides of this table

    def expanded_schedule(self) -> list[Step]:
        """The schedule with its repeats unrolled."""
        steps = list(self.schedule)
        tail = steps[-self.cycle:] if self.repeat else []
        for _ in range(self.repeat):
            steps.extend(tail)
        return steps


class ExperimentError(ValueError):
    """An experiment file is missing or invalid."""


def list_experiments() -> list[str]:
    """Names of the experiments shipped in experiments/."""
    return sorted(p.stem for p in EXPERIMENTS_DIR.glob("*.toml"))


def _merge(base: dict, extra: dict) -> dict:
    out = dict(base)
    for k, v in extra.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def load_experiment(name: str, variant: str | None = None) -> Experiment:
    """Read an experiment by name (experiments/<name>.toml) or path; apply a variant."""
    p = Path(name)
    path = p if (p.suffix == ".toml" or p.exists()) else EXPERIMENTS_DIR / f"{name}.toml"
    try:
        tree = tomllib.loads(path.read_text())
    except FileNotFoundError as e:
        raise ExperimentError(f"no experiment {name!r} (known: {', '.join(list_experiments())})") from e
    except (OSError, tomllib.TOMLDecodeError) as e:
        raise ExperimentError(f"experiment {path}: {e}") from e
    if variant:
        variants = tree.get("variants", {})
        if variant not in variants:
            raise ExperimentError(f"experiment {name!r} has no variant {variant!r} (has: {', '.join(variants) or 'none'})")
        tree = _merge(tree, variants[variant])
        tree["name"] = f"{tree.get('name', name)}:{variant}"
    try:
        exp = msgspec.convert(tree, Experiment)
    except msgspec.ValidationError as e:
        raise ExperimentError(f"experiment {path}: {e}") from e
    world = Path(exp.world)
    if exp.world.endswith(".toml") and not world.is_absolute() and (path.parent / world).is_file():
        exp = msgspec.structs.replace(exp, world=str((path.parent / world).resolve()))  # a world beside its experiment
    try:  # its own objects and generators; the world file's join them in the sim, which checks the whole
        check_names(World(objects=exp.objects, stairs=exp.stairs, rough=exp.rough), f"experiment {path}")
    except WorldError as e:
        raise ExperimentError(str(e)) from e
    return exp


def with_speed(exp: Experiment, speed: float) -> Experiment:
    """The experiment with every command of its schedule at this walking speed."""
    r = msgspec.structs.replace
    return r(exp, schedule=[r(step, command=r(step.command, speed=speed)) for step in exp.schedule])
