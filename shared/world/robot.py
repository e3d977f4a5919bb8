"""The LAURON V-like hexapod (docs/robot.md): geometry, joints, masses, URDF and leg kinematics.

This module is the single description of the robot. The sim builds its articulation from the
URDF emitted here, the recorder attaches the same URDF to every recording, and the leg services
use the same kinematics (foot positions, mirroring). Frames: +x forward, +y left, +z up.

Per-leg frame ("leg frame"): origin at the leg mount, x pointing outward along the leg's
direction, z up. In it the delta axis is (s, 0, -s) and the alpha axis (s, 0, s), s = 1/sqrt(2);
beta and gamma turn about -y, so a positive beta raises the femur and a negative gamma folds the
knee (lifts the foot inward).

Mirroring between left and right lives here and nowhere else: ``Leg.protraction_sign`` turns a
protraction ("foot forward", radians of yaw about the vertical) into delta/alpha angles.
"""

from __future__ import annotations

import functools
import math
import re
from dataclasses import dataclass, field
from typing import Final

import numpy as np

JOINTS_PER_LEG: Final = 4
JOINT_NAMES: Final = ("delta", "alpha", "beta", "gamma")
LEG_COUNT: Final = 6
LEG_NAMES: Final = ("front_left", "front_right", "middle_left", "middle_right", "hind_left", "hind_right")
TRIPOD_A: Final = (0, 3, 4)
TRIPOD_B: Final = (1, 2, 5)
HEAD_JOINTS: Final = ("head_pan", "head_tilt")

_S: Final = 1.0 / math.sqrt(2.0)

# Segment lengths (m), docs/robot.md.
DELTA_TO_ALPHA: Final = 0.0721  # along the delta axis
ALPHA_TO_BETA: Final = 0.1097  # along the leg direction
BETA_TO_GAMMA: Final = (0.195, -0.0439)  # (outward, down) in the femur frame
GAMMA_TO_FOOT: Final = 0.335
FOOT_RADIUS: Final = 0.02
FOOT_CENTRE: Final = 0.32  # along the shank
SHANK_RADIUS: Final = 0.03
SHANK_LENGTH: Final = 0.22
MOUNT_Z: Final = -0.0562

# Joint limits (rad).
LIMITS: Final = {
    "delta": (-1.2217, 1.2217),
    "alpha": (-1.2217, 1.2217),
    "beta": (-0.6981, 2.2166),
    "gamma": (-2.6529, 0.2444),
}
HEAD_LIMITS: Final = {"head_pan": (-1.5708, 1.5708), "head_tilt": (-0.7854, 0.7854)}

# Standing pose: delta 0, alpha 0, beta 1.5, gamma -2.0.
STANDING_POSE: Final = (0.0, 0.0, 1.5, -2.0)

# Joint zeros. The LAURON V model gives the standing angles and the foot height (~0.41 m below the base link)
# but not the URDF's zero offsets. We choose them so that in the standing pose the femur vector
# points 0.15 rad above horizontal and the shank hangs vertically: that puts the foot centre
# 0.397 m below the base link (the base 0.417 m above the ground, ``standing_height``), with the
# foot 0.358 m out from the mount: the lever that turns the lab's +-0.25 rad of alpha and delta
# into a ~0.21 m stroke (our +-0.2 rad of yaw, ``gait.protraction``: ~0.12 m).
_FEMUR_VECTOR_ELEVATION_STANDING: Final = 0.15
_FEMUR_VECTOR_OFFSET: Final = math.atan2(BETA_TO_GAMMA[1], BETA_TO_GAMMA[0])  # -0.2215 rad
BETA_ZERO_ELEVATION: Final = (
    _FEMUR_VECTOR_ELEVATION_STANDING - _FEMUR_VECTOR_OFFSET - STANDING_POSE[2]
)  # femur-frame elevation at beta = 0 (about -1.13 rad: femur pointing down)
GAMMA_ZERO_ELEVATION: Final = (
    -math.pi / 2 - (BETA_ZERO_ELEVATION + STANDING_POSE[2]) - STANDING_POSE[3]
)  # shank elevation relative to the femur frame at gamma = 0

