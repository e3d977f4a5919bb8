"""Terrain generators of world and experiment files: stairs and rough ground, expanded into boxes.

A world file (or an experiment file) may hold, beside its ``[[objects]]``:

```toml
[[stairs]]                     # three 5 cm steps up, 0.3 m treads, then a 1.2 m landing
name = "stairs"
steps = 3
rise = 0.05
run = 0.3
width = 2.0
start = [1.0, 0.0]
yaw = 0.0
top = 1.2

[[rough]]                      # seeded random blocks of 3 to 8 cm on 60 % of a 0.25 m grid
name = "rough"
area = [0.6, -1.0, 3.6, 1.0]
cell = 0.25
min_height = 0.03
max_height = 0.08
fill = 0.6
```

The stairs are the same every run; the rough ground comes from the run's seed
(``seeds.terrain``), so a run with seed N walks on the same blocks every time. ``expand`` in
shared/world/world.py turns both into ``WorldObject`` boxes where the sim assembles its world; the
boxes are what ``sim/world`` sends, the recording keeps and the evaluation reads.
"""

from __future__ import annotations

import math
from typing import Annotated

import msgspec
import numpy as np
from msgspec import Meta, Struct

from phasmid.shared.schema.messages import Angle, Color, WorldObject
from phasmid.shared.settings import seeds

# A generator's name leaves room for the suffix of its boxes (``_12_7``) in an object name's 64.
GeneratorName = Annotated[str, Meta(min_length=1, max_length=48, pattern=r"^[A-Za-z0-9_\-]+$")]
Length = Annotated[float, Meta(gt=0, le=100)]  # m; an object's extent is at most 100 m (WorldObject.size)
Height = Annotated[float, Meta(gt=0, le=10)]  # m
Point = Annotated[list[Annotated[float, Meta(ge=-1e6, le=1e6)]], Meta(min_length=2, max_length=2)]
Area = Annotated[list[Annotated[float, Meta(ge=-1e6, le=1e6)]], Meta(min_length=4, max_length=4)]
# A bound against a typo (an area in cm) building millions of actors, each in every physics
# step; the shipped rough patch has 58 blocks, the stairs a handful.
MAX_STEPS = 100
MAX_ROUGH_BLOCKS = 1024
# Rough blocks are shaded by height, from this share of their colour (the lowest) to all of it
# (the highest), so neighbouring blocks stay apart in the camera, a film and Foxglove.
ROUGH_SHADE_LOW = 0.75
_STAIRS_COLOR = [0.6, 0.55, 0.45, 1.0]
_ROUGH_COLOR = [0.5, 0.45, 0.35, 1.0]
_DIGITS = 4  # generated numbers rounded to 0.1 mm: short JSON in sim/world, far below what physics feels


class Stairs(Struct, kw_only=True, forbid_unknown_fields=True):
    """A staircase of solid blocks, each from the ground up to its step's height.

    ``steps`` rises of ``rise`` each; the first rise is at ``start`` (the middle of its edge), and
    the stairs climb along ``yaw`` (rad, 0: +x). Each step's tread is ``run`` deep; after the last
    step's tread the landing goes on at its height for ``top`` more. The boxes are ``<name>_0``
    (``rise`` high) to ``<name>_<steps-1>`` (``steps x rise`` high, the last step and the landing
    in one block: ``run + top`` deep, so nothing is a seam under a foot), all ``width`` wide."""

    name: GeneratorName
    steps: Annotated[int, Meta(ge=1, le=MAX_STEPS)]
    rise: Height
    run: Length
    width: Length
    start: Point = msgspec.field(default_factory=lambda: [0.0, 0.0])
    yaw: Angle = 0.0
    top: Annotated[float, Meta(ge=0, le=100)] = 0.0
    color: Color = msgspec.field(default_factory=lambda: list(_STAIRS_COLOR))

    @property
    def last_edge(self) -> float:
        """Distance from ``start`` along the stairs to the last rise (where the top level begins)."""
        return (self.steps - 1) * self.run


