"""World descriptions as data: a TOML file with the ground, static objects and terrain generators.

```toml
ground_friction = 1.0
[[objects]]
name = "red_target"
shape = "cylinder"
size = [0.3, 0.3, 1.0]        # radius, radius, height
position = [6.0, 0.0, 0.5]
color = [1.0, 0.0, 0.0, 1.0]

[[objects]]
name = "tilted_slab"
shape = "box"
size = [1.0, 2.0, 0.1]
position = [2.0, 0.0, 0.2]
pitch = -0.2618               # rad (-15 deg); R = Rz(yaw) Ry(pitch) Rx(roll): a negative pitch lifts the +x end
```

``[[stairs]]`` and ``[[rough]]`` (shared/world/terrain.py) expand into boxes with ``expand``,
where the sim assembles its world from the file, the experiment and the run's seed.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import msgspec
import numpy as np
from msgspec import Struct

from phasmid.shared.schema.messages import WorldObject
from phasmid.shared.world import robot as R
from phasmid.shared.world.geometry import rpy_matrix
from phasmid.shared.world.terrain import Rough, Stairs, rough_boxes, stairs_boxes

WORLDS_DIR = Path(__file__).resolve().parents[2] / "experiments" / "worlds"


class World(Struct, kw_only=True, forbid_unknown_fields=True):
    """A world: ground friction, static objects and terrain generators (not yet expanded)."""

    ground_friction: float = 1.0
    objects: list[WorldObject] = msgspec.field(default_factory=list)
    stairs: list[Stairs] = msgspec.field(default_factory=list)
    rough: list[Rough] = msgspec.field(default_factory=list)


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
    check_names(world, where)
    return world


def check_names(world: World, where: str = "world") -> None:
    """Raise WorldError unless every object, and every box a generator may make, has a name of
    its own. A generator owns the names ``<name>_...``, whatever the seed fills in."""
    names = [o.name for o in world.objects]
    if len(set(names)) != len(names):
        raise WorldError(f"{where}: object names must be unique, got {names}")
    generators = [g.name for g in [*world.stairs, *world.rough]]
    if len(set(generators)) != len(generators):
        raise WorldError(f"{where}: stairs and rough names must be unique, got {generators}")
    for g in generators:
        taken = [n for n in [*names, *generators] if n != g and n.startswith(f"{g}_")]
        if taken:
            raise WorldError(f"{where}: the boxes of {g!r} are named {g}_..., which {', '.join(taken)} already is")


def expand(world: World, seed: int) -> World:
    """The world with its stairs and rough patches as boxes (after its own objects), for a run
    with this seed; the result has no generators left."""
    check_names(world)
    boxes = [b for s in world.stairs for b in stairs_boxes(s)] + [b for r in world.rough for b in rough_boxes(r, seed)]
    return World(ground_friction=world.ground_friction, objects=[*world.objects, *boxes])


# --- geometry of the objects ------------------------------------------------------------------------


def _tilted(obj: WorldObject) -> bool:
    return obj.roll != 0.0 or obj.pitch != 0.0


def _box_extents(obj: WorldObject) -> np.ndarray:
    """Half extents of the object's box; a cylinder's or sphere's bounding box (a tilted cylinder
    is measured as that box: the approximation of the functions below)."""
    if obj.shape == "box":
        return np.array(obj.size, dtype=float) / 2
    if obj.shape == "cylinder":
        return np.array([obj.size[0], obj.size[0], obj.size[2] / 2])
    return np.full(3, obj.size[0])


def footprint(obj: WorldObject) -> np.ndarray:
    """The corners (n x 2, counter-clockwise) of the convex polygon a box covers seen from
    above: its 8 corners projected on the ground (a tilted cylinder: its bounding box's)."""
    half = _box_extents(obj)
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
    corners = (signs * half) @ rpy_matrix(obj.roll, obj.pitch, obj.yaw).T
    return _convex_hull(corners[:, :2] + np.asarray(obj.position[:2]))


def _convex_hull(points: np.ndarray) -> np.ndarray:
    """Andrew's monotone chain: the hull's corners, counter-clockwise (collinear ones dropped)."""
    pts = sorted({(round(float(x), 12), round(float(y), 12)) for x, y in points})
    if len(pts) < 3:
        return np.array(pts)

    def half(seq: list[tuple[float, float]]) -> list[tuple[float, float]]:
        out: list[tuple[float, float]] = []
        for p in seq:
            while len(out) >= 2 and ((out[-1][0] - out[-2][0]) * (p[1] - out[-2][1])
                                     - (out[-1][1] - out[-2][1]) * (p[0] - out[-2][0])) <= 0:
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(pts[::-1])
    return np.array(lower[:-1] + upper[:-1])


def _polygon_distance(x: float, y: float, poly: np.ndarray) -> float:
    """Distance from a point to a convex counter-clockwise polygon (0 inside it)."""
    p = np.array([x, y])
    a, b = poly, np.roll(poly, -1, axis=0)
    edge = b - a
    rel = p - a
    if np.all(edge[:, 0] * rel[:, 1] - edge[:, 1] * rel[:, 0] >= 0):
        return 0.0
    t = np.clip((rel * edge).sum(axis=1) / np.maximum((edge * edge).sum(axis=1), 1e-300), 0.0, 1.0)
    return float(np.min(np.linalg.norm(rel - t[:, None] * edge, axis=1)))


def surface_distance(x: float, y: float, obj: WorldObject) -> float:
    """Horizontal distance from (x, y) to an object's surface (0 inside it), i.e. to what the
    object covers seen from above. A tilted box counts by its whole footprint, a part sunk in
    the ground too (a ramp's buried end); a tilted cylinder by its bounding box's footprint."""
    dx, dy = x - obj.position[0], y - obj.position[1]
    if _tilted(obj) and obj.shape != "sphere":
        return _polygon_distance(x, y, footprint(obj))
    if obj.shape in ("cylinder", "sphere"):
        return max(0.0, math.hypot(dx, dy) - obj.size[0])
    c, s = math.cos(-obj.yaw), math.sin(-obj.yaw)  # into the box's frame
    lx, ly = c * dx - s * dy, s * dx + c * dy
    ex, ey = max(0.0, abs(lx) - obj.size[0] / 2), max(0.0, abs(ly) - obj.size[1] / 2)
    return math.hypot(ex, ey)


def top_height(obj: WorldObject, xy: np.ndarray) -> np.ndarray:
    """Height (m) of the object's highest point above each of the points ``xy`` (n x 2), where a
    vertical line through the point meets it; -inf where it misses. Exact for boxes (tilted or
    not), spheres and upright cylinders; a tilted cylinder counts as its bounding box."""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    c = np.asarray(obj.position, dtype=float)
    if obj.shape == "sphere":
        r = obj.size[0]
        rho2 = ((xy - c[:2]) ** 2).sum(axis=1)
        return np.where(rho2 <= r * r, c[2] + np.sqrt(np.maximum(r * r - rho2, 0.0)), -np.inf)
    if obj.shape == "cylinder" and not _tilted(obj):
        inside = ((xy - c[:2]) ** 2).sum(axis=1) <= obj.size[0] ** 2
        return np.where(inside, c[2] + obj.size[2] / 2, -np.inf)
    # The slab method in the box's own frame: the line (x, y, z) is a + z d there, and each axis
    # keeps z within an interval; the line meets the box where all three overlap.
    rot = rpy_matrix(obj.roll, obj.pitch, obj.yaw)
    half = _box_extents(obj)
    rel = np.c_[xy - c[:2], np.full(len(xy), -c[2])]
    a = rel @ rot  # rows: R^T (p - c) for z = 0
    d = rot[2]  # R^T e_z: how the line's z moves it in the box's frame
    lo, hi = np.full(len(xy), -np.inf), np.full(len(xy), np.inf)
    for i in range(3):
        if abs(d[i]) < 1e-12:
            miss = np.abs(a[:, i]) > half[i]
            lo, hi = np.where(miss, np.inf, lo), np.where(miss, -np.inf, hi)
            continue
        z1, z2 = (-half[i] - a[:, i]) / d[i], (half[i] - a[:, i]) / d[i]
        lo, hi = np.maximum(lo, np.minimum(z1, z2)), np.minimum(hi, np.maximum(z1, z2))
    return np.where(lo <= hi, hi, -np.inf)


def ground_height(objects: list[WorldObject], xy: np.ndarray) -> np.ndarray:
    """Height (m) of what a foot would stand on at each point (n x 2): the highest object above
    it, or the ground plane (0)."""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    out = np.zeros(len(xy))
    for obj in objects:
        out = np.maximum(out, top_height(obj, xy))
    return out


def standing_feet(xy: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """Where the six feet of the standing pose are on the ground (m, world x and y), for bases at
    ``xy`` (n x 2) with headings ``yaw`` (n): shape (n, 6, 2), legs in R.LEGS order."""
    xy, yaw = np.asarray(xy, dtype=float).reshape(-1, 2), np.asarray(yaw, dtype=float).reshape(-1)
    feet = np.array([R.foot_in_body_frame(leg, R.STANDING_POSE)[:2] for leg in R.LEGS])  # (6, 2) body frame
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    return np.stack([xy[:, :1] + c * feet[:, 0] - s * feet[:, 1], xy[:, 1:] + s * feet[:, 0] + c * feet[:, 1]], axis=-1)