# Masses (kg): base 18, 24 leg links ~1.0 each, head pan 0.1 + tilt 0.4 (42.5 total).
BASE_MASS: Final = 18.0
LEG_LINK_MASS: Final = 1.0
HEAD_PAN_MASS: Final = 0.1
HEAD_TILT_MASS: Final = 0.4
BODY_BOX_SIZE: Final = (0.85, 0.37, 0.26)
BODY_BOX_CENTRE: Final = (-0.12, 0.0, 0.025)
# The model gives the base's mass and collision box, not its centre of mass. At the box centre
# (x = -0.12) the body is rear-heavy: in tripod stance the front feet then carried 10-30 N and
# lost contact in 75 % of their stance (t_walk runs). We put it at the centroid of the six leg
# mounts (x = -0.014), where a walking machine's designers put it: every leg shares the load.
BASE_COM: Final = (-0.014, 0.0, 0.025)
HEAD_PAN_ORIGIN: Final = (0.28, 0.0, 0.155)  # on top of the body box, at its front
HEAD_TILT_OFFSET: Final = (0.0, 0.0, 0.05)
CAMERA_OFFSET: Final = (0.05, 0.0, 0.0)  # from the tilt joint, looking along +x
# m the foot moves up per unit of the motor primitives' lift at the standing pose (beta +0.6 rad,
# gamma -0.6 rad: gait.lift_beta, lift_gamma), nearly vertical: 0.12 m measured by the forward
# kinematics of -0.8 … +0.8 units (docs/motor-primitives.md)
LIFT_UNIT_M: Final = 0.12
CAMERA_HFOV: Final = 1.047  # rad (60 degrees), horizontal


@dataclass(frozen=True)
class Leg:
    """One leg: index, mount in the base frame, and its pointing direction."""

    index: int
    name: str
    mount: tuple[float, float, float]
    heading: float  # rad from +x

    @property
    def is_left(self) -> bool:
        """True for legs 0, 2, 4 (mount at +y)."""
        return self.mount[1] > 0

    @property
    def protraction_sign(self) -> float:
        """Yaw (about +z) per unit of protraction: left feet move forward for negative yaw."""
        return -1.0 if self.is_left else 1.0

    @property
    def prefix(self) -> str:
        """Name prefix of this leg's links and joints in the URDF."""
        return f"leg{self.index}"

    def joint_names(self) -> tuple[str, ...]:
        """URDF joint names of this leg, in the order delta, alpha, beta, gamma."""
        return tuple(f"{self.prefix}_{j}" for j in JOINT_NAMES)

    def mount_rotation(self) -> np.ndarray:
        """Rotation from the leg frame to the base frame."""
        c, s = math.cos(self.heading), math.sin(self.heading)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _deg(d: float) -> float:
    return math.radians(d)


LEGS: Final = (
    Leg(0, LEG_NAMES[0], (0.2284, 0.0807, MOUNT_Z), _deg(50)),
    Leg(1, LEG_NAMES[1], (0.2284, -0.0807, MOUNT_Z), _deg(-50)),
    Leg(2, LEG_NAMES[2], (-0.0673, 0.0962, MOUNT_Z), _deg(70)),
    Leg(3, LEG_NAMES[3], (-0.0673, -0.0962, MOUNT_Z), _deg(-70)),
    Leg(4, LEG_NAMES[4], (-0.2034, 0.0807, MOUNT_Z), _deg(130)),
    Leg(5, LEG_NAMES[5], (-0.2034, -0.0807, MOUNT_Z), _deg(-130)),
)


def protraction_to_joints(leg: Leg, protraction: float, roll: float = 0.0) -> tuple[float, float]:
    """Delta and alpha angles that yaw the leg by ``protraction`` (foot forward > 0).

    For small angles the rotation vector is s(delta+alpha)·d + s(alpha-delta)·z, so turning
    alpha and delta in opposite directions yaws the leg and the same direction rolls it.
    """
    yaw = leg.protraction_sign * protraction
    return (roll - yaw) / (2 * _S), (roll + yaw) / (2 * _S)


