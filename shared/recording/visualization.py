"""The robot and its world for Foxglove's 3D panel: transforms, scene primitives and log lines.

Both the recorder (into every recording) and ``phasmid view`` (live) derive the same ``viz/*``
messages from the bus, with the functions here:

- ``UrdfModel.parse`` reads the URDF the sim serves on ``sim/urdf``: each joint's parent, child,
  fixed origin and axis, and each link's visual shapes with their colours.
- ``link_transforms`` turns one tick's measured joint angles (``sim/joints``) and the base pose
  (``sim/pose``) into a ``foxglove.FrameTransforms``: world -> base, then every joint's child link
  in its parent, plus the camera's optical frame.
- ``robot_scene`` draws each link's visuals as primitives locked to the link's frame, so the robot
  appears from the transforms alone; ``world_scene`` draws ``sim/world``'s objects.
- ``foxglove_log`` turns a ``log/*`` event into a ``foxglove.Log``.

``TickPairing`` joins ``sim/joints`` and ``sim/pose`` of the same tick, whichever comes first.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from typing import Any, Final

import numpy as np

from phasmid.shared.schema import messages as m
from phasmid.shared.world import robot as R
from phasmid.shared.world.geometry import rpy_matrix, rpy_quaternion

WORLD_FRAME: Final = "world"
CAMERA_FRAME: Final = "head_camera"  # CameraImage.frame_id
CAMERA_PARENT: Final = "head_tilt"
# Foxglove (as ROS) expects an image's frame to be optical: z ahead, x right, y down. The camera
# link looks along +x with z up, so the optical frame is that link turned by this rotation.
_OPTICAL: Final = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
STATE_ORDER: Final = tuple(R.all_joint_names())  # the URDF joint names in sim/joints' order: legs, then head
PAIRING_WINDOW: Final = 8  # ticks a half-received pair is kept waiting for its other half


def quaternions(r: np.ndarray) -> np.ndarray:
    """(x, y, z, w) unit quaternions of rotation matrices, shape (n, 3, 3) -> (n, 4).

    Shepperd's method: each matrix is converted from the largest of w, x, y, z (from the trace
    or a diagonal element), so half-turns, where w is about 0, keep their axis."""
    r = np.asarray(r, dtype=float).reshape(-1, 3, 3)
    m00, m11, m22 = r[:, 0, 0], r[:, 1, 1], r[:, 2, 2]
    d21, d02, d10 = r[:, 2, 1] - r[:, 1, 2], r[:, 0, 2] - r[:, 2, 0], r[:, 1, 0] - r[:, 0, 1]
    s21, s02, s10 = r[:, 2, 1] + r[:, 1, 2], r[:, 0, 2] + r[:, 2, 0], r[:, 1, 0] + r[:, 0, 1]
    # 4 q_i^2 for i = w, x, y, z; each row picks its largest
    squares = np.stack([1 + m00 + m11 + m22, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22], axis=1)
    pick = np.argmax(squares, axis=1)
    big = np.sqrt(np.maximum(squares[np.arange(len(r)), pick], 1e-300))  # 2 |q_pick|
    # columns (x, y, z, w) in units of 1/(2 big) for each choice of the largest component
    cand = np.stack([
        np.stack([d21, d02, d10, big * big], axis=1),          # w largest
        np.stack([big * big, s10, s02, d21], axis=1),          # x largest
        np.stack([s10, big * big, s21, d02], axis=1),          # y largest
        np.stack([s02, s21, big * big, d10], axis=1),          # z largest
    ], axis=1)
    q = cand[np.arange(len(r)), pick] / (2 * big)[:, None]
    q = q * np.where(q[:, 3:4] < 0, -1.0, 1.0)  # w >= 0: one of the two equal quaternions, always the same
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _numbers(text: str | None, default: tuple[float, ...]) -> tuple[float, ...]:
    """A URDF attribute's numbers; ValueError unless there are as many as in ``default``."""
    if not text:
        return default
    try:
        values = tuple(float(v) for v in text.split())
    except ValueError as e:
        raise ValueError(f"the URDF has a non-number in {text!r}") from e
    if len(values) != len(default):
        raise ValueError(f"the URDF gives {len(values)} numbers in {text!r} where {len(default)} belong")
    return values


