"""Orientation from roll, pitch and yaw, in the URDF / ROS convention, for every consumer of it.

R = Rz(yaw) Ry(pitch) Rx(roll): the roll about x is applied first, then the pitch about y, then
the yaw about z, all about the fixed (world) axes. A world object's pose in the sim
(services/sim/scene.py), in Foxglove (shared/recording/visualization.py) and in the world's
geometry (shared/world/world.py) all come from here, so they cannot disagree.
"""

from __future__ import annotations

import math

import numpy as np


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """The rotation matrix R = Rz(yaw) Ry(pitch) Rx(roll) (body to world)."""
    cr, sr, cp, sp, cy, sy = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch), math.cos(yaw), math.sin(yaw)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


def rpy_quaternion(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """The unit quaternion (w, x, y, z) of R = Rz(yaw) Ry(pitch) Rx(roll), w >= 0.

    SAPIEN takes (w, x, y, z); Foxglove's Quaternion is (x, y, z, w): reorder there. The product
    q = q_z(yaw) q_y(pitch) q_x(roll) of the three half-angle rotations, written out."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    w = cy * cp * cr + sy * sp * sr
    x = cy * cp * sr - sy * sp * cr
    y = cy * sp * cr + sy * cp * sr
    z = sy * cp * cr - cy * sp * sr
    sign = -1.0 if w < 0 else 1.0  # q and -q are the same rotation: always give the one with w >= 0
    return sign * w, sign * x, sign * y, sign * z
