"""rmw_zenoh's wire format as phasmid writes it (shared/ros2/rmw_zenoh.py), against the examples of
rmw_zenoh's design document, and /cmd_vel's mapping onto the control interface."""

from __future__ import annotations

import pytest
from rosbags.typesys import Stores, get_typestore

from phasmid.services.ros2.bridge import twist_command
from phasmid.services.ros2.params import Ros2Params
from phasmid.shared.ros2 import rmw_zenoh as rz
from phasmid.shared.ros2.mapping import live_routes, routes_for

STRING = "std_msgs/msg/String"
STRING_HASH = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"  # the design document's


def test_the_type_hash_and_key_expressions_are_the_design_document_s():
    assert get_typestore(Stores.ROS2_JAZZY).hash_rihs01(STRING) == STRING_HASH
    assert rz.topic_keyexpr(0, "/chatter", STRING, STRING_HASH) == f"0/chatter/std_msgs::msg::dds_::String_/{STRING_HASH}"
    assert rz.topic_keyexpr(0, "/robot1/chatter", STRING, STRING_HASH) == \
        f"0/robot1/chatter/std_msgs::msg::dds_::String_/{STRING_HASH}"


def test_liveliness_tokens_are_the_design_document_s():
    talker = rz.NodeIdentity(domain=2, session_id="8b20917502ee955ac4476e0266340d5c", name="talker")
    assert talker.node_token() == "@ros2_lv/2/8b20917502ee955ac4476e0266340d5c/0/0/NN/%/%/talker"
    assert talker.entity_token(10, rz.Kind.PUBLISHER, "/chatter", STRING, STRING_HASH, rz.Qos(depth=7)) == (
        f"@ros2_lv/2/8b20917502ee955ac4476e0266340d5c/0/10/MP/%/%/talker/%chatter/std_msgs::msg::dds_::String_/"
        f"{STRING_HASH}/::,7:,:,:,,")
    listener = rz.NodeIdentity(domain=2, session_id="aac3178e146ba6f1fc6e6a4085e77f21", name="listener")
    assert listener.entity_token(10, rz.Kind.SUBSCRIPTION, "/chatter", STRING, STRING_HASH, rz.SENSOR).endswith(
        f"/0/10/MS/%/%/listener/%chatter/std_msgs::msg::dds_::String_/{STRING_HASH}/::,10:,:,:,,")
    # a namespace's / becomes %, transient local and best effort are written, the defaults left out
    robot = rz.NodeIdentity(domain=0, session_id="ab", name="phasmid", namespace="/lauron")
    assert robot.node_token() == "@ros2_lv/0/ab/0/0/NN/%/%lauron/phasmid"
    assert rz.LATCHED.keyexpr() == ":1:,1:,:,:,,"
    assert rz.Qos(reliability=rz.Reliability.BEST_EFFORT, history=rz.History.KEEP_ALL).keyexpr() == "2::2,10:,:,:,,"


def test_the_attachment_is_sequence_time_and_gid_little_endian():
    gid = bytes(range(16))
    data = rz.attachment(15, 1_700_000_000_123_456_789, gid)
    assert len(data) == 33
    assert data[:8] == (15).to_bytes(8, "little") and data[8:16] == (1_700_000_000_123_456_789).to_bytes(8, "little")
    assert data[16] == 16 and data[17:] == gid
    assert rz.read_attachment(data) == (15, 1_700_000_000_123_456_789, gid)
    with pytest.raises(ValueError):
        rz.read_attachment(data[:20])


def test_the_live_node_and_the_export_share_one_table():
    live = {suffix: (r.live, r.msgtype) for suffix, r in live_routes().items()}
    assert live["sim/joints"] == ("/joint_states", "sensor_msgs/msg/JointState")
    assert live["sim/clock"] == ("/clock", "rosgraph_msgs/msg/Clock")
    assert live["sim/pose"] == ("/odom", "nav_msgs/msg/Odometry")
    # the export writes the same routes by their recorded names (and no /odom: the pose is there as itself)
    assert [r.topic for r in routes_for("sim/joints")] == ["/joint_states", "sim/joint_targets"]
    assert "/odom" not in [r.topic for r in routes_for("sim/pose")]


@pytest.mark.parametrize(("vx", "wz", "direction", "speed", "turn"), [
    (0.0, 0.0, "stop", 1.0, 1.0),
    (0.005, -0.005, "stop", 1.0, 1.0),  # below `still`: a stop
    (0.13, 0.0, "forward", 1.0, 1.0),
    (0.065, 0.0, "forward", 0.5, 1.0),
    (-0.5, 0.0, "backward", 1.0, 1.0),  # faster than full: full
    (0.0, 0.15, "left", 0.5, 1.0),  # on the spot
    (0.0, -0.3, "right", 1.0, 1.0),
    (0.065, 0.15, "left", 0.5, 0.5),  # an arc: as much turn as walk
    (0.001, 0.0, "stop", 1.0, 1.0),
])
def test_a_twist_becomes_a_command_of_the_control_interface(vx, wz, direction, speed, turn):
    c = twist_command(vx, wz, Ros2Params())
    assert (c.direction, c.speed, c.turn) == (direction, pytest.approx(speed), pytest.approx(turn))


def test_a_twist_that_is_not_finite_is_refused():
    with pytest.raises(ValueError):
        twist_command(float("nan"), 0.0, Ros2Params())


def test_the_domain_and_namespace_are_set_like_any_node_s_parameters():
    from phasmid.shared.settings.config import ConfigError, build_config, node_params

    cfg = build_config(overrides=["ros2.domain=3", 'ros2.namespace="/lauron"'])
    p = node_params(cfg, "ros2", Ros2Params)
    assert (p.domain, p.namespace) == (3, "/lauron")
    with pytest.raises(ConfigError, match="domain"):
        build_config(overrides=["ros2.domain=999"])  # rmw_zenoh's domains are 0 to 232
