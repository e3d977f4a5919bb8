"""``phasmid export RECORDING --ros2 OUT``: a rosbag2 folder that rosbags and a plain MCAP reader
with mcap_ros2's decoder open on their own: every channel with its source's count, standard ROS 2
types holding the recorded values, a metadata.yaml as ``ros2 bag info`` reads it; bad input in one line."""

from __future__ import annotations

import itertools
import json
import math
import re
import subprocess
import sys
from pathlib import Path

import msgspec
import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap.writer import Writer as McapWriter
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader

from phasmid.cli.commands.export_ros2 import main_export, plan_topics
from phasmid.evaluation.reader import Channel, Recording
from phasmid.shared.ros2.mapping import JOINT_STATE, TF, Ros2Messages, ros_topic_name
from phasmid.shared.schema import messages as m
from phasmid.shared.world import robot as R

pytestmark = pytest.mark.e2e

# A fully qualified ROS 2 topic: tokens of letters, digits and underscores, none starting with a
# digit (rcl's rule); the export's also start with no underscore (that would hide the topic) and
# have no repeated ones (the ROS 2 naming conventions)
ROS_NAME = re.compile(r"^(/[A-Za-z][A-Za-z0-9]*(_[A-Za-z0-9]+)*)+$")


def phasmid_export(*args: str | Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "phasmid.cli.main", "export", *map(str, args)],
                          capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def exported(experiment_runs, tmp_path_factory):
    """The Braitenberg run (camera on) exported once by the command: (recording path, bag folder, output)."""
    rec = Path(experiment_runs["braitenberg"]["recording"])
    out = tmp_path_factory.mktemp("ros2") / "bag"
    r = phasmid_export(rec, "--ros2", out)
    assert r.returncode == 0, r.stdout + r.stderr
    return rec, out, r.stdout


@pytest.fixture(scope="module")
def source(exported):
    """The source recording's channels (suffix -> Channel) and its robot."""
    with Recording(exported[0]) as rec:
        return dict(rec.channels), rec.robot


@pytest.fixture(scope="module")
def bag(exported):
    """What rosbags reads of the bag: {topic: (type, count)} and per topic the bag timestamps."""
    topics, stamps = {}, {}
    with Reader(exported[1]) as reader:
        for c in reader.connections:
            topics[c.topic] = (c.msgtype, c.msgcount)
        for c, t, _raw in reader.messages():
            stamps.setdefault(c.topic, []).append(t)
    return topics, stamps


def decoded(bag_dir: Path, topic: str) -> list:
    """The messages of one topic as mcap_ros2 decodes them from the MCAP's own schemas."""
    (path,) = bag_dir.glob("*.mcap")
    with open(path, "rb") as f:
        return [dec for _s, _c, _m, dec in
                make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(topics=[topic])]


# --- the command on a real run --------------------------------------------------------------------


def test_every_channel_is_a_ros2_topic_with_the_sources_count(exported, source, bag):
    channels, robot = source
    topics, _ = bag
    expected = {name: (route.msgtype, channels[suffix].count) for suffix, route, name in plan_topics(channels, robot)}
    expected["/robot_description"] = ("std_msgs/msg/String", 1)
    assert topics == expected
    assert topics["/joint_states"] == (JOINT_STATE, channels["sim/joints"].count)
    assert topics["/tf"] == (TF, channels["viz/transforms"].count)
    assert topics["/phasmid/lauron/sim/camera"] == ("sensor_msgs/msg/Image", channels["sim/camera"].count)
    assert channels["sim/camera"].count > 0  # the camera was on
    assert topics["/phasmid/lauron/legs/leg_0/command"] == ("std_msgs/msg/String", channels["legs/0/command"].count)
    assert all(ROS_NAME.match(t) for t in topics), [t for t in topics if not ROS_NAME.match(t)]
    for name, (msgtype, count) in topics.items():  # the command prints each topic with its count
        assert re.search(rf"^\s+{re.escape(name)}\s+{re.escape(msgtype)}\s+{count:,}\b", exported[2], re.M), name


