"""The ros2 node's loop: phasmid's topics in ROS 2's types on rmw_zenoh's keys, /cmd_vel back as
a command (docs/ros2.md).

It reads the run's topics as they come (never a lockstep participant: a slow ROS 2 side cannot
slow the loop) and publishes, on the same zenoh session, each live route of the shared mapping
(shared/ros2/mapping.py) with the attachment rmw_zenoh expects, plus /tf derived from the joints
and the pose and /robot_description (transient local, the sim's URDF). Its liveliness tokens
(the node, each publisher, the /cmd_vel subscription) are what ``ros2 topic list`` and
``ros2 node list`` read. A Twist on /cmd_vel becomes a ``control/cmd/ros2`` command, held for the
control interface's default hold: when the twists stop, the deadman stops the robot.
"""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass
from typing import Any

import msgspec
import zenoh
import zenoh.ext

from phasmid.shared.recording.visualization import UrdfModel, link_transforms
from phasmid.shared.ros2 import rmw_zenoh as rz
from phasmid.shared.ros2.mapping import BASE_FRAME, ODOM_FRAME, STRING, Ros2Messages, Route, live_routes
from phasmid.shared.runtime.bundle import Unpacker
from phasmid.shared.runtime.codec import Rejection
from phasmid.shared.runtime.run_identity import foreign_run
from phasmid.shared.runtime.service import Service
from phasmid.shared.schema import dataflow
from phasmid.shared.schema import messages as m
from phasmid.shared.schema.keys import Keys
from phasmid.shared.schema.topics import topic_for
from phasmid.shared.world import robot as R

from .params import Ros2Params

TWIST = "geometry_msgs/msg/Twist"
CDR = zenoh.Encoding("application/cdr")
POLL_INTERVAL = 0.002  # s between looks at the queue when it is empty
RING_CAPACITY = 5_000  # samples queued for us: a ring, so a slow bridge drops its oldest, never blocks the run
URDF_QUERY_EVERY = 1.0  # s between attempts to fetch the sim's URDF
WORLD_FRAME = "world"  # the pose's frame, named odom for ROS 2


@dataclass
class RosPublisher:
    """One ROS 2 publisher: its zenoh publisher, its GID and its sequence number."""

    topic: str
    msgtype: str
    publisher: Any
    gid: bytes
    sequence: int = 0

    def wanted(self) -> bool:
        """Whether any subscriber matches (zenoh tells the publisher): nobody listening, nothing is
        converted; a cached (transient local) publisher always is."""
        status = getattr(self.publisher, "matching_status", None)
        return status is None or status.matching

    def put(self, payload: bytes | memoryview) -> None:
        """One sample with rmw_zenoh's attachment."""
        self.sequence += 1
        self.publisher.put(bytes(payload), encoding=CDR,
                           attachment=rz.attachment(self.sequence, time.time_ns(), self.gid))


