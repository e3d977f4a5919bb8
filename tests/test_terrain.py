"""Terrain as data: the stairs and rough-ground generators and their expansion into boxes."""

from __future__ import annotations

import math

import msgspec
import numpy as np
import pytest

from phasmid.shared.world.terrain import Rough, Stairs, rough_boxes, stairs_boxes
from phasmid.shared.world.world import World, WorldError, expand, ground_height, parse_world

STAIRS = Stairs(name="stairs", steps=3, rise=0.05, run=0.3, width=2.0, start=[1.0, 0.0], top=1.2)
ROUGH = Rough(name="rough", area=[0.6, -1.0, 3.6, 1.0], cell=0.25, min_height=0.03, max_height=0.08, fill=0.6)


def test_each_step_is_a_solid_block_from_the_ground_to_its_height():
    boxes = stairs_boxes(STAIRS)
    assert [b.name for b in boxes] == ["stairs_0", "stairs_1", "stairs_2"]
    for i, b in enumerate(boxes):
        height = (i + 1) * 0.05
        assert b.shape == "box" and b.size[2] == pytest.approx(height)
        assert b.position[2] - b.size[2] / 2 == pytest.approx(0.0)  # standing on the ground
        assert b.size[1] == 2.0 and b.position[1] == 0.0


def test_the_steps_follow_each_other_and_the_last_carries_the_landing():
    boxes = stairs_boxes(STAIRS)
    near = [b.position[0] - b.size[0] / 2 for b in boxes]
    far = [b.position[0] + b.size[0] / 2 for b in boxes]
    assert near == pytest.approx([1.0, 1.3, 1.6])
    assert far == pytest.approx([1.3, 1.6, 3.1])  # the last tread (0.3) and the landing (1.2)
    assert STAIRS.last_edge == pytest.approx(0.6)
    profile = ground_height(boxes, np.array([[x, 0.0] for x in (0.9, 1.1, 1.4, 1.7, 3.0, 3.2)]))
    assert profile == pytest.approx([0.0, 0.05, 0.10, 0.15, 0.15, 0.0])


def test_stairs_turned_by_their_yaw_climb_that_way():
    turned = msgspec.structs.replace(STAIRS, yaw=math.pi / 2, start=[0.0, 1.0])
    boxes = stairs_boxes(turned)
    assert [b.position[1] for b in boxes] == pytest.approx([1.15, 1.45, 2.35])
    assert all(b.position[0] == pytest.approx(0.0) and b.yaw == pytest.approx(math.pi / 2) for b in boxes)
    assert ground_height(boxes, np.array([[0.0, 1.7]]))[0] == pytest.approx(0.15)


def test_the_same_seed_gives_the_same_rough_ground_and_another_seed_other_ground():
    first, again, other = rough_boxes(ROUGH, 4), rough_boxes(ROUGH, 4), rough_boxes(ROUGH, 5)
    assert first == again
    assert [(b.name, b.size) for b in first] != [(b.name, b.size) for b in other]


def test_rough_blocks_fill_their_share_of_the_cells_within_the_heights():
    for seed in range(5):
        blocks = rough_boxes(ROUGH, seed)
        assert ROUGH.cells == (12, 8)
        assert len(blocks) == round(0.6 * 96) == 58
        assert len({b.name for b in blocks}) == len(blocks)
        for b in blocks:
            assert 0.03 <= b.size[2] <= 0.08
            assert b.size[:2] == [0.25, 0.25] and b.position[2] == pytest.approx(b.size[2] / 2)
            assert 0.6 < b.position[0] < 3.6 and -1.0 < b.position[1] < 1.0


def test_the_rough_blocks_sit_in_their_named_cells():
    for b in rough_boxes(ROUGH, 0):
        _, i, j = b.name.rsplit("_", 2)
        assert b.position[0] == pytest.approx(0.6 + (int(i) + 0.5) * 0.25)
        assert b.position[1] == pytest.approx(-1.0 + (int(j) + 0.5) * 0.25)


def test_a_patch_draws_from_its_own_stream_by_name():
    renamed = msgspec.structs.replace(ROUGH, name="other")
    heights = [b.size[2] for b in rough_boxes(ROUGH, 0)]
    assert [b.size[2] for b in rough_boxes(renamed, 0)] != heights
    beside = msgspec.structs.replace(ROUGH, name="beside", area=[5.0, 0.0, 6.0, 1.0])
    both = expand(World(rough=[beside, ROUGH]), 0)
    assert [b.size[2] for b in both.objects if b.name.startswith("rough_")] == heights


def test_bad_rough_areas_and_heights_are_refused():
    tree = {"name": "r", "area": [0.0, 0.0, 1.0, 1.0]}
    msgspec.convert(tree, Rough)
    with pytest.raises(msgspec.ValidationError, match="x1 > x0"):
        msgspec.convert({**tree, "area": [1.0, 0.0, 0.0, 1.0]}, Rough)
    with pytest.raises(msgspec.ValidationError, match="max_height"):
        msgspec.convert({**tree, "min_height": 0.09, "max_height": 0.05}, Rough)
    with pytest.raises(msgspec.ValidationError, match="more than"):
        msgspec.convert({**tree, "area": [0.0, 0.0, 100.0, 100.0], "cell": 0.1}, Rough)


def test_a_world_file_expands_its_generators_after_its_objects():
    world = parse_world({
        "objects": [{"name": "crate", "shape": "box", "size": [0.4, 0.4, 0.2], "position": [-2.0, 0.0, 0.1]}],
        "stairs": [{"name": "stairs", "steps": 2, "rise": 0.1, "run": 0.3, "width": 1.0}],
        "rough": [{"name": "rough", "area": [3.0, 0.0, 4.0, 1.0], "fill": 1.0}],
    })
    built = expand(world, 0)
    assert built.stairs == [] and built.rough == []
    names = [o.name for o in built.objects]
    assert names[:3] == ["crate", "stairs_0", "stairs_1"] and len(names) == 3 + 16


def test_names_a_generator_would_make_are_its_own():
    with pytest.raises(WorldError, match="stairs_"):
        parse_world({"objects": [{"name": "stairs_1", "shape": "box", "size": [1, 1, 1], "position": [0, 0, 0.5]}],
                     "stairs": [{"name": "stairs", "steps": 2, "rise": 0.1, "run": 0.3, "width": 1.0}]})
    with pytest.raises(WorldError, match="unique"):
        expand(World(rough=[ROUGH, ROUGH]), 0)
