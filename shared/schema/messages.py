"""The schema of every phasmid topic: one msgspec Struct per message type.

The Struct is the type: it validates on decode (types, ranges, enums, unknown fields), it is the
JSON wire format, and ``json_schema`` turns it into the JSON Schema the recorder writes to MCAP.
Where Foxglove has a well-known schema (RawImage, PoseInFrame) the Struct uses its field layout
and ``schema_name`` gives the Foxglove name, so Foxglove shows the channel natively.

Every message published by a lockstep participant carries ``tick`` (the control tick it belongs
to) and ``stamp`` (simulation time in seconds, tick * control_dt).
"""

from __future__ import annotations

import math
from typing import Annotated, Any, ClassVar, Literal

import msgspec
from msgspec import Meta, Struct

from phasmid.shared.model.patterns import PatternName

# A run's time has a ceiling, so no stamp overflows MCAP's nanosecond times (uint64: 1.8e10 s)
# and no tick stands for more simulated time than that: 1e9 s (31 years) at a 1 ms tick.
MAX_STAMP = 1e9
MAX_TICK = 10**12
Tick = Annotated[int, Meta(ge=0, le=MAX_TICK)]
Stamp = Annotated[float, Meta(ge=0, le=MAX_STAMP)]
Unit = Annotated[float, Meta(ge=0, le=1)]
Signed = Annotated[float, Meta(ge=-1, le=1)]
LegIndex = Annotated[int, Meta(ge=0, le=5)]
Angle = Annotated[float, Meta(ge=-6.3, le=6.3)]
Finite = Annotated[float, Meta(ge=-1e9, le=1e9)]
Vec3 = Annotated[list[Finite], Meta(min_length=3, max_length=3)]
LegJoints = Annotated[list[Angle], Meta(min_length=4, max_length=4)]
Six = Meta(min_length=6, max_length=6)
ShortText = Annotated[str, Meta(max_length=256)]
Speed = Annotated[float, Meta(ge=0.1, le=1)]  # walking speed: 1 the full stance rate, 0.1 a tenth of it

Direction = Literal["forward", "backward", "left", "right", "stop"]
Phase = Literal["swing", "stance"]


class Message(Struct, kw_only=True, forbid_unknown_fields=True):
    """Base of all messages: unknown fields are errors, never silently dropped."""

    schema_name: ClassVar[str] = ""


class Stamped(Message, kw_only=True):
    """A message that belongs to one control tick."""

    tick: Tick
    stamp: Stamp


# --- Foxglove well-known layouts ---------------------------------------------------------------


class Time(Struct, forbid_unknown_fields=True):
    """Foxglove ``Time``."""

    sec: Annotated[int, Meta(ge=0, le=int(MAX_STAMP))]
    nsec: Annotated[int, Meta(ge=0, lt=1_000_000_000)]

    @classmethod
    def from_seconds(cls, t: float) -> Time:
        """Split seconds into sec and nsec."""
        ns = round(t * 1e9)
        return cls(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)


class Vector3(Struct, forbid_unknown_fields=True):
    """Foxglove ``Vector3``."""

    x: Finite
    y: Finite
    z: Finite


class Quaternion(Struct, forbid_unknown_fields=True):
    """Foxglove ``Quaternion`` (x, y, z, w)."""

    x: Finite
    y: Finite
    z: Finite
    w: Finite

    def yaw(self) -> float:
        """The heading (rad, about +z) of this orientation."""
        return math.atan2(2 * (self.w * self.z + self.x * self.y), 1 - 2 * (self.y * self.y + self.z * self.z))


class Pose(Struct, forbid_unknown_fields=True):
    """Foxglove ``Pose``."""

    position: Vector3
    orientation: Quaternion


class Duration(Struct, forbid_unknown_fields=True):
    """Foxglove ``Duration`` (0: forever, for a scene entity's lifetime)."""

    sec: int = 0
    nsec: Annotated[int, Meta(ge=0, lt=1_000_000_000)] = 0


class RGBA(Struct, forbid_unknown_fields=True):
    """Foxglove ``Color`` (0..1 per channel)."""

    r: Unit
    g: Unit
    b: Unit
    a: Unit = 1.0


