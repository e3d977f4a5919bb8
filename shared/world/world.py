"""World descriptions as data: a TOML file with the ground and a list of static objects.

```toml
ground_friction = 1.0
[[objects]]
name = "red_target"
shape = "cylinder"
size = [0.3, 0.3, 1.0]        # radius, radius, height
position = [6.0, 0.0, 0.5]
color = [1.0, 0.0, 0.0, 1.0]
```
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import msgspec
from msgspec import Struct

from phasmid.shared.schema.messages import WorldObject

WORLDS_DIR = Path(__file__).resolve().parents[2] / "experiments" / "worlds"


class World(Struct, kw_only=True, forbid_unknown_fields=True):
    """A world: ground friction and static objects."""

    ground_friction: float = 1.0
    objects: list[WorldObject] = msgspec.field(default_factory=list)


class WorldError(ValueError):
    """A world file is missing or invalid."""


def world_path(name: str) -> Path:
    """A world name (``flat``) resolves under experiments/worlds/; anything else is a path."""
    p = Path(name)
    if p.suffix == ".toml" or p.exists():
        return p
    return WORLDS_DIR / f"{name}.toml"


def load_world(name: str) -> World:
    """Read and validate a world file."""
    path = world_path(name)
    try:
        tree = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as e:
        raise WorldError(f"world {name!r} ({path}): {e}") from e
    return parse_world(tree, str(path))


def parse_world(tree: dict, where: str = "world") -> World:
    """Validate a world given as a mapping (e.g. the [world] table of an experiment file)."""
    try:
        world = msgspec.convert(tree, World)
    except msgspec.ValidationError as e:
        raise WorldError(f"{where}: {e}") from e
    names = [o.name for o in world.objects]
    if len(set(names)) != len(names):
        raise WorldError(f"{where}: object names must be unique, got {names}")
    return world


def surface_distance(x: float, y: float, obj: WorldObject) -> float:
    """Horizontal distance from (x, y) to an object's surface (0 inside it)."""
    dx, dy = x - obj.position[0], y - obj.position[1]
    if obj.shape in ("cylinder", "sphere"):
        return max(0.0, math.hypot(dx, dy) - obj.size[0])
    c, s = math.cos(-obj.yaw), math.sin(-obj.yaw)  # into the box's frame
    lx, ly = c * dx - s * dy, s * dx + c * dy
    ex, ey = max(0.0, abs(lx) - obj.size[0] / 2), max(0.0, abs(ly) - obj.size[1] / 2)
    return math.hypot(ex, ey)