class Ros2Bridge:
    """The ROS 2 graph entities of one robot and the conversions between the two sides."""

    def __init__(self, svc: Service, params: Ros2Params) -> None:
        self.svc = svc
        self.params = params
        self.ros = Ros2Messages()
        self.identity = rz.NodeIdentity(domain=params.domain, session_id=str(svc.session.zid()),
                                        name=params.node_name, namespace=params.namespace)
        self.tokens: list[Any] = [svc.session.liveliness().declare_token(self.identity.node_token())]
        self.entities = 0
        self.routes = {suffix: r for suffix, r in live_routes().items()
                       if (params.camera and svc.config.sim.camera.enabled) or r.msgtype != "sensor_msgs/msg/Image"}
        self.publishers: dict[str, RosPublisher] = {}
        for route in self.routes.values():
            self.publishers[route.live] = self._publisher(route.live, route.msgtype, rz.SENSOR)
        self.description = self._publisher("/robot_description", STRING, rz.LATCHED)
        self.decoders = {suffix: msgspec.json.Decoder(t.type) for suffix in self.routes
                         if (t := topic_for(suffix)) is not None}
        self.model = UrdfModel.parse(R.urdf())
        self.pose: m.BodyPose | None = None
        self.command = svc.publisher(svc.keys.key("control/cmd/ros2"))
        twist_key = rz.topic_keyexpr(params.domain, self._name("/cmd_vel"), TWIST, self.ros.typestore.hash_rihs01(TWIST))
        svc.raw_subscribe(twist_key, self._on_twist)
        self._token(rz.Kind.SUBSCRIPTION, "/cmd_vel", TWIST, rz.SENSOR)
        self.sent = 0

    # --- the graph ----------------------------------------------------------------------------

    def _name(self, topic: str) -> str:
        """A topic in the node's namespace."""
        return f"{self.params.namespace.rstrip('/')}{topic}" if self.params.namespace else topic

    def _token(self, kind: str, topic: str, msgtype: str, qos: rz.Qos) -> None:
        self.entities += 1  # entity ids count up from 1 within the node (the node is 0)
        self.tokens.append(self.svc.session.liveliness().declare_token(self.identity.entity_token(
            self.entities, kind, self._name(topic), msgtype, self.ros.typestore.hash_rihs01(msgtype), qos)))

    def _publisher(self, topic: str, msgtype: str, qos: rz.Qos) -> RosPublisher:
        key = rz.topic_keyexpr(self.params.domain, self._name(topic), msgtype, self.ros.typestore.hash_rihs01(msgtype))
        if qos.durability == rz.Durability.TRANSIENT_LOCAL:  # a late subscriber gets the last ones from our cache
            pub = zenoh.ext.declare_advanced_publisher(
                self.svc.session, key, cache=zenoh.ext.CacheConfig(max_samples=qos.depth),
                sample_miss_detection=zenoh.ext.MissDetectionConfig(), publisher_detection=True)
        else:  # a ROS 2 subscriber too slow for 100 Hz loses samples; the run never waits for it
            pub = self.svc.session.declare_publisher(key, congestion_control=zenoh.CongestionControl.DROP,
                                                     reliability=zenoh.Reliability.RELIABLE)
        self._token(rz.Kind.PUBLISHER, topic, msgtype, qos)
        return RosPublisher(topic, msgtype, pub, rz.new_gid())

    def close(self) -> None:
        """Take the node off the ROS 2 graph."""
        for token in self.tokens:
            token.undeclare()
        for p in (*self.publishers.values(), self.description):
            p.publisher.undeclare()

    # --- phasmid -> ROS 2 -----------------------------------------------------------------------

    def describe(self, urdf: str) -> None:
        """Publish the robot's URDF on /robot_description (kept for late subscribers)."""
        self.description.put(self.ros.serialize(self.ros.classes[STRING](data=urdf), STRING))

    def forward(self, suffix: str, data: bytes) -> None:
        """One phasmid message out on its ROS 2 topic when someone subscribes to it (and /tf from
        the joints and the pose when someone subscribes to /tf)."""
        route = self.routes.get(suffix)
        if route is None or suffix == "viz/transforms":  # /tf is derived here, never read
            return
        tf = self.routes.get("viz/transforms")
        tf_wanted = tf is not None and suffix in ("sim/joints", "sim/pose") and self.publishers[tf.live].wanted()
        wanted = self.publishers[route.live].wanted()
        if not (wanted or tf_wanted):
            return
        decoder = self.decoders.get(suffix)
        msg = decoder.decode(data) if decoder is not None and not route.raw else data
        if suffix == "sim/pose":
            self.pose = msg
        elif tf_wanted:
            self._tf(msg)
        if wanted:
            self._put(route, msg)

    def _put(self, route: Route, msg: Any) -> None:
        self.publishers[route.live].put(self.ros.serialize(route.convert(self.ros, msg), route.msgtype))
        self.sent += 1

    def _tf(self, joints: m.JointState) -> None:
        transforms = link_transforms(self.model, joints, self.pose)
        for t in transforms.transforms:  # the world is the robot's odom frame, its root link base_link
            if t.parent_frame_id == WORLD_FRAME:
                t.parent_frame_id = ODOM_FRAME
                t.child_frame_id = BASE_FRAME if t.child_frame_id == self.model.root else t.child_frame_id
            elif t.parent_frame_id == self.model.root:
                t.parent_frame_id = BASE_FRAME
        self._put(self.routes["viz/transforms"], transforms)

    # --- ROS 2 -> phasmid -----------------------------------------------------------------------

    def _on_twist(self, sample: zenoh.Sample) -> None:
        try:
            twist = self.ros.deserialize(sample.payload.to_bytes(), TWIST)
            command = twist_command(twist.linear.x, twist.angular.z, self.params)
        except Exception as e:  # a malformed CDR payload is the sender's problem, never ours
            self.svc.reject(str(sample.key_expr), Rejection(f"not a geometry_msgs/msg/Twist: {e}"))
            return
        self.command.put(command)