# --- Foxglove 3D: transforms, scene, log (derived from the bus by the recorder and the view) ---------


class FrameTransform(Struct, kw_only=True, forbid_unknown_fields=True):
    """Foxglove ``FrameTransform``: where ``child_frame_id`` sits in ``parent_frame_id``."""

    timestamp: Time
    parent_frame_id: ShortText
    child_frame_id: ShortText
    translation: Vector3
    rotation: Quaternion


class FrameTransforms(Message, kw_only=True):
    """``viz/transforms``: every link of the robot in its parent, and the base in the world."""

    schema_name: ClassVar[str] = "foxglove.FrameTransforms"
    transforms: list[FrameTransform]


class CubePrimitive(Struct, kw_only=True, forbid_unknown_fields=True):
    """Foxglove ``CubePrimitive``: a box, ``size`` its full extents."""

    pose: Pose
    size: Vector3
    color: RGBA


class SpherePrimitive(Struct, kw_only=True, forbid_unknown_fields=True):
    """Foxglove ``SpherePrimitive``: an ellipsoid, ``size`` its diameters."""

    pose: Pose
    size: Vector3
    color: RGBA


class CylinderPrimitive(Struct, kw_only=True, forbid_unknown_fields=True):
    """Foxglove ``CylinderPrimitive``: along its local z, ``size`` (diameter, diameter, height)."""

    pose: Pose
    size: Vector3
    bottom_scale: float = 1.0
    top_scale: float = 1.0
    color: RGBA


class SceneEntity(Struct, kw_only=True, forbid_unknown_fields=True):
    """Foxglove ``SceneEntity``: primitives drawn in one frame (``frame_locked``: they move with it)."""

    timestamp: Time
    frame_id: ShortText
    id: ShortText
    lifetime: Duration = msgspec.field(default_factory=Duration)
    frame_locked: bool = False
    cubes: list[CubePrimitive] = msgspec.field(default_factory=list)
    spheres: list[SpherePrimitive] = msgspec.field(default_factory=list)
    cylinders: list[CylinderPrimitive] = msgspec.field(default_factory=list)


class SceneEntityDeletion(Struct, kw_only=True, forbid_unknown_fields=True):
    """Foxglove ``SceneEntityDeletion``: ``type`` 0 deletes the entity ``id``, 1 every entity."""

    timestamp: Time
    type: Literal[0, 1]
    id: ShortText = ""


class SceneUpdate(Message, kw_only=True):
    """``viz/robot`` and ``viz/world``: the robot's links and the world's objects as 3D primitives."""

    schema_name: ClassVar[str] = "foxglove.SceneUpdate"
    deletions: list[SceneEntityDeletion] = msgspec.field(default_factory=list)
    entities: list[SceneEntity] = msgspec.field(default_factory=list)


class Log(Message, kw_only=True):
    """``viz/log``: Foxglove ``Log``, one per ``log/*`` event (level 1 debug .. 4 error)."""

    schema_name: ClassVar[str] = "foxglove.Log"
    timestamp: Time
    level: Literal[0, 1, 2, 3, 4, 5]
    message: str
    name: ShortText
    file: ShortText = ""
    line: Annotated[int, Meta(ge=0)] = 0


# --- sim ----------------------------------------------------------------------------------------


class SimClock(Stamped, kw_only=True):
    """``sim/clock``: the tick the sim has just reached."""

    physics_dt: Annotated[float, Meta(gt=0, le=1)]
    control_dt: Annotated[float, Meta(gt=0, le=1)]
    mode: Literal["lockstep", "realtime"]
    late_inputs: Annotated[int, Meta(ge=0, le=MAX_TICK), Meta(description="realtime only: commands that missed their tick")] = 0
    behind: Annotated[float, Meta(ge=0, le=MAX_STAMP), Meta(description="realtime only: s this tick started after its schedule")] = 0.0
    camera: Annotated[bool, Meta(description="False: the sim runs physics-only (no render device), no frames will come")] = True


