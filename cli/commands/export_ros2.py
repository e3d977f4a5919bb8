"""``phasmid export RECORDING --ros2 OUT``: a phasmid recording as a rosbag2 folder (docs/ros2-export.md).

The bag is written by rosbags: MCAP storage, CDR serialization, the ROS 2 message definitions
stored in the file (schema encoding ``ros2msg``) and a ``metadata.yaml``, so ``ros2 bag``,
rosbags, PlotJuggler, rqt and Foxglove open it without phasmid. Topics with a standard ROS 2
message (joints, IMU, camera, pose, transforms, clock, log) are converted to it; every other
channel goes out as ``std_msgs/msg/String`` holding the message's recorded JSON. Each recorded
message becomes exactly one message on each of its channel's ROS topics, so per-topic counts
equal the recording's per-channel counts.

rosbags is imported when a conversion is built (``Ros2Messages()``), not with this module, so a
missing package is one line from ``main_export``, as ``phasmid layout`` does for foxglove-sdk.
"""

from __future__ import annotations

import argparse
import math
import re
import shutil
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Final

import msgspec
import numpy as np

from phasmid.shared.schema import messages as m
from phasmid.shared.schema.keys import ROOT
from phasmid.shared.schema.topics import topic_for
from phasmid.shared.world import robot as R

from ..options import command, one_recording

if TYPE_CHECKING:
    from phasmid.evaluation.reader import Channel

# rosbag2 metadata version: 8 keeps each topic's offered QoS as one YAML string, the form
# Humble's ``ros2 bag`` parses; version 9 (Jazzy on) made it a list, which Humble cannot read,
# and every later rosbag2 still reads version 8.
BAG_VERSION: Final = 8
URDF_ATTACHMENT: Final = "robot.urdf"  # what the recorder attaches (services/recorder)
NS_PER_S: Final = 1_000_000_000

# ROS 2 message types used
CLOCK: Final = "rosgraph_msgs/msg/Clock"
JOINT_STATE: Final = "sensor_msgs/msg/JointState"
IMU: Final = "sensor_msgs/msg/Imu"
IMAGE: Final = "sensor_msgs/msg/Image"
POSE: Final = "geometry_msgs/msg/PoseStamped"
TWIST: Final = "geometry_msgs/msg/TwistStamped"
TF: Final = "tf2_msgs/msg/TFMessage"
LOG: Final = "rcl_interfaces/msg/Log"
STRING: Final = "std_msgs/msg/String"

# Foxglove Log levels (0 unknown, 1 debug .. 5 fatal) as rcl_interfaces/msg/Log levels (10 .. 50);
# "unknown" has no ROS level, INFO is the neutral one.
ROS_LOG_LEVELS: Final = {0: 20, 1: 10, 2: 20, 3: 30, 4: 40, 5: 50}

UNKNOWN_COVARIANCE: Final = np.zeros(9)  # sensor_msgs/msg/Imu: all zeros means "covariance unknown"
JOINT_NAMES: Final = tuple(R.all_joint_names())  # sim/joints order: 24 leg joints leg-major, then the head
LEG_JOINT_NAMES: Final = JOINT_NAMES[:R.LEG_COUNT * R.JOINTS_PER_LEG]
HEAD_JOINTS: Final = len(JOINT_NAMES) - len(LEG_JOINT_NAMES)
# sim/joints has no head velocity or effort: NaN says "not measured" while keeping the three
# arrays of equal length, as sensor_msgs/msg/JointState asks (equal lengths, or empty)
HEAD_UNKNOWN: Final = [math.nan] * HEAD_JOINTS


# what Recording opens: a file, a run folder, a base with its segments, or the segment files of one run
RecordingPath = str | Path | Sequence[str | Path]


class ExportError(Exception):
    """The export cannot be done (the message says why, in one line)."""


# --- topic names ---------------------------------------------------------------------------------

_NOT_NAME_CHAR = re.compile(r"[^A-Za-z0-9_]+")
_UNDERSCORES = re.compile(r"__+")


