"""ROS 2's Zenoh middleware (rmw_zenoh) format: the key expression of a topic, the liveliness token
of a node, publisher or subscription, the QoS string inside a token and the attachment of each
sample (docs/ros2.md).

A topic is ``<domain>/<name without its leading />/<DDS type name>/<RIHS01 type hash>``; a token is
``@ros2_lv/<domain>/<session id>/<node id>/<entity id>/<kind>/<enclave>/<namespace>/<node>`` and,
for a publisher or subscription, ``/<topic name>/<type>/<hash>/<qos>``, where each name has its
``/`` written ``%`` (an empty one is ``%``). Each sample's attachment is the publisher's sequence
number and the source time (ns since the Unix epoch), both int64 little-endian, then one byte
holding the GID's length (16) and the GID.
"""

from __future__ import annotations

import secrets
import struct
from dataclasses import dataclass
from enum import IntEnum
from typing import Final

LIVELINESS_ROOT: Final = "@ros2_lv"
GID_SIZE: Final = 16
_ATTACHMENT = struct.Struct("<qqB")


class Kind:
    """The entity kinds of a liveliness token."""

    NODE: Final = "NN"
    PUBLISHER: Final = "MP"
    SUBSCRIPTION: Final = "MS"
    SERVICE: Final = "SS"
    CLIENT: Final = "SC"


class Reliability(IntEnum):
    """rmw_qos_reliability_policy_e."""

    RELIABLE = 1
    BEST_EFFORT = 2


class Durability(IntEnum):
    """rmw_qos_durability_policy_e."""

    TRANSIENT_LOCAL = 1
    VOLATILE = 2


class History(IntEnum):
    """rmw_qos_history_policy_e."""

    KEEP_LAST = 1
    KEEP_ALL = 2


@dataclass(frozen=True)
class Qos:
    """The QoS a ROS 2 user expects of a topic; only what phasmid offers varies (deadline, lifespan
    and liveliness stay the defaults)."""

    reliability: Reliability = Reliability.RELIABLE
    durability: Durability = Durability.VOLATILE
    history: History = History.KEEP_LAST
    depth: int = 10

    def keyexpr(self) -> str:
        """The token's QoS chunk: ``<reliability>:<durability>:<history>,<depth>:<deadline s>,<ns>:
        <lifespan s>,<ns>:<liveliness>,<s>,<ns>``, each field empty where it is rmw_zenoh's default
        (reliable, volatile, keep last; depth and the durations have no default kept here, the depth
        is always written)."""
        rel = "" if self.reliability == Reliability.RELIABLE else str(int(self.reliability))
        dur = "" if self.durability == Durability.VOLATILE else str(int(self.durability))
        hist = "" if self.history == History.KEEP_LAST else str(int(self.history))
        return f"{rel}:{dur}:{hist},{self.depth}:,:,:,,"


SENSOR: Final = Qos()  # reliable, volatile, keep last 10: the default of a ROS 2 publisher
LATCHED: Final = Qos(durability=Durability.TRANSIENT_LOCAL, depth=1)  # /robot_description, as robot_state_publisher


def mangle(name: str) -> str:
    """A name as a token chunk: each ``/`` becomes ``%``; an empty name is ``%``."""
    return name.replace("/", "%") if name else "%"


def dds_type_name(msgtype: str) -> str:
    """``std_msgs/msg/String`` -> ``std_msgs::msg::dds_::String_`` (the type as DDS names it in CDR)."""
    package, kind, name = msgtype.split("/")
    return f"{package}::{kind}::dds_::{name}_"


def topic_keyexpr(domain: int, topic: str, msgtype: str, type_hash: str) -> str:
    """The key expression a topic's samples travel on: ``0/chatter/std_msgs::msg::dds_::String_/RIHS01_…``."""
    return f"{domain}/{topic.strip('/')}/{dds_type_name(msgtype)}/{type_hash}"


@dataclass(frozen=True)
class NodeIdentity:
    """Who a token speaks for: the domain, the zenoh session's id, the node's id in the session,
    its namespace, name and enclave."""

    domain: int
    session_id: str  # the zenoh session's id, hex
    name: str
    namespace: str = ""
    enclave: str = ""
    node_id: int = 0

    def _prefix(self, entity_id: int, kind: str) -> str:
        return (f"{LIVELINESS_ROOT}/{self.domain}/{self.session_id}/{self.node_id}/{entity_id}/{kind}/"
                f"{mangle(self.enclave)}/{mangle(self.namespace)}/{self.name}")

    def node_token(self) -> str:
        """The node's own token (its entity id is its node id)."""
        return self._prefix(self.node_id, Kind.NODE)

    def entity_token(self, entity_id: int, kind: str, topic: str, msgtype: str, type_hash: str, qos: Qos) -> str:
        """A publisher's or subscription's token."""
        return (f"{self._prefix(entity_id, kind)}/{mangle(topic)}/{dds_type_name(msgtype)}/{type_hash}/"
                f"{qos.keyexpr()}")


def new_gid() -> bytes:
    """A publisher's GID: 16 random bytes."""
    return secrets.token_bytes(GID_SIZE)


def attachment(sequence: int, stamp_ns: int, gid: bytes) -> bytes:
    """A sample's attachment: sequence number, source time, the GID's length and the GID."""
    return _ATTACHMENT.pack(sequence, stamp_ns, len(gid)) + gid


def read_attachment(data: bytes) -> tuple[int, int, bytes]:
    """(sequence number, source time in ns, GID) of an attachment; ValueError when it is not one."""
    if len(data) < _ATTACHMENT.size:
        raise ValueError(f"an rmw_zenoh attachment has at least {_ATTACHMENT.size} bytes, not {len(data)}")
    sequence, stamp_ns, size = _ATTACHMENT.unpack_from(data)
    gid = data[_ATTACHMENT.size:_ATTACHMENT.size + size]
    if len(gid) != size:
        raise ValueError(f"the attachment's GID is cut short: {len(gid)} of {size} bytes")
    return sequence, stamp_ns, gid