class JointState(Stamped, kw_only=True):
    """``sim/joints``: measured joint angles (rad), velocities (rad/s) and drive torques (N·m).

    Legs are rows 0-5 (docs/robot.md numbering); columns are delta, alpha, beta, gamma.
    """

    position: Annotated[list[LegJoints], Six]
    velocity: Annotated[list[Annotated[list[Finite], Meta(min_length=4, max_length=4)]], Six]
    effort: Annotated[list[Annotated[list[Finite], Meta(min_length=4, max_length=4)]], Six]
    target: Annotated[list[LegJoints], Six]
    head: Annotated[list[Angle], Meta(min_length=2, max_length=2)]


class FootContacts(Stamped, kw_only=True):
    """``sim/contacts``: the foot bumpers and any other contact of the robot."""

    contact: Annotated[list[bool], Six]
    force: Annotated[list[Annotated[float, Meta(ge=0, le=1e9)]], Six, Meta(description="normal force per foot (N)")]
    body_contact: Annotated[bool, Meta(description="the body box touches something")]
    touching: Annotated[list[ShortText], Meta(
        description="\"robot link:other object\" pairs, non-foot")] = msgspec.field(default_factory=list)


class BodyPose(Stamped, kw_only=True):
    """``sim/pose``: the base link in the world (Foxglove ``PoseInFrame`` plus the twist)."""

    schema_name: ClassVar[str] = "foxglove.PoseInFrame"
    timestamp: Time
    frame_id: ShortText = "world"
    pose: Pose
    linear_velocity: Vector3
    angular_velocity: Vector3


class LegAngles(Struct, forbid_unknown_fields=True):
    """One leg's four joint angles by name (rad)."""

    delta: Angle
    alpha: Angle
    beta: Angle
    gamma: Angle


class JointAngles(Stamped, kw_only=True):
    """``viz/joints``: ``sim/joints`` by leg and joint name, for plots (``viz/joints.measured[0].beta``:
    Foxglove's message paths take one index per field, so the nested lists of JointState cannot be plotted)."""

    measured: Annotated[list[LegAngles], Six]
    target: Annotated[list[LegAngles], Six]
    head_pan: Angle
    head_tilt: Angle


class ImuReading(Stamped, kw_only=True):
    """``sim/imu``: the body's inertial unit, with its noise and bias (what controllers may use
    for attitude and heading; the ground-truth ``sim/pose`` is for the experiment runner, the
    recorder and the evaluation only). Body frame; orientation from the unit's own filter."""

    frame_id: ShortText = "base"
    orientation: Quaternion
    angular_velocity: Annotated[Vector3, Meta(description="rad/s")]
    linear_acceleration: Annotated[Vector3, Meta(description="m/s^2, specific force (at rest: +9.81 up)")]


class AntennaRanges(Stamped, kw_only=True):
    """``sim/antennae``: what the head's antennae touch, as ranges along their rays (the rays:
    ``sim.antennae`` of the run's configuration; the left antenna's first, then the right's)."""

    range: Annotated[list[Annotated[float, Meta(ge=-1, le=100)]], Meta(
        max_length=64, description="m along each ray to what it touches; -1: nothing within reach")]


Heights = Annotated[list[Annotated[float, Meta(ge=-10, le=10)]], Meta(max_length=64)]
Confidences = Annotated[list[Unit], Meta(max_length=64)]


class GroundProfile(Stamped, kw_only=True):
    """``ground/profile``: the ground ahead of the front legs as the robot senses it, per side, in
    the body's levelled frame (x forward along the heading, z up, the body's centre at 0)."""

    source: ShortText = "antennae"
    x: Annotated[list[Annotated[float, Meta(ge=-10, le=10)]], Meta(max_length=64, description="m ahead, each bin's centre")]
    left: Annotated[Heights, Meta(description="m: the ground's height under each bin, left front leg's side")]
    right: Annotated[Heights, Meta(description="m: ... right front leg's side")]
    left_confidence: Annotated[Confidences, Meta(description="0: nothing sensed there, 1: sensed and even")]
    right_confidence: Confidences

    def __post_init__(self) -> None:
        """One height and confidence per bin, the bins in order ahead (a decoder rejects anything else)."""
        n = len(self.x)
        if any(len(v) != n for v in (self.left, self.right, self.left_confidence, self.right_confidence)):
            raise ValueError(f"a profile has one height and one confidence per side for each of its {n} bins")
        if any(b <= a for a, b in zip(self.x, self.x[1:], strict=False)):
            raise ValueError("a profile's bins (x) go forward: each further ahead than the one before")