def test_bag_times_are_the_recordings_log_times_and_never_go_back(exported, bag):
    topics, stamps = bag
    assert {t: len(ts) for t, ts in stamps.items()} == {t: count for t, (_type, count) in topics.items()}
    assert all(all(a <= b for a, b in itertools.pairwise(ts)) for ts in stamps.values())
    with Recording(exported[0]) as rec:
        logged = [t for _s, _msg, t in rec.messages("sim/joints")]
    assert stamps["/joint_states"] == logged


def test_mcap_is_self_described_ros2_cdr(exported):
    (path,) = exported[1].glob("*.mcap")
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert reader.get_header().profile == "ros2"
    assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
    assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
    assert {s.name for s in summary.schemas.values()} >= {JOINT_STATE, TF, "sensor_msgs/msg/Image"}


def test_metadata_yaml_has_what_ros2_bag_info_reads(exported, bag):
    topics, _ = bag
    info = yaml.safe_load((exported[1] / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 8 and info["storage_identifier"] == "mcap"
    assert all((exported[1] / p).is_file() for p in info["relative_file_paths"])
    counts = {t["topic_metadata"]["name"]: (t["topic_metadata"]["type"], t["message_count"])
              for t in info["topics_with_message_count"]}
    assert counts == topics
    assert info["message_count"] == sum(c for _t, c in topics.values())
    assert all(t["topic_metadata"]["serialization_format"] == "cdr" for t in info["topics_with_message_count"])
    assert info["duration"]["nanoseconds"] > 0 and info["starting_time"]["nanoseconds_since_epoch"] > 0
    assert info["custom_data"]["phasmid.robot"] == "lauron"


def test_joint_state_and_tf_decode_with_the_recorded_values(exported):
    rec_path, out, _ = exported
    with Recording(rec_path) as rec:
        joints = [msg for _s, msg, _t in rec.messages("sim/joints")]
        transforms = [msg for _s, msg, _t in rec.messages("viz/transforms")]
    states = decoded(out, "/joint_states")
    assert len(states) == len(joints)
    for j, s in ((joints[0], states[0]), (joints[-1], states[-1])):
        assert list(s.name) == R.all_joint_names()
        assert list(s.position) == [a for row in j.position for a in row] + j.head
        assert list(s.velocity[:24]) == [a for row in j.velocity for a in row]
        assert list(s.effort[:24]) == [a for row in j.effort for a in row]
        assert all(math.isnan(v) for v in [*s.velocity[24:], *s.effort[24:]])
        assert s.header.stamp.sec + s.header.stamp.nanosec / 1e9 == pytest.approx(j.stamp, abs=1e-9)
    tfs = decoded(out, "/tf")
    assert len(tfs) == len(transforms)
    last, recorded = tfs[-1].transforms, transforms[-1].transforms
    assert [(t.header.frame_id, t.child_frame_id) for t in last] == [(t.parent_frame_id, t.child_frame_id) for t in recorded]
    assert ("world", "base") in [(t.header.frame_id, t.child_frame_id) for t in last]
    for t, r in zip(last, recorded, strict=True):
        assert (t.transform.translation.x, t.transform.translation.y, t.transform.translation.z) == \
            (r.translation.x, r.translation.y, r.translation.z)
        assert (t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z, t.transform.rotation.w) == \
            (r.rotation.x, r.rotation.y, r.rotation.z, r.rotation.w)
        assert (t.header.stamp.sec, t.header.stamp.nanosec) == (r.timestamp.sec, r.timestamp.nsec)


def test_camera_frames_are_images_with_the_recorded_pixels(exported):
    with Recording(exported[0]) as rec:
        frames = [msg for _s, msg, _t in rec.messages("sim/camera")]
    images = decoded(exported[1], "/phasmid/lauron/sim/camera")
    assert len(images) == len(frames)
    for f, img in ((frames[0], images[0]), (frames[-1], images[-1])):
        assert (img.width, img.height, img.step, img.encoding, img.header.frame_id) == \
            (f.width, f.height, f.step, "rgb8", f.frame_id)
        assert bytes(img.data) == f.data


def test_other_channels_are_strings_of_the_recorded_json(exported):
    (path,) = exported[1].glob("*.mcap")
    with open(path, "rb") as f:
        strings = [dec.data for _s, _c, _m, dec in make_reader(f, decoder_factories=[DecoderFactory()])
                   .iter_decoded_messages(topics=["/phasmid/lauron/legs/leg_0/command"])]
    with Recording(exported[0]) as rec:
        commands = [msg for _s, msg, _t in rec.messages("legs/0/command")]
    assert [msgspec.json.decode(s, type=m.LegCommand) for s in strings] == commands
    robot = decoded(exported[1], "/robot_description")
    assert len(robot) == 1 and robot[0].data.startswith("<?xml") and "leg0_delta" in robot[0].data


# --- names and conversions ------------------------------------------------------------------------


@pytest.mark.parametrize(("suffix", "robot", "name"), [
    ("legs/0/command", "lauron", "/phasmid/lauron/legs/leg_0/command"),
    ("log/legs-motor", "lauron", "/phasmid/lauron/log/legs_motor"),
    ("control/cmd/braitenberg", "lauron", "/phasmid/lauron/control/cmd/braitenberg"),
    ("sim/imu", "2nd-bot", "/phasmid/phasmid_2nd_bot/sim/imu"),
    ("bundle/brain/legs--motor_", "lauron", "/phasmid/lauron/bundle/brain/legs_motor"),
    ("a/-/b", "lauron", "/phasmid/lauron/a/b"),
])
def test_phasmid_keys_become_valid_ros_names(suffix, robot, name):
    assert ros_topic_name(suffix, robot) == name
    assert ROS_NAME.match(name)


def test_channels_whose_ros_names_collide_get_numbered():
    channels = {s: Channel(f"phasmid/lauron/{s}", s, 1, "") for s in ("log/legs-motor", "log/legs_motor", "sim/joints")}
    names = [name for _s, _r, name in plan_topics(channels, "lauron")]
    assert names == ["/phasmid/lauron/log/legs_motor", "/phasmid/lauron/log/legs_motor_2", "/joint_states",
                     "/phasmid/lauron/sim/joint_targets"]


def test_joint_state_converts_to_26_named_joints_and_round_trips_through_cdr():
    ros = Ros2Messages()
    rows = [[0.1 * leg + 0.01 * j for j in range(4)] for leg in range(6)]
    msg = m.JointState(tick=7, stamp=0.07, position=rows, velocity=[[1.0, 2.0, 3.0, 4.0]] * 6,
                       effort=[[-1.0, 0.5, 0.0, 2.5]] * 6, target=[[0.0, 0.0, 1.5, -2.0]] * 6, head=[0.3, -0.2])
    back = ros.deserialize(ros.serialize(ros.joint_state(msg), JOINT_STATE), JOINT_STATE)
    assert back.name == R.all_joint_names() and back.name[:4] == ["leg0_delta", "leg0_alpha", "leg0_beta", "leg0_gamma"]
    assert back.position.tolist() == [a for row in rows for a in row] + [0.3, -0.2]
    assert len(back.position) == len(back.velocity) == len(back.effort) == 26
    assert back.velocity[:4].tolist() == [1.0, 2.0, 3.0, 4.0] and np.isnan(back.velocity[24:]).all()
    assert (back.header.stamp.sec, back.header.stamp.nanosec) == (0, 70_000_000)
    targets = ros.deserialize(ros.serialize(ros.joint_targets(msg), JOINT_STATE), JOINT_STATE)
    assert len(targets.name) == len(targets.position) == 24 and len(targets.velocity) == len(targets.effort) == 0


def test_frame_transforms_convert_to_a_tf_message_and_round_trip_through_cdr():
    ros = Ros2Messages()
    t = m.FrameTransform(timestamp=m.Time(sec=3, nsec=250_000_000), parent_frame_id="base", child_frame_id="leg0_coxa",
                         translation=m.Vector3(x=0.1, y=-0.2, z=0.3), rotation=m.Quaternion(x=0.0, y=0.0, z=0.6, w=0.8))
    back = ros.deserialize(ros.serialize(ros.tf_message(m.FrameTransforms(transforms=[t, t])), TF), TF)
    assert len(back.transforms) == 2
    ts = back.transforms[0]
    assert (ts.header.frame_id, ts.child_frame_id) == ("base", "leg0_coxa")
    assert (ts.header.stamp.sec, ts.header.stamp.nanosec) == (3, 250_000_000)
    assert (ts.transform.translation.x, ts.transform.translation.y, ts.transform.translation.z) == (0.1, -0.2, 0.3)
    assert (ts.transform.rotation.z, ts.transform.rotation.w) == (0.6, 0.8)


# --- bad input ------------------------------------------------------------------------------------


def _one_line_error(capsys, *words: str, started: bool = False) -> None:
    """stderr is one line naming the problem (after the "exporting ..." line once reading began)."""
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == (2 if started else 1), err
    assert err[-1].startswith("phasmid export: ") and all(w in err[-1] for w in words), err


def test_a_missing_or_non_mcap_recording_is_one_line(tmp_path, capsys):
    assert main_export(tmp_path / "nope.mcap", tmp_path / "out") == 1
    _one_line_error(capsys, "nope.mcap")
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all")
    assert main_export(junk, tmp_path / "out") == 1
    _one_line_error(capsys, "not an MCAP file")
    assert not (tmp_path / "out").exists()


def _tiny_recording(path: Path, joints_payload: bytes) -> Path:
    """An MCAP with one clock and one sim/joints message as the recorder writes them (JSON)."""
    with open(path, "wb") as f:
        w = McapWriter(f)
        w.start(profile="", library="test")
        sid = w.register_schema("phasmid.SimClock", "jsonschema", b"{}")
        clock = w.register_channel("phasmid/lauron/sim/clock", "json", sid)
        joints = w.register_channel("phasmid/lauron/sim/joints", "json", sid)
        w.add_message(clock, log_time=10, publish_time=0, data=json.dumps(
            {"tick": 0, "stamp": 0.0, "physics_dt": 0.002, "control_dt": 0.01, "mode": "lockstep"}).encode())
        w.add_message(joints, log_time=11, publish_time=0, data=joints_payload)
        w.finish()
    return path


def test_an_out_folder_that_is_not_empty_or_a_file_is_refused(tmp_path, capsys):
    rec = _tiny_recording(tmp_path / "run.mcap", json.dumps({"tick": 0, "stamp": 0.0}).encode())
    full = tmp_path / "full"
    full.mkdir()
    (full / "keep.txt").write_text("mine")
    assert main_export(rec, full) == 1
    _one_line_error(capsys, "not empty")
    assert [p.name for p in full.iterdir()] == ["keep.txt"]
    assert main_export(rec, full / "keep.txt") == 1
    _one_line_error(capsys, "not a folder")


def test_a_message_that_does_not_convert_is_one_line_and_leaves_no_half_bag(tmp_path, capsys):
    rec = _tiny_recording(tmp_path / "run.mcap", json.dumps({"tick": 0, "stamp": 0.0}).encode())  # no joint fields
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main_export(rec, empty) == 1
    _one_line_error(capsys, "sim/joints", "message 1", started=True)
    assert empty.is_dir() and not any(empty.iterdir())


def test_an_empty_folder_is_a_fine_out(tmp_path, capsys):
    ok = msgspec.json.encode(m.JointState(tick=0, stamp=0.0, position=[[0.0, 0.0, 1.5, -2.0]] * 6,
                                          velocity=[[0.0] * 4] * 6, effort=[[0.0] * 4] * 6,
                                          target=[[0.0, 0.0, 1.5, -2.0]] * 6, head=[0.0, 0.0]))
    rec = _tiny_recording(tmp_path / "run.mcap", ok)
    out = tmp_path / "bag"
    out.mkdir()
    assert main_export(rec, out) == 0
    printed = capsys.readouterr().out
    assert str(out) in printed and re.search(r"/joint_states\s+sensor_msgs/msg/JointState\s+1\b", printed)
    with Reader(out) as reader:
        assert {c.topic: c.msgcount for c in reader.connections} == {
            "/clock": 1, "/phasmid/lauron/sim/clock": 1, "/joint_states": 1, "/phasmid/lauron/sim/joint_targets": 1}