def _ros_token(chunk: str, parent: str) -> str:
    token = _UNDERSCORES.sub("_", _NOT_NAME_CHAR.sub("_", chunk)).strip("_")
    if token[:1].isdigit():  # a ROS name token may not start with a digit: legs/0 -> legs/leg_0
        # (a parent that is only "s" leaves nothing: "n", for number, then)
        token = f"{parent.removesuffix('s') or 'n'}_{token}"
    return token


def ros_topic_name(suffix: str, robot: str) -> str:
    """The ROS 2 topic of a phasmid key suffix: ``/phasmid/<robot>/<suffix>`` with each chunk made a
    valid ROS name token (other characters than letters, digits and ``_`` become ``_``, repeated
    and outer ``_`` go; a chunk that starts with a digit gets its parent chunk, singular, as a
    prefix: ``legs/0/command`` -> ``/phasmid/lauron/legs/leg_0/command``); empty chunks are dropped."""
    tokens: list[str] = []
    for chunk in [ROOT, robot, *suffix.split("/")]:
        token = _ros_token(chunk, tokens[-1] if tokens else "")
        if token:
            tokens.append(token)
    return "/" + "/".join(tokens)


# --- conversions ---------------------------------------------------------------------------------


class Ros2Messages:
    """The ROS 2 message classes of a rosbags typestore, and the conversion of each phasmid message
    with a standard ROS 2 counterpart into it. Header stamps are the messages' sim time."""

    def __init__(self) -> None:
        from rosbags.typesys import Stores, get_typestore

        # Humble's definitions: the types used here are the same in Iron, Jazzy and Kilted (so are
        # their type hashes), and Humble is the oldest release still in use
        self.typestore = get_typestore(Stores.ROS2_HUMBLE)
        t = self.typestore.types
        self.Time = t["builtin_interfaces/msg/Time"]
        self.Header = t["std_msgs/msg/Header"]
        self.Vector3 = t["geometry_msgs/msg/Vector3"]
        self.Point = t["geometry_msgs/msg/Point"]
        self.Quaternion = t["geometry_msgs/msg/Quaternion"]
        self.Pose = t["geometry_msgs/msg/Pose"]
        self.Twist = t["geometry_msgs/msg/Twist"]
        self.Transform = t["geometry_msgs/msg/Transform"]
        self.TransformStamped = t["geometry_msgs/msg/TransformStamped"]
        self.classes = {name: t[name] for name in (CLOCK, JOINT_STATE, IMU, IMAGE, POSE, TWIST, TF, LOG, STRING)}

    def serialize(self, message: object, msgtype: str) -> memoryview:
        """CDR bytes of a ROS 2 message (rosbags' serializer)."""
        return self.typestore.serialize_cdr(message, msgtype)

    def deserialize(self, data: bytes | memoryview, msgtype: str) -> Any:
        """A ROS 2 message from its CDR bytes."""
        return self.typestore.deserialize_cdr(data, msgtype)

    # building blocks

    def stamp(self, seconds: float) -> Any:
        """``builtin_interfaces/msg/Time`` of sim seconds."""
        ns = round(seconds * NS_PER_S)
        return self.Time(sec=ns // NS_PER_S, nanosec=ns % NS_PER_S)

    def time(self, t: m.Time) -> Any:
        """``builtin_interfaces/msg/Time`` of a Foxglove time."""
        return self.Time(sec=t.sec, nanosec=t.nsec)

    def header(self, seconds: float, frame_id: str = "") -> Any:
        return self.Header(stamp=self.stamp(seconds), frame_id=frame_id)

    def vector3(self, v: m.Vector3) -> Any:
        return self.Vector3(x=v.x, y=v.y, z=v.z)

    def quaternion(self, q: m.Quaternion) -> Any:
        return self.Quaternion(x=q.x, y=q.y, z=q.z, w=q.w)

    # one per ROS topic with a standard type

    def clock(self, msg: m.SimClock) -> Any:
        """``sim/clock`` -> ``rosgraph_msgs/msg/Clock`` (the tick's sim time)."""
        return self.classes[CLOCK](clock=self.stamp(msg.stamp))

    def joint_state(self, msg: m.JointState) -> Any:
        """``sim/joints`` -> ``sensor_msgs/msg/JointState``: the 26 joints by URDF name, legs row by
        row (delta, alpha, beta, gamma), then the head; the head's velocity and effort are NaN
        (not measured)."""
        return self.classes[JOINT_STATE](
            header=self.header(msg.stamp), name=list(JOINT_NAMES),
            position=np.array([a for row in msg.position for a in row] + msg.head, dtype=np.float64),
            velocity=np.array([a for row in msg.velocity for a in row] + HEAD_UNKNOWN, dtype=np.float64),
            effort=np.array([a for row in msg.effort for a in row] + HEAD_UNKNOWN, dtype=np.float64))

    def joint_targets(self, msg: m.JointState) -> Any:
        """``sim/joints``' targets -> ``sensor_msgs/msg/JointState`` of the 24 leg joints, position
        only (velocity and effort empty: the message's way to say "none")."""
        empty = np.zeros(0, dtype=np.float64)
        return self.classes[JOINT_STATE](
            header=self.header(msg.stamp), name=list(LEG_JOINT_NAMES),
            position=np.array([a for row in msg.target for a in row], dtype=np.float64), velocity=empty, effort=empty)

    def imu(self, msg: m.ImuReading) -> Any:
        """``sim/imu`` -> ``sensor_msgs/msg/Imu`` in the base frame; covariances all zero (unknown)."""
        return self.classes[IMU](
            header=self.header(msg.stamp, msg.frame_id), orientation=self.quaternion(msg.orientation),
            orientation_covariance=UNKNOWN_COVARIANCE, angular_velocity=self.vector3(msg.angular_velocity),
            angular_velocity_covariance=UNKNOWN_COVARIANCE, linear_acceleration=self.vector3(msg.linear_acceleration),
            linear_acceleration_covariance=UNKNOWN_COVARIANCE)

    def image(self, msg: m.CameraImage) -> Any:
        """``sim/camera`` -> ``sensor_msgs/msg/Image`` (rgb8, rows top first, as recorded)."""
        return self.classes[IMAGE](
            header=self.header(msg.stamp, msg.frame_id), height=msg.height, width=msg.width, encoding=msg.encoding,
            is_bigendian=0, step=msg.step, data=np.frombuffer(msg.data, dtype=np.uint8))

    def pose_stamped(self, msg: m.BodyPose) -> Any:
        """``sim/pose`` -> ``geometry_msgs/msg/PoseStamped``: the base link in the world."""
        p = msg.pose.position
        return self.classes[POSE](header=self.header(msg.stamp, msg.frame_id), pose=self.Pose(
            position=self.Point(x=p.x, y=p.y, z=p.z), orientation=self.quaternion(msg.pose.orientation)))

    def twist_stamped(self, msg: m.BodyPose) -> Any:
        """``sim/pose``' twist -> ``geometry_msgs/msg/TwistStamped``, in the pose's frame (the world)."""
        return self.classes[TWIST](header=self.header(msg.stamp, msg.frame_id), twist=self.Twist(
            linear=self.vector3(msg.linear_velocity), angular=self.vector3(msg.angular_velocity)))

    def tf_message(self, msg: m.FrameTransforms) -> Any:
        """``viz/transforms`` -> ``tf2_msgs/msg/TFMessage``: each link in its parent, the base in the world."""
        return self.classes[TF](transforms=[
            self.TransformStamped(
                header=self.Header(stamp=self.time(t.timestamp), frame_id=t.parent_frame_id),
                child_frame_id=t.child_frame_id,
                transform=self.Transform(translation=self.vector3(t.translation), rotation=self.quaternion(t.rotation)))
            for t in msg.transforms])

    def rosout(self, msg: m.Log) -> Any:
        """``viz/log`` -> ``rcl_interfaces/msg/Log`` (what rqt_console shows; name: the process)."""
        return self.classes[LOG](stamp=self.time(msg.timestamp), level=ROS_LOG_LEVELS[msg.level], name=msg.name,
                                 msg=msg.message, file=msg.file, function="", line=msg.line)

    def json_string(self, data: bytes) -> Any:
        """Any phasmid message -> ``std_msgs/msg/String`` holding its JSON as recorded."""
        return self.classes[STRING](data=data.decode("utf-8"))


@dataclass(frozen=True)
class Route:
    """One ROS 2 topic written from a phasmid channel. ``topic``: an absolute ROS name, or a phasmid
    suffix placed under ``/phasmid/<robot>/`` by ``ros_topic_name``. ``convert`` takes the decoded
    phasmid message, or the recorded JSON bytes for a ``raw`` route (the String fallback)."""

    topic: str
    msgtype: str
    convert: Callable[[Ros2Messages, Any], Any]
    raw: bool = False  # convert takes the recorded JSON bytes, not the decoded message

    def ros_topic(self, robot: str) -> str:
        return self.topic if self.topic.startswith("/") else ros_topic_name(self.topic, robot)


# Channels with standard ROS 2 counterparts; /clock, /tf, /joint_states and /rosout are the names
# ROS tools look for (use_sim_time, tf2, robot_state_publisher, rqt_console)
STANDARD: Final[Mapping[str, tuple[Route, ...]]] = {
    # Clock holds the time only: the mode, the steps and the realtime lag stay in the JSON beside it
    "sim/clock": (Route("/clock", CLOCK, Ros2Messages.clock), Route("sim/clock", STRING, Ros2Messages.json_string, raw=True)),
    "sim/joints": (Route("/joint_states", JOINT_STATE, Ros2Messages.joint_state),
                   Route("sim/joint_targets", JOINT_STATE, Ros2Messages.joint_targets)),
    "sim/imu": (Route("sim/imu", IMU, Ros2Messages.imu),),
    "sim/camera": (Route("sim/camera", IMAGE, Ros2Messages.image),),
    "sim/pose": (Route("sim/pose", POSE, Ros2Messages.pose_stamped), Route("sim/twist", TWIST, Ros2Messages.twist_stamped)),
    "viz/transforms": (Route("/tf", TF, Ros2Messages.tf_message),),
    "viz/log": (Route("/rosout", LOG, Ros2Messages.rosout),),
}
ROBOT_DESCRIPTION: Final = "/robot_description"  # the URDF, latched, as robot_state_publisher offers it


def routes_for(suffix: str) -> tuple[Route, ...]:
    """The ROS 2 topics a phasmid channel is written to: its standard ones, or the String fallback on
    the channel's own name."""
    return STANDARD.get(suffix) or (Route(suffix, STRING, Ros2Messages.json_string, raw=True),)


@dataclass
class TopicExport:
    """One ROS 2 topic of the bag: its type, the phasmid channel it came from and its message count."""

    topic: str
    msgtype: str
    source: str  # the phasmid key suffix, or the attachment
    count: int = 0


@dataclass
class ExportResult:
    """What ``export_ros2`` wrote."""

    folder: Path
    files: list[Path]
    topics: list[TopicExport] = field(default_factory=list)
    seconds: float = 0.0

    @property
    def messages(self) -> int:
        return sum(t.count for t in self.topics)

    def counts(self) -> dict[str, int]:
        """Messages per ROS 2 topic."""
        return {t.topic: t.count for t in self.topics}


@dataclass
class _Output:
    route: Route
    topic: TopicExport
    connection: Any  # rosbags Connection
    last_ns: int = 0


@dataclass
class _ChannelPlan:
    suffix: str
    decoder: msgspec.json.Decoder | None
    outputs: list[_Output]
    seen: int = 0


def plan_topics(channels: Mapping[str, Channel], robot: str) -> list[tuple[str, Route, str]]:
    """(phasmid suffix, route, ROS topic) for every channel, in the recording's channel order; a ROS
    name that two channels would share (keys that differ only in characters ROS names lack) gets
    ``_2``, ``_3``, … on the later ones."""
    used: set[str] = {ROBOT_DESCRIPTION}
    out = []
    for suffix in channels:
        for route in routes_for(suffix):
            name, n = route.ros_topic(robot), 1
            while name in used:
                n += 1
                name = f"{route.ros_topic(robot)}_{n}"
            used.add(name)
            out.append((suffix, route, name))
    return out


def _check_out(out: Path) -> None:
    """OUT may be a new path or an empty folder (a bag is never written over anything)."""
    if out.exists() and not out.is_dir():
        raise ExportError(f"{out} exists and is not a folder")
    if out.is_dir() and any(out.iterdir()):
        raise ExportError(f"{out} exists and is not empty; give a new or empty folder")


def export_ros2(recording: RecordingPath, out: str | Path, progress: Callable[[int, int], None] | None = None) -> ExportResult:
    """Write ``recording`` (a file, a run folder, a base with its segments, or segment files) as a rosbag2 folder
    ``out`` (new or empty). Bag timestamps are the recording's log times (made non-decreasing per
    topic); header stamps are sim time. Raises ExportError (and RecordingError for a recording
    that does not open); a folder left half-written by a failure is removed."""
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.rosbag2.enums import CompressionFormat, CompressionMode

    from phasmid.evaluation.reader import Recording

    t0 = time.monotonic()
    out = Path(out)
    ros = Ros2Messages()
    _check_out(out)
    unset = QosTime(0, 0)  # no deadline, lifespan or lease: the ROS defaults

    def qos(latched: bool) -> list[Qos]:
        # what a default rclcpp publisher offers (keep last 10, reliable); latched topics keep their last one
        return [Qos(QosHistory.KEEP_LAST, 1 if latched else 10, QosReliability.RELIABLE,
                    QosDurability.TRANSIENT_LOCAL if latched else QosDurability.VOLATILE, unset, unset,
                    QosLiveliness.AUTOMATIC, unset, False)]

    with Recording(recording) as rec:
        segments = rec.segments()
        if not rec.channels or not sum(s.messages for s in segments):
            raise ExportError(f"{rec.path} holds no messages")
        urdf = rec.attachments().get(URDF_ATTACHMENT)
        run = rec.metadata().get("run", {})
        existed = out.is_dir()
        if existed:
            out.rmdir()  # empty (checked): rosbags creates the folder itself, never into an existing one
        writer = Writer(out, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
        # zstd chunks inside the MCAP (the storage's own compression, which every MCAP reader
        # undoes): a 100 s run's bag shrinks fivefold, from 121 MB to 23 MB
        writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        for key, value in (("phasmid.recording", str(rec.path)), ("phasmid.run_id", run.get("run_id", "")),
                           ("phasmid.robot", rec.robot)):
            if value:
                writer.set_custom_data(key, value)
        result = ExportResult(folder=out, files=[])
        try:
            with writer:
                if urdf is not None:
                    conn = writer.add_connection(ROBOT_DESCRIPTION, STRING, typestore=ros.typestore,
                                                 offered_qos_profiles=qos(True))
                    start = min(s.start_ns for s in segments)
                    writer.write(conn, start, ros.serialize(ros.classes[STRING](data=urdf.decode("utf-8")), STRING))
                    result.topics.append(TopicExport(ROBOT_DESCRIPTION, STRING, f"attachment {URDF_ATTACHMENT}", 1))
                plans: dict[str, _ChannelPlan] = {}
                for suffix, route, name in plan_topics(rec.channels, rec.robot):
                    plan = plans.get(suffix)
                    if plan is None:
                        typed = topic_for(suffix) if any(not r.raw for r in routes_for(suffix)) else None
                        plan = plans[suffix] = _ChannelPlan(suffix, msgspec.json.Decoder(typed.type) if typed else None, [])
                    conn = writer.add_connection(name, route.msgtype, typestore=ros.typestore,
                                                 offered_qos_profiles=qos(False))
                    topic = TopicExport(name, route.msgtype, suffix)
                    result.topics.append(topic)
                    plan.outputs.append(_Output(route, topic, conn))

                def write(suffix: str, _msg: object, record: Any) -> None:
                    plan = plans[suffix]
                    plan.seen += 1
                    try:
                        value = None if plan.decoder is None else plan.decoder.decode(record.data)
                        for o in plan.outputs:
                            data = ros.serialize(o.route.convert(ros, record.data if o.route.raw else value), o.route.msgtype)
                            # rosbag2 readers expect a topic's times not to go back (a wall clock stepped back would)
                            o.last_ns = max(o.last_ns, record.log_time)
                            writer.write(o.connection, o.last_ns, data)
                            o.topic.count += 1
                    except (msgspec.ValidationError, msgspec.DecodeError, UnicodeDecodeError, ValueError, TypeError) as e:
                        raise ExportError(f"{suffix}: message {plan.seen} cannot be converted: {e}") from e

                rec.scan([(suffix, write, True) for suffix in plans], progress)
        except BaseException:
            shutil.rmtree(out, ignore_errors=True)  # a bag without its index and metadata.yaml is no bag
            if existed:
                out.mkdir()  # the empty folder given stays as it was
            raise
    result.files = sorted(out.glob("*.mcap"))
    result.seconds = time.monotonic() - t0
    return result


def format_result(result: ExportResult) -> str:
    """The folder, then one line per ROS 2 topic: name, type, count and the phasmid channel it came from."""
    width = max(len(t.topic) for t in result.topics)
    type_width = max(len(t.msgtype) for t in result.topics)
    lines = [f"{result.folder}: rosbag2 (MCAP, CDR), {result.messages:,} messages on {len(result.topics)} topics"
             f" in {result.seconds:.1f} s"]
    lines += [f"  {t.topic:<{width}}  {t.msgtype:<{type_width}}  {t.count:>8,}  <- {t.source}" for t in result.topics]
    return "\n".join(lines)


def _name(recording: RecordingPath) -> str:
    return str(recording) if isinstance(recording, str | Path) else " ".join(map(str, recording))


def main_export(recording: RecordingPath, out: str | Path) -> int:
    """``phasmid export RECORDING --ros2 OUT``: 0 with the folder and per-topic counts printed, 1 with
    one line on stderr when the recording or OUT will not do (or rosbags is not installed)."""
    from phasmid.cli.commands.evaluate import ReadProgress
    from phasmid.evaluation.reader import RecordingError

    read = ReadProgress()
    announced = False

    def progress(done: int, total: int) -> None:
        nonlocal announced
        if not announced:  # the reading has begun: the recording opened and OUT will do
            announced = True
            print(f"exporting {_name(recording)} to {out} ...", file=sys.stderr, flush=True)
        read(done, total)

    try:
        result = export_ros2(recording, Path(out), progress=progress)
    except ImportError as e:
        print(f"phasmid export --ros2 needs the rosbags package (pip install rosbags): {e}", file=sys.stderr)
        return 1
    except (ExportError, RecordingError) as e:
        print(f"phasmid export: {e}", file=sys.stderr)
        return 1
    except Exception as e:  # a recording damaged in a way nobody foresaw, a full disk: one line, no traceback
        print(f"phasmid export: cannot export {_name(recording)}: {type(e).__name__}: {e}", file=sys.stderr)
        return 1
    print(format_result(result))
    return 0


def register(sub: Any) -> None:
    """The ``export`` command and its options."""
    ex = command(sub, "export", cmd_export, "a recording for ROS 2 tools: a rosbag2 folder (MCAP, CDR, ROS 2 "
                 "messages)", config=False)
    ex.add_argument("recordings", nargs="+", metavar="RECORDING", help="a file, a run folder or segment files: one recording")
    ex.add_argument("--ros2", required=True, metavar="OUT", help="the rosbag2 folder to write (new, or empty)")


def cmd_export(_cfg: None, a: argparse.Namespace) -> int:
    """Export the one recording named."""
    recording = one_recording(a.recordings, "export")
    if recording is None:
        return 2
    return main_export(recording, Path(a.ros2))