@dataclass(frozen=True)
class UrdfJoint:
    """A joint: its child link sits at ``origin`` in the parent, turned about ``axis`` by the angle."""

    name: str
    kind: str  # "revolute", "continuous" or "fixed"
    parent: str
    child: str
    xyz: tuple[float, float, float]
    rotation: np.ndarray  # origin rotation (3, 3)
    axis: tuple[float, float, float]


@dataclass(frozen=True)
class UrdfVisual:
    """One visual shape of a link, in the link's frame."""

    link: str
    shape: str  # "box", "cylinder" or "sphere"
    size: tuple[float, float, float]  # Foxglove size: box extents; cylinder (d, d, length); sphere (d, d, d)
    xyz: tuple[float, float, float]
    orientation: tuple[float, float, float, float]  # (x, y, z, w)
    color: tuple[float, float, float, float]


@dataclass
class UrdfModel:
    """The kinematic tree and visuals of a URDF, ready to compute one tick's transforms fast."""

    name: str
    root: str
    joints: list[UrdfJoint]
    visuals: list[UrdfVisual]
    _q_origin: np.ndarray = field(init=False, repr=False)
    _axis: np.ndarray = field(init=False, repr=False)
    _moving: np.ndarray = field(init=False, repr=False)
    _state_index: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        # Per joint: the origin's rotation as a quaternion and the unit axis; a joint's child then
        # sits at q_origin * (axis sin(a/2), cos(a/2)): no matrices per tick.
        origins = np.stack([j.rotation for j in self.joints]) if self.joints else np.zeros((0, 3, 3))
        self._q_origin = quaternions(origins)
        axes = np.array([j.axis for j in self.joints], dtype=float).reshape(-1, 3)
        self._axis = axes / np.maximum(np.linalg.norm(axes, axis=1, keepdims=True), 1e-12)
        self._moving = np.array([j.kind != "fixed" for j in self.joints], dtype=bool)
        order = {name: i for i, name in enumerate(STATE_ORDER)}
        self._state_index = np.array([order.get(j.name, -1) for j in self.joints], dtype=int)

    @classmethod
    def parse(cls, text: str) -> UrdfModel:
        """Read a URDF document; ValueError naming what is wrong when it is not one."""
        try:
            doc = ET.fromstring(text)
        except ET.ParseError as e:
            raise ValueError(f"the URDF is not XML: {e}") from e
        if doc.tag != "robot":
            raise ValueError(f"the URDF's root element is <{doc.tag}>, not <robot>")
        colors = {mat.get("name", ""): _numbers(c.get("rgba"), (0.7, 0.7, 0.7, 1.0))
                  for mat in doc.findall("material") if (c := mat.find("color")) is not None}
        joints = []
        for j in doc.findall("joint"):
            parent, child, origin = j.find("parent"), j.find("child"), j.find("origin")
            if parent is None or child is None:
                raise ValueError(f"URDF joint {j.get('name')!r} lacks its parent or child link")
            axis = j.find("axis")
            joints.append(UrdfJoint(
                name=j.get("name", ""), kind=j.get("type", "fixed"), parent=parent.get("link", ""),
                child=child.get("link", ""),
                xyz=_numbers(origin.get("xyz") if origin is not None else None, (0.0, 0.0, 0.0)),  # type: ignore[arg-type]
                rotation=rpy_matrix(*_numbers(origin.get("rpy") if origin is not None else None, (0.0, 0.0, 0.0))),
                axis=_numbers(axis.get("xyz") if axis is not None else None, (1.0, 0.0, 0.0)),  # type: ignore[arg-type]
            ))
        children = {j.child for j in joints}
        links = [link.get("name", "") for link in doc.findall("link")]
        roots = [n for n in links if n not in children]
        if len(roots) != 1:
            raise ValueError(f"the URDF must have one root link, it has {roots}")
        visuals = [v for link in doc.findall("link") for v in _link_visuals(link, colors)]
        return cls(name=doc.get("name", "robot"), root=roots[0], joints=joints, visuals=visuals)

    def link_quaternions(self, state: np.ndarray) -> np.ndarray:
        """Each joint's child orientation in its parent, (n, 4) as (x, y, z, w), for the joint
        angles ``state`` in ``STATE_ORDER`` (a joint not in it, or fixed, stays at its origin)."""
        q = np.where(self._state_index >= 0, state[self._state_index], 0.0) * self._moving
        half = q / 2
        s, c = np.sin(half), np.cos(half)
        bx, by, bz, bw = self._axis[:, 0] * s, self._axis[:, 1] * s, self._axis[:, 2] * s, c
        ax, ay, az, aw = self._q_origin.T
        return np.stack([aw * bx + ax * bw + ay * bz - az * by,
                         aw * by - ax * bz + ay * bw + az * bx,
                         aw * bz + ax * by - ay * bx + az * bw,
                         aw * bw - ax * bx - ay * by - az * bz], axis=1)