def leg_list(text: str) -> tuple[int, ...]:
    """Legs named on a command line, ``2`` or ``0,5`` (numbering of docs/robot.md); ValueError
    naming what is wrong (argparse shows it)."""
    try:
        legs = tuple(sorted({int(v) for v in text.split(",") if v.strip()}))
    except ValueError:
        raise ValueError(f"{text!r}: give leg numbers 0-5, comma-separated (e.g. 0,5)") from None
    if not legs or any(not 0 <= leg < LEG_COUNT for leg in legs):
        raise ValueError(f"{text!r}: legs are numbered 0-5 (docs/robot.md)")
    return legs


def all_joint_names() -> list[str]:
    """Every actuated joint, legs first (leg-major, delta..gamma), then the head."""
    return [n for leg in LEGS for n in leg.joint_names()] + list(HEAD_JOINTS)


def standing_targets() -> list[list[float]]:
    """The standing pose for all six legs."""
    return [list(STANDING_POSE) for _ in LEGS]


def parse_leg_subset(text: str) -> tuple[int, ...]:
    """"0,3,4" -> (0, 3, 4): the legs a process runs; ValueError for anything else."""
    try:
        legs = tuple(sorted({int(x) for x in text.split(",") if x.strip()}))
    except ValueError as e:
        raise ValueError(f"legs must be a comma-separated subset of 0..5, got {text!r}") from e
    if not legs or any(i < 0 or i >= LEG_COUNT for i in legs):
        raise ValueError(f"legs must be a comma-separated subset of 0..5, got {text!r}")
    return legs


def clamp_to_limits(q: list[float]) -> list[float]:
    """Clamp one leg's (delta, alpha, beta, gamma) to the joint limits: never beyond them."""
    return [min(max(v, LIMITS[n][0]), LIMITS[n][1]) for v, n in zip(q, JOINT_NAMES, strict=True)]


# --- kinematics -------------------------------------------------------------------------------


def _axis_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    x, y, z = axis / np.linalg.norm(axis)
    c, s, t = math.cos(angle), math.sin(angle), 1 - math.cos(angle)
    return np.array(
        [
            [t * x * x + c, t * x * y - s * z, t * x * z + s * y],
            [t * x * y + s * z, t * y * y + c, t * y * z - s * x],
            [t * x * z - s * y, t * y * z + s * x, t * z * z + c],
        ]
    )


_DELTA_AXIS: Final = np.array([_S, 0.0, -_S])
_ALPHA_AXIS: Final = np.array([_S, 0.0, _S])
_MINUS_Y: Final = np.array([0.0, -1.0, 0.0])


@dataclass(frozen=True)
class _Chain:
    """Fixed parts of the leg chain in the leg frame (origin offsets and zero rotations)."""

    alpha_origin: np.ndarray = field(default_factory=lambda: _DELTA_AXIS * DELTA_TO_ALPHA)
    beta_origin: np.ndarray = field(default_factory=lambda: np.array([ALPHA_TO_BETA, 0.0, 0.0]))
    gamma_origin: np.ndarray = field(default_factory=lambda: np.array([BETA_TO_GAMMA[0], 0.0, BETA_TO_GAMMA[1]]))
    foot_origin: np.ndarray = field(default_factory=lambda: np.array([FOOT_CENTRE, 0.0, 0.0]))


_CHAIN: Final = _Chain()


def leg_link_rotations(q: tuple[float, float, float, float] | list[float]) -> list[np.ndarray]:
    """Rotations of the delta, alpha, femur and shank frames relative to the leg frame."""
    d, a, b, g = q
    r_delta = _axis_rotation(_DELTA_AXIS, d)
    r_alpha = r_delta @ _axis_rotation(_ALPHA_AXIS, a)
    r_femur = r_alpha @ _axis_rotation(_MINUS_Y, BETA_ZERO_ELEVATION + b)
    r_shank = r_femur @ _axis_rotation(_MINUS_Y, GAMMA_ZERO_ELEVATION + g)
    return [r_delta, r_alpha, r_femur, r_shank]


