"""Which phasmid topic becomes which ROS 2 topic and type, and the conversions: one table for
``phasmid export --ros2`` (recordings as rosbag2 folders) and the live ``ros2`` node (docs/ros2.md).

rosbags is imported when a conversion is built (``Ros2Messages()``), not with this module.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Final

import numpy as np

from phasmid.shared.schema import messages as m
from phasmid.shared.schema.keys import ROOT
from phasmid.shared.world import robot as R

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
ODOMETRY: Final = "nav_msgs/msg/Odometry"
ODOM_FRAME: Final = "odom"  # /odom and /tf: the world as ROS 2 names a robot's fixed frame
BASE_FRAME: Final = "base_link"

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
        self.classes = {name: t[name] for name in (CLOCK, JOINT_STATE, IMU, IMAGE, POSE, TWIST, TF, LOG, STRING,
                                                         ODOMETRY)}
        self.PoseWithCovariance = t["geometry_msgs/msg/PoseWithCovariance"]
        self.TwistWithCovariance = t["geometry_msgs/msg/TwistWithCovariance"]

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

    def odometry(self, msg: m.BodyPose) -> Any:
        """``sim/pose`` -> ``nav_msgs/msg/Odometry``: the base link in ``odom`` (the sim's ground
        truth, not an estimate), its twist in the base link's own frame as the message asks;
        covariances zero (exact)."""
        p, q = msg.pose.position, msg.pose.orientation
        to_body = _rotation(q).T  # world -> base link
        v = to_body @ np.array([msg.linear_velocity.x, msg.linear_velocity.y, msg.linear_velocity.z])
        w = to_body @ np.array([msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z])
        zero = np.zeros(36)
        return self.classes[ODOMETRY](
            header=self.header(msg.stamp, ODOM_FRAME), child_frame_id=BASE_FRAME,
            pose=self.PoseWithCovariance(pose=self.Pose(position=self.Point(x=p.x, y=p.y, z=p.z),
                                                        orientation=self.quaternion(q)), covariance=zero),
            twist=self.TwistWithCovariance(twist=self.Twist(
                linear=self.Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2])),
                angular=self.Vector3(x=float(w[0]), y=float(w[1]), z=float(w[2]))), covariance=zero))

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


def _rotation(q: m.Quaternion) -> np.ndarray:
    """The rotation matrix of a unit quaternion (body to world)."""
    x, y, z, w = q.x, q.y, q.z, q.w
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


@dataclass(frozen=True)
class Route:
    """One ROS 2 topic written from a phasmid channel. ``topic``: an absolute ROS name, or a phasmid
    suffix placed under ``/phasmid/<robot>/`` by ``ros_topic_name``. ``convert`` takes the decoded
    phasmid message, or the recorded JSON bytes for a ``raw`` route (the String fallback)."""

    topic: str
    msgtype: str
    convert: Callable[[Ros2Messages, Any], Any]
    raw: bool = False  # convert takes the recorded JSON bytes, not the decoded message
    live: str = ""  # the ROS 2 topic the live ros2 node publishes it on ("": not live)
    exported: bool = True  # written by phasmid export --ros2

    def ros_topic(self, robot: str) -> str:
        return self.topic if self.topic.startswith("/") else ros_topic_name(self.topic, robot)


# Channels with standard ROS 2 counterparts; /clock, /tf, /joint_states and /rosout are the names
# ROS tools look for (use_sim_time, tf2, robot_state_publisher, rqt_console)
STANDARD: Final[Mapping[str, tuple[Route, ...]]] = {
    # Clock holds the time only: the mode, the steps and the realtime lag stay in the JSON beside it
    "sim/clock": (Route("/clock", CLOCK, Ros2Messages.clock, live="/clock"),
                  Route("sim/clock", STRING, Ros2Messages.json_string, raw=True)),
    "sim/joints": (Route("/joint_states", JOINT_STATE, Ros2Messages.joint_state, live="/joint_states"),
                   Route("sim/joint_targets", JOINT_STATE, Ros2Messages.joint_targets)),
    "sim/imu": (Route("sim/imu", IMU, Ros2Messages.imu, live="/imu"),),
    "sim/camera": (Route("sim/camera", IMAGE, Ros2Messages.image, live="/head_camera/image_raw"),),
    "sim/pose": (Route("sim/pose", POSE, Ros2Messages.pose_stamped), Route("sim/twist", TWIST, Ros2Messages.twist_stamped),
                 Route("/odom", ODOMETRY, Ros2Messages.odometry, live="/odom", exported=False)),
    # live: derived by the ros2 node from sim/joints and sim/pose, as the recorder derives viz/transforms
    "viz/transforms": (Route("/tf", TF, Ros2Messages.tf_message, live="/tf"),),
    "viz/log": (Route("/rosout", LOG, Ros2Messages.rosout),),
    # no standard type holds six feet's contacts or a gait's phases: their JSON, as the export writes it
    "sim/contacts": (Route("sim/contacts", STRING, Ros2Messages.json_string, raw=True,
                           live="/phasmid/contacts"),),
    "patterns/motivation": (Route("patterns/motivation", STRING, Ros2Messages.json_string, raw=True,
                                  live="/phasmid/gait"),),
}
ROBOT_DESCRIPTION: Final = "/robot_description"  # the URDF, latched, as robot_state_publisher offers it


def routes_for(suffix: str) -> tuple[Route, ...]:
    """The ROS 2 topics a recorded phasmid channel is written to: its standard ones, or the String
    fallback on the channel's own name."""
    exported = tuple(r for r in STANDARD.get(suffix, ()) if r.exported)
    return exported or (Route(suffix, STRING, Ros2Messages.json_string, raw=True),)


def live_routes() -> dict[str, Route]:
    """phasmid topic -> the route the live ros2 node publishes it by (one per topic)."""
    return {suffix: r for suffix, routes in STANDARD.items() for r in routes if r.live}
