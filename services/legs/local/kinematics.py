"""Foot positions of all six legs from the measured joints, every tick: ``shared.robot``'s
kinematics (the one description of the robot), compiled, because the leg-local layer runs it
each 10 ms tick and numpy's small-matrix calls cost ~70 µs per tick against ~2 µs here."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from phasmid.shared.world import robot as R

_AXES = np.array([[R._S, 0.0, -R._S], [R._S, 0.0, R._S], [0.0, -1.0, 0.0], [0.0, -1.0, 0.0]])
_OFFSETS = np.array([0.0, 0.0, R.BETA_ZERO_ELEVATION, R.GAMMA_ZERO_ELEVATION])
_SEGMENTS = np.array([R._CHAIN.alpha_origin, R._CHAIN.beta_origin, R._CHAIN.gamma_origin, R._CHAIN.foot_origin])
_MOUNTS = np.array([leg.mount for leg in R.LEGS])
_MOUNT_ROT = np.ascontiguousarray(np.stack([leg.mount_rotation() for leg in R.LEGS]))


@njit(cache=True)
def _feet(q, axes, offsets, segments, mounts, mount_rot, out):  # pragma: no cover - compiled
    rot = np.empty((3, 3))
    nxt = np.empty((3, 3))
    for leg in range(q.shape[0]):
        for a in range(3):
            for b in range(3):
                rot[a, b] = 1.0 if a == b else 0.0
        p0 = 0.0
        p1 = 0.0
        p2 = 0.0
        for j in range(4):
            x, y, z = axes[j, 0], axes[j, 1], axes[j, 2]
            th = q[leg, j] + offsets[j]
            c, s = math.cos(th), math.sin(th)
            t = 1.0 - c
            r00, r01, r02 = t * x * x + c, t * x * y - s * z, t * x * z + s * y
            r10, r11, r12 = t * x * y + s * z, t * y * y + c, t * y * z - s * x
            r20, r21, r22 = t * x * z - s * y, t * y * z + s * x, t * z * z + c
            for a in range(3):
                nxt[a, 0] = rot[a, 0] * r00 + rot[a, 1] * r10 + rot[a, 2] * r20
                nxt[a, 1] = rot[a, 0] * r01 + rot[a, 1] * r11 + rot[a, 2] * r21
                nxt[a, 2] = rot[a, 0] * r02 + rot[a, 1] * r12 + rot[a, 2] * r22
            rot[:, :] = nxt
            sx, sy, sz = segments[j, 0], segments[j, 1], segments[j, 2]
            p0 += rot[0, 0] * sx + rot[0, 1] * sy + rot[0, 2] * sz
            p1 += rot[1, 0] * sx + rot[1, 1] * sy + rot[1, 2] * sz
            p2 += rot[2, 0] * sx + rot[2, 1] * sy + rot[2, 2] * sz
        for a in range(3):
            out[leg, a] = mounts[leg, a] + mount_rot[leg, a, 0] * p0 + mount_rot[leg, a, 1] * p1 + mount_rot[leg, a, 2] * p2


def feet_in_body_frame(q: list[list[float]] | np.ndarray) -> np.ndarray:
    """(6, 3) foot-sphere centres in the base frame: ``shared.robot.feet_in_body_frame``, compiled."""
    out = np.empty((R.LEG_COUNT, 3))
    _feet(np.asarray(q, dtype=np.float64), _AXES, _OFFSETS, _SEGMENTS, _MOUNTS, _MOUNT_ROT, out)
    return out


_HEADINGS = np.array([leg.heading for leg in R.LEGS])
_FIT_STROKES = np.linspace(-1.0, 1.0, 11)
_FIT_DEGREE = 3  # stroke as a cubic of the foot's yaw: within 1e-3 of the exact one over [-1, 1]


def foot_yaws(feet: np.ndarray) -> np.ndarray:
    """Each foot's yaw about its leg mount relative to the leg's pointing direction (rad)."""
    rel = feet[:, :2] - _MOUNTS[:, :2]
    yaw = np.arctan2(rel[:, 1], rel[:, 0]) - _HEADINGS
    return (yaw + np.pi) % (2 * np.pi) - np.pi


def stroke_scales(protraction: float, straight: float = 1.0) -> np.ndarray:
    """(6, 4): per leg, the stroke position as a polynomial (highest power first) of the foot's
    yaw about its mount. The yaw, not the fore-aft position: lifting the foot in swing pulls it
    towards the mount (beta and gamma), which moves it fore-aft as well but leaves its yaw. The
    table comes from the primitives' joint offsets along the stroke (``shared.robot.
    fore_aft_joints``) through the same kinematics, so it is measured rather than assumed."""
    q0 = np.asarray(R.STANDING_POSE, dtype=float)
    per_unit = [R.fore_aft_joints(leg, protraction, straight) for leg in R.LEGS]
    yaws = np.stack([foot_yaws(feet_in_body_frame(np.array([q0 + p * d for d in per_unit]))) for p in _FIT_STROKES])
    return np.stack([np.polyfit(yaws[:, i], _FIT_STROKES, _FIT_DEGREE) for i in range(R.LEG_COUNT)])


def sensed_strokes(feet: np.ndarray, scales: np.ndarray) -> np.ndarray:
    """Where each foot is along its stroke (+1 front end of a full stroke, -1 rear), sensed: from
    the feet that forward kinematics puts where the measured joint angles say."""
    yaw = foot_yaws(feet)
    out = np.zeros(R.LEG_COUNT)
    for c in scales.T:  # Horner's rule over the six legs at once
        out = out * yaw + c
    return out