def _link_visuals(link: ET.Element, colors: dict[str, tuple[float, ...]]) -> list[UrdfVisual]:
    out = []
    for vis in link.findall("visual"):
        geom = vis.find("geometry")
        if geom is None or len(geom) == 0:
            continue
        shape = geom[0]
        if shape.tag == "box":
            size = _numbers(shape.get("size"), (0.1, 0.1, 0.1))
        elif shape.tag == "cylinder":
            d, length = 2 * float(shape.get("radius", "0.05")), float(shape.get("length", "0.1"))
            size = (d, d, length)
        elif shape.tag == "sphere":
            d = 2 * float(shape.get("radius", "0.05"))
            size = (d, d, d)
        else:  # meshes are not drawn: the scene holds primitives only
            continue
        origin = vis.find("origin")
        rot = rpy_matrix(*_numbers(origin.get("rpy") if origin is not None else None, (0.0, 0.0, 0.0)))
        mat = vis.find("material")
        rgba = (0.7, 0.7, 0.7, 1.0)
        if mat is not None:
            inline = mat.find("color")
            rgba = _numbers(inline.get("rgba"), rgba) if inline is not None else colors.get(mat.get("name", ""), rgba)
        out.append(UrdfVisual(
            link=link.get("name", ""), shape=shape.tag, size=tuple(size),  # type: ignore[arg-type]
            xyz=_numbers(origin.get("xyz") if origin is not None else None, (0.0, 0.0, 0.0)),  # type: ignore[arg-type]
            orientation=tuple(float(v) for v in quaternions(rot)[0]),  # type: ignore[arg-type]
            color=tuple(rgba),  # type: ignore[arg-type]
        ))
    return out


def joint_state_vector(joints: m.JointState) -> np.ndarray:
    """The measured angles of a ``sim/joints`` message in ``STATE_ORDER``."""
    return np.array([a for row in joints.position for a in row] + list(joints.head))


def named_angles(joints: m.JointState) -> m.JointAngles:
    """``sim/joints`` by leg and joint name (``viz/joints``, for plots)."""
    return m.JointAngles(tick=joints.tick, stamp=joints.stamp,
                         measured=[m.LegAngles(*row) for row in joints.position],
                         target=[m.LegAngles(*row) for row in joints.target],
                         head_pan=joints.head[0], head_tilt=joints.head[1])


def _standing_joints() -> m.JointState:
    zero = [[0.0] * R.JOINTS_PER_LEG for _ in R.LEGS]
    return m.JointState(tick=0, stamp=0.0, position=R.standing_targets(), velocity=zero, effort=zero,
                        target=R.standing_targets(), head=[0.0, 0.0])


def _stamp_of(t: float) -> m.Time:
    return m.Time.from_seconds(max(0.0, t))