def foot_in_leg_frame(q: tuple[float, float, float, float] | list[float]) -> np.ndarray:
    """Foot-sphere centre in the leg frame for joint angles (delta, alpha, beta, gamma)."""
    r_delta, r_alpha, r_femur, r_shank = leg_link_rotations(q)
    p = r_delta @ _CHAIN.alpha_origin
    p = p + r_alpha @ _CHAIN.beta_origin
    p = p + r_femur @ _CHAIN.gamma_origin
    return p + r_shank @ _CHAIN.foot_origin


def foot_in_body_frame(leg: Leg, q: tuple[float, float, float, float] | list[float]) -> np.ndarray:
    """Foot-sphere centre in the base-link frame."""
    return np.asarray(leg.mount) + leg.mount_rotation() @ foot_in_leg_frame(q)


def _rodrigues_batch(axis: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Rotations about one fixed unit axis by many angles: (n, 3, 3)."""
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    s, c = np.sin(angles)[:, None, None], np.cos(angles)[:, None, None]
    return np.eye(3) + s * k + (1.0 - c) * (k @ k)


_MOUNTS: Final = np.array([leg.mount for leg in LEGS])
_MOUNT_ROT: Final = np.stack([leg.mount_rotation() for leg in LEGS])


def feet_in_body_frame(q: np.ndarray | list[list[float]]) -> np.ndarray:
    """Foot-sphere centres of all six legs in the base-link frame, (6, 3), for q of shape (6, 4):
    ``foot_in_body_frame`` for every leg at once (the leg-local layer calls it every tick)."""
    q = np.asarray(q, dtype=float)
    r_delta = _rodrigues_batch(_DELTA_AXIS, q[:, 0])
    r_alpha = r_delta @ _rodrigues_batch(_ALPHA_AXIS, q[:, 1])
    r_femur = r_alpha @ _rodrigues_batch(_MINUS_Y, BETA_ZERO_ELEVATION + q[:, 2])
    r_shank = r_femur @ _rodrigues_batch(_MINUS_Y, GAMMA_ZERO_ELEVATION + q[:, 3])
    p = r_delta @ _CHAIN.alpha_origin + r_alpha @ _CHAIN.beta_origin + r_femur @ _CHAIN.gamma_origin \
        + r_shank @ _CHAIN.foot_origin
    return _MOUNTS + np.einsum("lij,lj->li", _MOUNT_ROT, p)


def standing_height() -> float:
    """Base-link height above flat ground in the standing pose (foot sphere touching)."""
    return float(-foot_in_body_frame(LEGS[0], STANDING_POSE)[2] + FOOT_RADIUS)


# --- URDF ------------------------------------------------------------------------------------


def _rpy_from_matrix(r: np.ndarray) -> tuple[float, float, float]:
    """URDF roll-pitch-yaw (R = Rz(y) Ry(p) Rx(r)) of a rotation matrix."""
    pitch = math.asin(max(-1.0, min(1.0, -r[2, 0])))
    roll = math.atan2(r[2, 1], r[2, 2])
    yaw = math.atan2(r[1, 0], r[0, 0])
    return roll, pitch, yaw


def _fmt(v: tuple[float, ...] | np.ndarray) -> str:
    return " ".join(f"{float(x):.6g}" for x in v)


def _box_inertia(m: float, sx: float, sy: float, sz: float) -> tuple[float, float, float]:
    return (m * (sy**2 + sz**2) / 12, m * (sx**2 + sz**2) / 12, m * (sx**2 + sy**2) / 12)


def _rod_inertia(m: float, length: float, radius: float) -> tuple[float, float, float]:
    """Solid cylinder along local x."""
    axial = m * radius**2 / 2
    transverse = m * (3 * radius**2 + length**2) / 12
    return (axial, transverse, transverse)


def _inertial(mass: float, com: tuple[float, ...] | np.ndarray, rpy: tuple[float, ...], diag: tuple[float, ...]) -> str:
    ixx, iyy, izz = diag
    return (
        f'<inertial><origin xyz="{_fmt(com)}" rpy="{_fmt(rpy)}"/><mass value="{mass}"/>'
        f'<inertia ixx="{ixx:.6g}" ixy="0" ixz="0" iyy="{iyy:.6g}" iyz="0" izz="{izz:.6g}"/></inertial>'
    )


def _cylinder_between(p0: np.ndarray, p1: np.ndarray, radius: float, tag: str, material: str = "") -> str:
    """A URDF cylinder (axis = local z) from p0 to p1."""
    v = p1 - p0
    length = float(np.linalg.norm(v))
    z = v / length
    pitch = math.atan2(math.hypot(z[0], z[1]), z[2])
    yaw = math.atan2(z[1], z[0])
    mid = (p0 + p1) / 2
    mat = f'<material name="{material}"/>' if material else ""
    return (
        f'<{tag}><origin xyz="{_fmt(mid)}" rpy="0 {pitch:.6g} {yaw:.6g}"/>'
        f'<geometry><cylinder radius="{radius}" length="{length:.6g}"/></geometry>{mat}</{tag}>'
    )


def _revolute(name: str, parent: str, child: str, xyz: np.ndarray | tuple[float, ...], rpy: tuple[float, ...],
              axis: np.ndarray | tuple[float, ...], limits: tuple[float, float]) -> str:
    return (
        f'<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="{_fmt(xyz)}" rpy="{_fmt(rpy)}"/><axis xyz="{_fmt(axis)}"/>'
        f'<limit lower="{limits[0]}" upper="{limits[1]}" effort="500" velocity="10"/></joint>'
    )


def _leg_urdf(leg: Leg) -> list[str]:
    p = leg.prefix
    parts: list[str] = []
    mount_rpy = (0.0, 0.0, leg.heading)
    shank_mid = FOOT_CENTRE - SHANK_LENGTH / 2 - FOOT_RADIUS  # cylinder ends just above the sphere
    femur_vec = np.array([BETA_TO_GAMMA[0], 0.0, BETA_TO_GAMMA[1]])
    femur_rot = _axis_rotation(_MINUS_Y, BETA_ZERO_ELEVATION)
    shank_rot = _axis_rotation(_MINUS_Y, GAMMA_ZERO_ELEVATION)
    links = {
        "delta": _inertial(LEG_LINK_MASS, _CHAIN.alpha_origin / 2, (0, 0, 0), _box_inertia(LEG_LINK_MASS, 0.08, 0.08, 0.08)),
        "alpha": _inertial(LEG_LINK_MASS, _CHAIN.beta_origin / 2, (0, 0, 0), _rod_inertia(LEG_LINK_MASS, ALPHA_TO_BETA, 0.04)),
        "femur": _inertial(LEG_LINK_MASS, femur_vec / 2, (0, _FEMUR_VECTOR_OFFSET * -1, 0),
                           _rod_inertia(LEG_LINK_MASS, float(np.linalg.norm(femur_vec)), 0.035)),
        "shank": _inertial(LEG_LINK_MASS, (GAMMA_TO_FOOT / 2, 0, 0), (0, 0, 0), _rod_inertia(LEG_LINK_MASS, GAMMA_TO_FOOT, SHANK_RADIUS)),
    }
    visuals = {
        "delta": _cylinder_between(np.zeros(3), _CHAIN.alpha_origin, 0.035, "visual", "leg"),
        "alpha": _cylinder_between(np.zeros(3), _CHAIN.beta_origin, 0.035, "visual", "leg"),
        "femur": _cylinder_between(np.zeros(3), femur_vec, 0.03, "visual", "leg")
        + _cylinder_between(np.zeros(3), femur_vec, 0.03, "collision"),
        "shank": _cylinder_between(np.array([shank_mid - SHANK_LENGTH / 2, 0, 0]), np.array([shank_mid + SHANK_LENGTH / 2, 0, 0]),
                                   SHANK_RADIUS, "visual", "leg")
        + _cylinder_between(np.array([shank_mid - SHANK_LENGTH / 2, 0, 0]), np.array([shank_mid + SHANK_LENGTH / 2, 0, 0]),
                            SHANK_RADIUS, "collision")
        + f'<visual><origin xyz="{FOOT_CENTRE} 0 0"/><geometry><sphere radius="{FOOT_RADIUS}"/></geometry><material name="foot"/></visual>'
        + f'<collision name="{p}_foot"><origin xyz="{FOOT_CENTRE} 0 0"/><geometry><sphere radius="{FOOT_RADIUS}"/></geometry></collision>',
    }
    for part in ("delta", "alpha", "femur", "shank"):
        parts.append(f'<link name="{p}_{part}">{links[part]}{visuals[part]}</link>')
    parts.append(_revolute(f"{p}_delta", "base", f"{p}_delta", leg.mount, mount_rpy, _DELTA_AXIS, LIMITS["delta"]))
    parts.append(_revolute(f"{p}_alpha", f"{p}_delta", f"{p}_alpha", _CHAIN.alpha_origin, (0, 0, 0), _ALPHA_AXIS, LIMITS["alpha"]))
    parts.append(_revolute(f"{p}_beta", f"{p}_alpha", f"{p}_femur", _CHAIN.beta_origin, _rpy_from_matrix(femur_rot), _MINUS_Y,
                           LIMITS["beta"]))
    parts.append(_revolute(f"{p}_gamma", f"{p}_femur", f"{p}_shank", _CHAIN.gamma_origin, _rpy_from_matrix(shank_rot), _MINUS_Y,
                           LIMITS["gamma"]))
    return parts


def physics_only(urdf_text: str) -> str:
    """The URDF without visuals and material definitions: SAPIEN's loader makes a render
    material for each, which fails on a machine without a render device."""
    text = re.sub(r"<visual>.*?</visual>", "", urdf_text, flags=re.S)
    return re.sub(r'<material name="[^"]*"><color [^>]*/></material>', "", text)


def urdf() -> str:
    """The robot as a URDF document (26 actuated joints: 6 legs x 4 + head pan and tilt)."""
    bx, by, bz = BODY_BOX_SIZE
    body_geom = f'<geometry><box size="{bx} {by} {bz}"/></geometry>'
    base = (
        f'<link name="base">{_inertial(BASE_MASS, BASE_COM, (0, 0, 0), _box_inertia(BASE_MASS, bx, by, bz))}'
        f'<visual><origin xyz="{_fmt(BODY_BOX_CENTRE)}"/>{body_geom}<material name="body"/></visual>'
        f'<collision name="body"><origin xyz="{_fmt(BODY_BOX_CENTRE)}"/>{body_geom}</collision></link>'
    )
    head = [
        f'<link name="head_pan">{_inertial(HEAD_PAN_MASS, (0, 0, 0.025), (0, 0, 0), _box_inertia(HEAD_PAN_MASS, 0.05, 0.05, 0.05))}'
        '<visual><origin xyz="0 0 0.025"/><geometry><cylinder radius="0.025" length="0.05"/></geometry>'
        '<material name="leg"/></visual></link>',
        f'<link name="head_tilt">{_inertial(HEAD_TILT_MASS, (0.03, 0, 0), (0, 0, 0), _box_inertia(HEAD_TILT_MASS, 0.08, 0.1, 0.06))}'
        '<visual><origin xyz="0.03 0 0"/><geometry><box size="0.08 0.1 0.06"/></geometry>'
        '<material name="head"/></visual></link>',
        _revolute("head_pan", "base", "head_pan", HEAD_PAN_ORIGIN, (0, 0, 0), (0, 0, 1), HEAD_LIMITS["head_pan"]),
        _revolute("head_tilt", "head_pan", "head_tilt", HEAD_TILT_OFFSET, (0, 0, 0), (0, 1, 0), HEAD_LIMITS["head_tilt"]),
    ]
    materials = (
        '<material name="body"><color rgba="0.25 0.3 0.35 1"/></material>'
        '<material name="leg"><color rgba="0.75 0.75 0.7 1"/></material>'
        '<material name="foot"><color rgba="0.1 0.1 0.1 1"/></material>'
        '<material name="head"><color rgba="0.2 0.2 0.25 1"/></material>'
    )
    body = "".join([materials, base, *head, *(p for leg in LEGS for p in _leg_urdf(leg))])
    return f'<?xml version="1.0"?>\n<robot name="lauron">{body}</robot>\n'


def body_front(x: float, y: float, yaw: float) -> tuple[float, float]:
    """The middle of the body box's front face, in the world, for a base at (x, y) with heading yaw."""
    ahead = BODY_BOX_CENTRE[0] + BODY_BOX_SIZE[0] / 2
    return x + ahead * math.cos(yaw), y + ahead * math.sin(yaw)


def total_mass() -> float:
    """Sum of all link masses (kg)."""
    return BASE_MASS + LEG_COUNT * JOINTS_PER_LEG * LEG_LINK_MASS + HEAD_PAN_MASS + HEAD_TILT_MASS


# The stroke's fore-aft length per unit, shared by every leg: what a pure yaw of the gait's
# protraction gives the middle legs, so the tuned walking speed keeps its scale.
_STROKE_REFERENCE_LEG: Final = 2
_STROKE_FIT_POINTS: Final = 11  # stroke positions in [-1, 1] the straight line is fitted through
_NEWTON_STEPS: Final = 8  # converges to < 1e-9 m from the standing pose for strokes of ~0.1 m


def _yaw_direction(leg: Leg) -> np.ndarray:
    d, a = protraction_to_joints(leg, 1.0)
    return np.array([d, a, 0.0, 0.0])


def stroke_length(protraction: float) -> float:
    """Fore-aft foot travel (m) per unit of stroke: the reference leg yawed by ``protraction``."""
    leg = LEGS[_STROKE_REFERENCE_LEG]
    q0 = np.asarray(STANDING_POSE, dtype=float)
    return float(foot_in_body_frame(leg, q0 + protraction * _yaw_direction(leg))[0] - foot_in_body_frame(leg, q0)[0])


def fore_aft_joints(leg: Leg, protraction: float, straight: float = 1.0) -> np.ndarray:
    """Joint offsets per unit of stroke (``_fore_aft_joints``, solved once per leg and setting)."""
    return _fore_aft_joints(leg, protraction, straight).copy()


@functools.lru_cache(maxsize=64)
def _fore_aft_joints(leg: Leg, protraction: float, straight: float) -> np.ndarray:
    """Joint offsets (delta, alpha, beta, gamma; rad) per unit of stroke, from the standing pose.

    Straight: the foot moves along the body's x axis by ``stroke_length`` per unit, the same for
    every leg: the yaw of the leg plus the extension of its beta and gamma that keeps the foot on
    the line at the standing height (the exact inverse kinematics at a few stroke positions, fitted
    by one line, since the primitives scale one vector by the stroke; the fit stays within 7 mm of
    the line). A pure yaw (``straight=0``) moves each foot on an arc about its mount: the front
    and hind feet then travel 0.078 m sideways per stroke, which a symmetric tripod cancels but five
    legs do not (with a middle leg lost the body slid sideways by half the distance walked).
    ``straight`` between 0 and 1 blends the two joint vectors: the arc's sideways pushes of the
    outer legs help a turn (see ``GaitConfig.straight_stroke``)."""
    yaw = _yaw_direction(leg)
    arc = protraction * yaw
    if straight <= 0.0:
        return arc
    q0 = np.asarray(STANDING_POSE, dtype=float)
    f0 = foot_in_body_frame(leg, q0)
    length = stroke_length(protraction)
    basis = np.stack([yaw, [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
    strokes = np.linspace(-1.0, 1.0, _STROKE_FIT_POINTS)
    solutions = []
    x = np.zeros(3)
    h = 1e-6
    for p in strokes:
        goal = f0 + np.array([p * length, 0.0, 0.0])
        for _ in range(_NEWTON_STEPS):
            here = foot_in_body_frame(leg, q0 + x @ basis)
            jac = np.stack([(foot_in_body_frame(leg, q0 + (x + e) @ basis) - here) / h for e in np.eye(3) * h], axis=1)
            x = x - np.linalg.solve(jac, here - goal)
        solutions.append(x @ basis)
    design = np.stack([strokes, np.ones_like(strokes)], axis=1)
    slope, _intercept = np.linalg.lstsq(design, np.asarray(solutions), rcond=None)[0]
    return arc + min(1.0, straight) * (slope - arc)