def twist_command(vx: float, wz: float, p: Ros2Params) -> m.ControlCommand:
    """A Twist's forward speed and turn rate as the control interface's command: forward or
    backward at ``|vx| / full_linear``; a turn on the spot (turn 1) at ``|wz| / full_angular``;
    both: an arc, left or right, whose turn is the rate's share of the two (linear y, sideways, has
    no counterpart: the control interface walks forward, backward and turns)."""
    if not (math.isfinite(vx) and math.isfinite(wz)):
        raise ValueError(f"a twist of linear.x {vx}, angular.z {wz}")
    walk = abs(vx) / p.full_linear if abs(vx) >= p.still else 0.0
    spin = abs(wz) / p.full_angular if abs(wz) >= p.still else 0.0
    if walk == 0.0 and spin == 0.0:
        return m.ControlCommand(direction="stop")
    speed = min(1.0, max(0.1, max(walk, spin)))
    if spin == 0.0:
        return m.ControlCommand(direction="forward" if vx > 0 else "backward", speed=round(speed, 6))
    turn = 1.0 if walk == 0.0 else spin / (walk + spin)
    return m.ControlCommand(direction="left" if wz > 0 else "right", speed=round(speed, 6),
                            turn=round(min(1.0, turn), 6))


def source_keys(keys: Keys, routes: dict[str, Route]) -> list[str]:
    """What the bridge subscribes to: the live routes' own keys (realtime) and the bundles of the
    nodes that publish them (lockstep), not every key of the run."""
    producers = sorted({n for suffix in routes for n in dataflow.active().publishers_of(suffix)})
    return [*(keys.key(suffix) for suffix in routes), *(keys.key(f"bundle/*/**/{n}/**") for n in producers)]


def run(svc: Service, params: Ros2Params) -> int:
    """Bridge until stopped."""
    bridge = Ros2Bridge(svc, params)
    queue: deque[zenoh.Sample] = deque(maxlen=RING_CAPACITY)  # a ring: appended from zenoh's threads
    for key in source_keys(svc.keys, bridge.routes):
        svc.raw_subscribe(key, queue.append)
    unpacker = Unpacker(svc.keys, svc.config.bus.max_payload)
    urdf = svc.first_answer(svc.keys.key("sim/urdf"), URDF_QUERY_EVERY, within=5.0)
    bridge.describe(urdf.decode() if urdf else R.urdf())
    svc.announce()
    svc.log("info", "ros2", f"ROS 2 domain {params.domain}: {', '.join(sorted(bridge.publishers))} out, /cmd_vel in")
    try:
        while not svc.stopping:
            svc.beat()
            try:
                sample = queue.popleft()
            except IndexError:
                time.sleep(POLL_INTERVAL)
                continue
            if (foreign := foreign_run(sample, svc.config.run.id)) is not None:
                svc.reject(str(sample.key_expr), foreign)
                continue
            for key, data in unpacker.expand(str(sample.key_expr), sample.payload.to_bytes(), svc.reject):
                try:
                    bridge.forward(svc.keys.suffix(key), data)
                except (ValueError, msgspec.ValidationError) as e:  # another robot's key, or a bad payload
                    svc.reject(key, Rejection(str(e)))
            svc.status.update(sent=bridge.sent)
    finally:
        bridge.close()
    return 0