def link_transforms(model: UrdfModel, joints: m.JointState, pose: m.BodyPose | None) -> m.FrameTransforms:
    """One tick's ``foxglove.FrameTransforms``: the base in the world (when the pose is known),
    every URDF joint's child link in its parent, and the camera's optical frame."""
    stamp = _stamp_of(joints.stamp)
    out: list[m.FrameTransform] = []
    if pose is not None:
        p, o = pose.pose.position, pose.pose.orientation
        out.append(m.FrameTransform(timestamp=stamp, parent_frame_id=pose.frame_id or WORLD_FRAME,
                                    child_frame_id=model.root, translation=m.Vector3(x=p.x, y=p.y, z=p.z),
                                    rotation=m.Quaternion(x=o.x, y=o.y, z=o.z, w=o.w)))
    quats = model.link_quaternions(joint_state_vector(joints))
    for j, q in zip(model.joints, quats.tolist(), strict=True):
        out.append(m.FrameTransform(timestamp=stamp, parent_frame_id=j.parent, child_frame_id=j.child,
                                    translation=m.Vector3(x=j.xyz[0], y=j.xyz[1], z=j.xyz[2]),
                                    rotation=m.Quaternion(x=q[0], y=q[1], z=q[2], w=q[3])))
    if any(j.child == CAMERA_PARENT for j in model.joints):
        q = _CAMERA_QUATERNION
        c = R.CAMERA_OFFSET
        out.append(m.FrameTransform(timestamp=stamp, parent_frame_id=CAMERA_PARENT, child_frame_id=CAMERA_FRAME,
                                    translation=m.Vector3(x=c[0], y=c[1], z=c[2]),
                                    rotation=m.Quaternion(x=q[0], y=q[1], z=q[2], w=q[3])))
    return m.FrameTransforms(transforms=out)


_CAMERA_QUATERNION: Final = tuple(float(v) for v in quaternions(_OPTICAL)[0])


def _pose(xyz: tuple[float, float, float] | list[float], q: tuple[float, float, float, float]) -> m.Pose:
    return m.Pose(position=m.Vector3(x=xyz[0], y=xyz[1], z=xyz[2]),
                  orientation=m.Quaternion(x=q[0], y=q[1], z=q[2], w=q[3]))


def _primitives(entity: m.SceneEntity, shape: str, pose: m.Pose, size: tuple[float, float, float],
                rgba: tuple[float, float, float, float] | list[float]) -> None:
    color = m.RGBA(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])
    v = m.Vector3(x=size[0], y=size[1], z=size[2])
    if shape == "box":
        entity.cubes.append(m.CubePrimitive(pose=pose, size=v, color=color))
    elif shape == "cylinder":
        entity.cylinders.append(m.CylinderPrimitive(pose=pose, size=v, color=color))
    else:
        entity.spheres.append(m.SpherePrimitive(pose=pose, size=v, color=color))


def robot_scene(model: UrdfModel, stamp: float) -> m.SceneUpdate:
    """The robot's visuals: one entity per link, locked to the link's frame."""
    t = _stamp_of(stamp)
    entities: dict[str, m.SceneEntity] = {}
    for v in model.visuals:
        e = entities.setdefault(v.link, m.SceneEntity(timestamp=t, frame_id=v.link, id=f"{model.name}/{v.link}",
                                                      frame_locked=True))
        _primitives(e, v.shape, _pose(v.xyz, v.orientation), v.size, v.color)
    return m.SceneUpdate(entities=list(entities.values()))


def world_scene(world: m.WorldState) -> m.SceneUpdate:
    """The world's objects in the world frame; replaces whatever the previous update showed."""
    t = _stamp_of(world.stamp)
    entities = []
    for obj in world.objects:
        e = m.SceneEntity(timestamp=t, frame_id=WORLD_FRAME, id=f"world/{obj.name}")
        w, x, y, z = rpy_quaternion(obj.roll, obj.pitch, obj.yaw)
        q = (x, y, z, w)  # Foxglove's order
        if obj.shape == "box":
            size = (obj.size[0], obj.size[1], obj.size[2])
        elif obj.shape == "cylinder":
            size = (2 * obj.size[0], 2 * obj.size[1], obj.size[2])
        else:
            size = (2 * obj.size[0], 2 * obj.size[1], 2 * obj.size[2])
        _primitives(e, obj.shape, _pose(obj.position, q), size, obj.color)
        entities.append(e)
    return m.SceneUpdate(deletions=[m.SceneEntityDeletion(timestamp=t, type=1)], entities=entities)


_LOG_LEVELS: Final = {"debug": 1, "info": 2, "warning": 3, "error": 4}


def foxglove_log(event: m.LogEvent, sim_stamp: float | None = None) -> m.Log:
    """A ``log/*`` event as a Foxglove log line (stamped in sim time when known, like the rest)."""
    text = event.message if not event.key else f"{event.message} (key {event.key})"
    when = sim_stamp if sim_stamp is not None else event.wall
    return m.Log(timestamp=_stamp_of(when), level=_LOG_LEVELS[event.level], message=f"{event.event}: {text}",
                 name=event.process)


