"""The geometry of world objects: roll-pitch-yaw orientation, the footprint of tilted boxes and the
height of the ground under a point."""

from __future__ import annotations

import math

import numpy as np
import pytest

from phasmid.shared.schema.messages import WorldObject
from phasmid.shared.world.geometry import rpy_matrix, rpy_quaternion
from phasmid.shared.world.world import footprint, ground_height, standing_feet, surface_distance, top_height

SLOPE = math.radians(15)


def _matrix_of(q: tuple[float, float, float, float]) -> np.ndarray:
    """The rotation matrix of a unit quaternion (w, x, y, z), the textbook formula."""
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def _axis(axis: str, a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return {"x": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
            "y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
            "z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])}[axis]


def test_the_rpy_matrix_is_yaw_after_pitch_after_roll():
    rng = np.random.default_rng(1)
    for roll, pitch, yaw in rng.uniform(-math.pi, math.pi, size=(50, 3)):
        expected = _axis("z", yaw) @ _axis("y", pitch) @ _axis("x", roll)
        assert np.allclose(rpy_matrix(roll, pitch, yaw), expected, atol=1e-12)


def test_the_rpy_quaternion_is_the_unit_quaternion_of_the_rpy_matrix_with_w_not_negative():
    rng = np.random.default_rng(2)
    for roll, pitch, yaw in rng.uniform(-math.pi, math.pi, size=(200, 3)):
        q = rpy_quaternion(roll, pitch, yaw)
        assert math.isclose(float(np.linalg.norm(q)), 1.0, abs_tol=1e-12)
        assert q[0] >= 0
        assert np.allclose(_matrix_of(q), rpy_matrix(roll, pitch, yaw), atol=1e-12)


def test_a_yaw_alone_keeps_the_former_quaternion_and_a_negative_pitch_lifts_the_x_end():
    w, x, y, z = rpy_quaternion(0.0, 0.0, 0.8)
    assert (w, x, y, z) == pytest.approx((math.cos(0.4), 0.0, 0.0, math.sin(0.4)))
    tip = rpy_matrix(0.0, -SLOPE, 0.0) @ np.array([1.0, 0.0, 0.0])
    assert tip[2] == pytest.approx(math.sin(SLOPE))


def test_the_top_of_a_pitched_box_rises_with_its_slope_and_ends_at_its_corners():
    ramp = WorldObject(name="ramp", shape="box", size=[2.0, 1.0, 0.1], position=[0.0, 0.0, 0.5], pitch=-SLOPE)
    xs = np.array([-0.5, 0.0, 0.5])
    top = top_height(ramp, np.c_[xs, np.zeros(3)])
    thickness = 0.05 / math.cos(SLOPE)  # half the thickness, measured vertically
    assert top == pytest.approx(0.5 + xs * math.tan(SLOPE) + thickness)
    far = math.cos(SLOPE) + 0.05 * math.sin(SLOPE)  # the upper end's farthest corner (its underside's), from above
    assert top_height(ramp, np.array([[far + 0.01, 0.0]]))[0] == -np.inf
    assert top_height(ramp, np.array([[0.0, 0.51]]))[0] == -np.inf  # beside it


def test_the_ground_is_the_highest_object_over_a_point_or_the_plane():
    low = WorldObject(name="low", shape="box", size=[1.0, 1.0, 0.1], position=[0.0, 0.0, 0.05])
    high = WorldObject(name="high", shape="box", size=[0.2, 0.2, 0.3], position=[0.3, 0.0, 0.15])
    ball = WorldObject(name="ball", shape="sphere", size=[0.2, 0.2, 0.2], position=[2.0, 0.0, 0.2])
    can = WorldObject(name="can", shape="cylinder", size=[0.1, 0.1, 0.4], position=[-2.0, 0.0, 0.2])
    h = ground_height([low, high, ball, can], np.array([[0.0, 0.0], [0.3, 0.0], [2.0, 0.0], [-2.0, 0.05], [5.0, 5.0]]))
    assert h == pytest.approx([0.1, 0.3, 0.4, 0.4, 0.0])


def test_the_footprint_of_a_tilted_box_is_its_projection_and_distances_use_it():
    # pitched 90 degrees a 2 x 1 x 0.1 slab stands on its end: 0.1 deep along x, 1 wide
    slab = WorldObject(name="slab", shape="box", size=[2.0, 1.0, 0.1], position=[0.0, 0.0, 1.0], pitch=math.pi / 2)
    corners = footprint(slab)
    assert corners[:, 0].min() == pytest.approx(-0.05) and corners[:, 0].max() == pytest.approx(0.05)
    assert corners[:, 1].min() == pytest.approx(-0.5) and corners[:, 1].max() == pytest.approx(0.5)
    assert surface_distance(1.05, 0.0, slab) == pytest.approx(1.0)
    assert surface_distance(0.0, 0.2, slab) == 0.0
    # a ramp's footprint: its top face's length, cos(15 degrees) of it, plus the thickness's shadow
    ramp = WorldObject(name="ramp", shape="box", size=[2.0, 1.0, 0.1], position=[0.0, 0.0, 0.5], pitch=-SLOPE)
    reach = math.cos(SLOPE) + 0.05 * math.sin(SLOPE)
    assert surface_distance(reach + 0.3, 0.0, ramp) == pytest.approx(0.3)
    assert surface_distance(0.0, 0.0, ramp) == 0.0


def test_an_untilted_box_keeps_its_yawed_rectangle():
    box = WorldObject(name="box", shape="box", size=[1.0, 0.5, 0.2], position=[0.0, 0.0, 0.1], yaw=math.pi / 2)
    assert surface_distance(0.0, 0.8, box) == pytest.approx(0.3)
    assert surface_distance(0.5, 0.0, box) == pytest.approx(0.25)


def test_the_standing_feet_turn_with_the_heading():
    ahead = standing_feet(np.array([[0.0, 0.0]]), np.array([0.0]))[0]
    left = standing_feet(np.array([[1.0, 2.0]]), np.array([math.pi / 2]))[0]
    assert ahead[0, 0] > 0.4 and ahead[0, 1] > 0.3  # the front left foot: ahead and to the left
    assert left[:, 0] == pytest.approx(1.0 - ahead[:, 1])
    assert left[:, 1] == pytest.approx(2.0 + ahead[:, 0])