class Rough(Struct, kw_only=True, forbid_unknown_fields=True):
    """Rough ground: blocks of random height on a share of the cells of a grid, from the run's seed.

    ``area`` [x0, y0, x1, y1] (m, world frame) is cut into square cells of ``cell`` (as many as
    fit whole, from x0, y0); ``fill`` of them (rounded to whole cells) carry a block as big as the
    cell, from the ground up to a height drawn uniformly from [``min_height``, ``max_height``].
    Block ``<name>_<i>_<j>`` stands in the cell i along x, j along y."""

    name: GeneratorName
    area: Area
    cell: Length = 0.25
    min_height: Height = 0.03
    max_height: Height = 0.08
    fill: Annotated[float, Meta(ge=0, le=1)] = 0.6
    color: Color = msgspec.field(default_factory=lambda: list(_ROUGH_COLOR))

    def __post_init__(self) -> None:
        x0, y0, x1, y1 = self.area
        if x1 <= x0 or y1 <= y0:
            raise ValueError(f"rough {self.name!r}: area must be [x0, y0, x1, y1] with x1 > x0 and y1 > y0")
        if self.max_height < self.min_height:
            raise ValueError(f"rough {self.name!r}: max_height < min_height")
        if round(self.fill * self.cells[0] * self.cells[1]) > MAX_ROUGH_BLOCKS:
            raise ValueError(f"rough {self.name!r}: more than {MAX_ROUGH_BLOCKS} blocks (a larger cell or a smaller area)")

    @property
    def cells(self) -> tuple[int, int]:
        """Whole cells along x and y."""
        x0, y0, x1, y1 = self.area
        eps = 1e-9  # an area that is a whole number of cells must not lose one to rounding
        return int((x1 - x0) / self.cell + eps), int((y1 - y0) / self.cell + eps)


def stairs_boxes(s: Stairs) -> list[WorldObject]:
    """The staircase as solid boxes, lowest first."""
    c, n = math.cos(s.yaw), math.sin(s.yaw)
    out = []
    for i in range(s.steps):
        depth = s.run + (s.top if i == s.steps - 1 else 0.0)
        height = (i + 1) * s.rise
        along = i * s.run + depth / 2  # the block's centre, from ``start`` along the climb
        out.append(WorldObject(
            name=f"{s.name}_{i}", shape="box", size=[round(depth, _DIGITS), s.width, round(height, _DIGITS)],
            position=[round(s.start[0] + along * c, _DIGITS), round(s.start[1] + along * n, _DIGITS),
                      round(height, _DIGITS) / 2],  # the block stands on the ground
            yaw=s.yaw, color=list(s.color)))
    return out


def rough_boxes(r: Rough, seed: int) -> list[WorldObject]:
    """The rough patch's blocks for this run's seed (the same seed, the same blocks)."""
    nx, ny = r.cells
    count = round(r.fill * nx * ny)
    rng = seeds.terrain(seed, r.name)
    filled = np.sort(rng.choice(nx * ny, size=count, replace=False)) if count else np.zeros(0, dtype=int)
    heights = rng.uniform(r.min_height, r.max_height, size=count)
    span = r.max_height - r.min_height
    x0, y0 = r.area[0], r.area[1]
    out = []
    for k, h in zip(filled.tolist(), heights.tolist(), strict=True):
        i, j = divmod(k, ny)
        h = round(h, _DIGITS)
        shade = ROUGH_SHADE_LOW + (1 - ROUGH_SHADE_LOW) * ((h - r.min_height) / span if span > 0 else 1.0)
        out.append(WorldObject(
            name=f"{r.name}_{i}_{j}", shape="box", size=[r.cell, r.cell, h],
            position=[round(x0 + (i + 0.5) * r.cell, _DIGITS), round(y0 + (j + 0.5) * r.cell, _DIGITS), h / 2],
            color=[*(min(1.0, round(v * shade, 3)) for v in r.color[:3]), r.color[3]]))
    return out