class TickPairing:
    """Joins the ``sim/joints`` and ``sim/pose`` of one tick, whichever arrives first."""

    def __init__(self) -> None:
        self._joints: dict[int, m.JointState] = {}
        self._poses: dict[int, m.BodyPose] = {}

    def _forget_old(self, tick: int) -> None:
        for d in (self._joints, self._poses):
            for t in [t for t in d if t < tick - PAIRING_WINDOW]:
                del d[t]
            while len(d) > 2 * PAIRING_WINDOW:  # ticks that keep decreasing are never "old": the first in go
                del d[next(iter(d))]

    def _offer(self, msg: Any, mine: dict[int, Any], theirs: dict[int, Any]) -> Any | None:
        """Keep ``msg`` until its tick's other half comes; that half when it is already here."""
        other = theirs.pop(msg.tick, None)
        if other is None:
            mine[msg.tick] = msg
            self._forget_old(msg.tick)
        return other

    def joints(self, msg: m.JointState) -> tuple[m.JointState, m.BodyPose] | None:
        """Offer a joints message; the pair when that tick's pose is already here."""
        pose = self._offer(msg, self._joints, self._poses)
        return None if pose is None else (msg, pose)

    def pose(self, msg: m.BodyPose) -> tuple[m.JointState, m.BodyPose] | None:
        """Offer a pose message; the pair when that tick's joints are already here."""
        joints = self._offer(msg, self._poses, self._joints)
        return None if joints is None else (joints, msg)


class SceneDeriver:
    """Turns bus messages into the ``viz/*`` messages, for the recorder and the view alike.

    ``offer(suffix, message)`` takes a decoded message of any topic and returns the derived
    (suffix, message) pairs it completes: ``viz/transforms`` once a tick's joints and pose are both
    in, ``viz/joints`` per ``sim/joints``, ``viz/world`` per ``sim/world``, ``viz/log`` per
    ``log/*``. ``set_urdf`` (re)reads the
    robot and returns its ``viz/robot`` scene.
    """

    def __init__(self, urdf_text: str, every: int = 1) -> None:
        """``every``: derive the per-tick channels (transforms, joints) on every n-th tick only."""
        self.every = max(1, every)
        self.urdf_text = ""
        self.model: UrdfModel | None = None
        self.pairing = TickPairing()
        self.stamp = 0.0  # the newest sim time seen: log lines are stamped with it
        self.set_urdf(urdf_text)

    def set_urdf(self, urdf_text: str) -> list[tuple[str, m.Message]]:
        """Use this URDF from now on; [] when it is the one in use already."""
        if urdf_text == self.urdf_text:
            return []
        model = UrdfModel.parse(urdf_text)  # ValueError: the model in use stays
        scene = robot_scene(model, self.stamp)
        link_transforms(model, _standing_joints(), None)  # a model that parses but cannot be posed fails here
        self.model, self.urdf_text = model, urdf_text
        return [("viz/robot", scene)]

    def note_stamp(self, stamp: float) -> None:
        """The newest sim time seen, from a ``sim/joints`` whose derivation comes later."""
        self.stamp = max(self.stamp, stamp)

    def robot(self) -> m.SceneUpdate:
        """The robot's scene now (the view re-sends it to clients that join later)."""
        assert self.model is not None
        return robot_scene(self.model, self.stamp)

    def offer(self, suffix: str, msg: object) -> list[tuple[str, m.Message]]:
        """The derived messages this one completes (often none)."""
        derived: list[tuple[str, m.Message]] = []
        if isinstance(msg, m.JointState):
            self.stamp = max(self.stamp, msg.stamp)
            if msg.tick % self.every:
                return []
            derived.append(("viz/joints", named_angles(msg)))
            pair = self.pairing.joints(msg)
        elif isinstance(msg, m.BodyPose):
            if msg.tick % self.every:
                return []
            pair = self.pairing.pose(msg)
        elif isinstance(msg, m.WorldState):
            return [("viz/world", world_scene(msg))]
        elif isinstance(msg, m.LogEvent):
            return [("viz/log", foxglove_log(msg, self.stamp))]
        else:
            return []
        if pair is not None and self.model is not None:
            derived.append(("viz/transforms", link_transforms(self.model, pair[0], pair[1])))
        return derived