class CameraImage(Stamped, kw_only=True):
    """``sim/camera``: Foxglove ``RawImage`` (rgb8, row-major, top row first)."""

    schema_name: ClassVar[str] = "foxglove.RawImage"
    timestamp: Time
    frame_id: ShortText = "head_camera"
    width: Annotated[int, Meta(gt=0, le=4096)]
    height: Annotated[int, Meta(gt=0, le=4096)]
    encoding: Literal["rgb8"] = "rgb8"
    step: Annotated[int, Meta(gt=0)]
    data: bytes


Shape = Literal["box", "cylinder", "sphere"]
Color = Annotated[list[Unit], Meta(min_length=4, max_length=4)]


class WorldObject(Struct, kw_only=True, forbid_unknown_fields=True):
    """A static object in the world. ``size``: box full extents (x, y, z); cylinder (radius,
    radius, height), upright; sphere (radius, radius, radius). ``position`` is its centre."""

    name: Annotated[str, Meta(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_\-]+$")]
    shape: Shape
    size: Annotated[list[Annotated[float, Meta(gt=0, le=100)]], Meta(min_length=3, max_length=3)]
    position: Vec3
    yaw: Annotated[Angle, Meta(description="rad about +z (heading), applied last: R = Rz(yaw) Ry(pitch) Rx(roll)")] = 0.0
    roll: Annotated[Angle, Meta(description="rad about the object's x axis, applied first")] = 0.0
    pitch: Annotated[Angle, Meta(
        description="rad about y, between roll and yaw; positive tips +x down (a ramp rising along +x: negative)")] = 0.0
    color: Color = msgspec.field(default_factory=lambda: [0.5, 0.5, 0.5, 1.0])


class WorldState(Stamped, kw_only=True):
    """``sim/world``: the world's description, sent at tick 0 and whenever it changes."""

    ground_friction: Annotated[float, Meta(gt=0)]
    objects: list[WorldObject]
    reason: ShortText = "start"


class WorldRequest(Message, kw_only=True):
    """Payload of a query to ``sim/world``: change or list the world."""

    op: Literal["list", "add", "remove", "reset"]
    object: WorldObject | None = None
    name: ShortText = ""


class WorldReply(Message, kw_only=True):
    """Answer to a ``WorldRequest``."""

    ok: bool
    error: ShortText = ""
    objects: list[WorldObject] = msgspec.field(default_factory=list)


# --- legs ---------------------------------------------------------------------------------------


class LegCommand(Stamped, kw_only=True):
    """``legs/<i>/command``: joint targets (rad) of one leg, decoded from its motor primitives."""

    leg: LegIndex
    q: LegJoints
    walking: Annotated[bool, Meta(description="False: the legs hold the standing pose")] = False
    primitive: Literal["swing", "stance", "none"] = "none"


class BehaviourTrace(Struct, forbid_unknown_fields=True):
    """Motivation, activity and reflection of one behaviour (docs/behaviours.md)."""

    motivation: Unit
    activity: Unit
    reflection: Unit


class LegBehaviour(Stamped, kw_only=True):
    """``legs/<i>/behaviour``: the leg-local behaviours and the input u of the active primitive."""

    leg: LegIndex
    swing: BehaviourTrace
    stance: BehaviourTrace
    phase: Phase
    u: Unit
    step_width: Signed = 1.0
    walking: bool = False
    contact: bool = False
    foot: Annotated[Vec3, Meta(description="body frame (m)")] = msgspec.field(default_factory=lambda: [0.0, 0.0, 0.0])
    stroke: Annotated[float, Meta(ge=-1.5, le=1.5), Meta(
        description="where the foot is along its stroke, sensed (forward kinematics of the measured joints), in units of the step width: "
                    "+1 its front end (AEP), -1 its rear end")] = 0.0
    disabled: Annotated[bool, Meta(description="held lifted (--disable-leg): out of the gait")] = False
    pep: Annotated[float, Meta(ge=-10, le=1), Meta(description="Cruse: where this leg's stance may end (its own rules)")] = -1.0
    elevate: Annotated[Signed, Meta(description="the swing's extra lift input: + the elevator reflex after meeting an obstacle "
                                                "(units of gait.elevator_lift), - the search for the ground below the swing's end "
                                                "(units of gait.search_depth)")] = 0.0
    height: Annotated[float, Meta(ge=-1.2, le=1.2), Meta(
        description="posture height from the posture behaviours (lift units, 0.12 m: + the leg shorter, - extended), "
                    "with a swing's anticipated footing (posture.footing), in the lift input of both primitives; "
                    "within the motor network's lift range")] = 0.0
    posture: Annotated[dict[str, BehaviourTrace], Meta(
        description="the posture behaviours (body_height, levelling, load) as this leg's node rates them")] = msgspec.field(
        default_factory=dict)
    missed_steps: Annotated[int, Meta(ge=0, le=MAX_TICK), Meta(
        description="swings since the start whose search for the ground ended without contact")] = 0
    centre: Annotated[float, Meta(ge=-1, le=1), Meta(
        description="where the stroke is centred, stroke units from the standing pose's foot (+ forward): the legs beside a lost leg step "
                    "towards the gap (services/legs/local/posture.py); ``stroke`` is relative to it")] = 0.0


class PopulationActivity(Struct, forbid_unknown_fields=True):
    """Spiking activity of one neuron population over one tick."""

    name: ShortText
    rate: Annotated[float, Meta(ge=0, le=1e9), Meta(description="mean firing rate (Hz)")]
    counts: Annotated[list[Annotated[int, Meta(ge=0)]] | None, Meta(description="per-neuron spike counts (behind a switch)")] = None


class LegSpikes(Stamped, kw_only=True):
    """``legs/<i>/spikes``: population activity of the leg's motor primitives."""

    leg: LegIndex
    populations: list[PopulationActivity]


# --- patterns and control ------------------------------------------------------------------------


class LegMotivation(Struct, forbid_unknown_fields=True):
    """What a pattern asks of one leg."""

    swing: Unit
    stance: Unit
    step_width: Annotated[Signed, Meta(description="fore-aft amplitude; negative = min and max swapped (backwards)")]


class PatternMotivation(Stamped, kw_only=True):
    """``patterns/motivation``: motivation per leg from the active pattern."""

    walking: bool
    direction: Direction
    pattern: PatternName
    speed: Speed = 1.0
    legs: Annotated[list[LegMotivation], Six]


class PatternState(Stamped, kw_only=True):
    """``patterns/state``: the patterns as complementary behaviours."""

    active: PatternName | None
    walking: bool
    patterns: dict[PatternName, BehaviourTrace]


class ControlCommand(Message, kw_only=True):
    """``control/cmd/<source>``: a desired motion. Tiny on purpose: ``{"direction": "left"}``."""

    direction: Direction = "stop"
    pattern: PatternName | None = None
    speed: Speed = 1.0
    turn: Annotated[Unit, Meta(description="how strongly left/right turn: 1 on the spot, smaller for an arc")] = 1.0
    hold: Annotated[Annotated[float, Meta(gt=0, le=86400)] | None, Meta(description="seconds the command stays valid")] = None
    release: Annotated[bool, Meta(description="\"nothing from me now\": the source gives up control (it still ticks in lockstep)")] = False
    tick: Tick | None = None
    stamp: Stamp | None = None


class Drive(Stamped, kw_only=True):
    """``control/drive``: the resolved command and the source that won."""

    direction: Direction
    pattern: PatternName
    speed: Speed = 1.0
    turn: Unit = 1.0
    source: ShortText = "none"


# --- braitenberg, experiment, log ------------------------------------------------------------------


class BraitenbergNeurons(Stamped, kw_only=True):
    """``braitenberg/neurons``: the 8 neurons and their camera inputs."""

    rate: Annotated[list[Annotated[float, Meta(ge=0, le=1e9)]], Meta(min_length=8, max_length=8)]
    v: Annotated[list[Finite], Meta(min_length=8, max_length=8), Meta(description="membrane potential (mV)")]
    spikes: Annotated[list[Annotated[int, Meta(ge=0)]], Meta(min_length=8, max_length=8)]
    red_left: Unit
    red_right: Unit
    non_red: Unit
    forward: Finite
    turn: Finite


class ExperimentEvent(Stamped, kw_only=True):
    """``experiment/events``: a step of the experiment's schedule, or its verdict."""

    event: ShortText
    detail: dict[str, Any] = msgspec.field(default_factory=dict)


class RunEnd(Stamped, kw_only=True):
    """``experiment/end``: the experiment has its verdict; the run ends after ``end_tick``.

    Published once, when the schedule's last step fires, ``Experiment.end_after`` ahead: the sim
    of a run with a fixed number of ticks stops after that tick instead of its last one."""

    end_tick: Tick
    reason: ShortText = ""


class LogEvent(Message, kw_only=True):
    """``log/<process>``: something a user must see (rejected input, stall, restart, warning)."""

    process: ShortText
    level: Literal["debug", "info", "warning", "error"]
    node: Annotated[ShortText, Meta(description="the node of the process that logged it (\"\": the process itself)")] = ""
    event: ShortText
    message: Annotated[str, Meta(max_length=4096)]
    key: ShortText = ""
    path: ShortText = ""
    value: Annotated[str, Meta(max_length=512)] = ""
    tick: Tick | None = None
    wall: Annotated[float, Meta(ge=0, le=1e11), Meta(description="unix time (log events are not part of the deterministic payloads)")] = 0.0


class UnlistedSample(Message, kw_only=True):
    """``recording/unlisted``: in a recording, a sample on a key of no topic, or on a key past
    its topic's limit of keys (``recorder.max_keys_per_topic``), with the key it came on. Made-up
    keys go here, so a sender cannot give the recording one channel per key."""

    key: Annotated[str, Meta(max_length=4096)]
    data: Annotated[msgspec.Raw, Meta(description="the payload as it came (JSON)")]


class Bundle(Message, kw_only=True):
    """``bundle/<process>/<node>[/<node>...]``: a process's per-tick messages that were ready
    together, of the nodes its key names, sent as one sample (docs/architecture.md, Bundles);
    ``tick`` is the newest of the items' ticks (each item carries its own). ``items`` maps each topic suffix (``legs/0/command``)
    to that message's own JSON, kept byte for byte: receivers decode the items they consume with
    the item's own type, and the recorder writes each one on its own channel."""

    tick: Tick
    items: dict[ShortText, msgspec.Raw]


def schema_name(t: type[Message]) -> str:
    """The MCAP schema name: the Foxglove well-known name where one applies, else phasmid.<Type>."""
    return t.schema_name or f"phasmid.{t.__name__}"


def _inline_refs(node: Any, defs: dict[str, Any]) -> Any:
    if isinstance(node, dict):
        if "$ref" in node:  # the definition in its place, with what stands beside the ref (a description)
            name = node["$ref"].rsplit("/", 1)[-1]
            beside = {k: v for k, v in node.items() if k != "$ref"}
            return {**_inline_refs(defs[name], defs), **beside}
        return {k: _inline_refs(v, defs) for k, v in node.items()}
    if isinstance(node, list):
        return [_inline_refs(v, defs) for v in node]
    return node


def json_schema(t: type[Message]) -> dict[str, Any]:
    """JSON Schema of a message type with ``$defs`` inlined (Foxglove wants a top-level object)."""
    raw = msgspec.json.schema(t)
    defs = raw.get("$defs", {})
    schema = _inline_refs({k: v for k, v in raw.items() if k != "$defs"}, defs)
    schema.setdefault("type", "object")
    return schema
