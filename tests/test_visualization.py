"""Foxglove 3D and the live-view bridge, in process: transforms from the URDF and the measured
joints, the scene, log lines, the bridge's forwarding, and the layout's paths against the schemas."""

from __future__ import annotations

import json
import math

import msgspec
import numpy as np
import pytest
from foxglove_schemas import descriptor, parse_path, problems, resolves

from phasmid.cli.commands import layout as L
from phasmid.services.view.bridge import Bridge
from phasmid.shared.recording import visualization as V
from phasmid.shared.schema import messages as m
from phasmid.shared.schema.topics import TOPICS, topic_for
from phasmid.shared.world import robot as R
from phasmid.shared.world.geometry import rpy_quaternion

P = "phasmid/lauron/"


def joints(tick: int, q: np.ndarray | None = None, head: tuple[float, float] = (0.0, 0.0)) -> m.JointState:
    q = np.tile(R.STANDING_POSE, (6, 1)) if q is None else q
    zero = [[0.0] * 4 for _ in range(6)]
    return m.JointState(tick=tick, stamp=tick * 0.01, position=q.tolist(), velocity=zero, effort=zero,
                        target=q.tolist(), head=list(head))


def pose(tick: int, x: float = 0.3, yaw: float = 0.4) -> m.BodyPose:
    return m.BodyPose(tick=tick, stamp=tick * 0.01, timestamp=m.Time.from_seconds(tick * 0.01),
                      pose=m.Pose(position=m.Vector3(x=x, y=0.1, z=0.42),
                                  orientation=m.Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))),
                      linear_velocity=m.Vector3(x=0, y=0, z=0), angular_velocity=m.Vector3(x=0, y=0, z=0))


def _matrix(q: m.Quaternion) -> np.ndarray:
    x, y, z, w = q.x, q.y, q.z, q.w
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def frames(ft: m.FrameTransforms) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Every frame's rotation and position in the root of the tree (world when the pose is in)."""
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for t in ft.transforms:
        parent = out.get(t.parent_frame_id, (np.eye(3), np.zeros(3)))
        r = _matrix(t.rotation)
        out[t.child_frame_id] = (parent[0] @ r, parent[1] + parent[0] @ np.array([t.translation.x, t.translation.y,
                                                                                   t.translation.z]))
    return out


@pytest.fixture(scope="module")
def model() -> V.UrdfModel:
    return V.UrdfModel.parse(R.urdf())


def test_transforms_from_the_measured_joints_put_each_foot_where_the_leg_kinematics_do(model):
    rng = np.random.default_rng(7)
    for _ in range(5):
        q = np.array(R.STANDING_POSE) + rng.uniform(-0.6, 0.6, (6, 4))
        f = frames(V.link_transforms(model, joints(1, q), None))
        feet = R.feet_in_body_frame(q)
        for i in range(6):
            rot, pos = f[f"leg{i}_shank"]
            assert np.allclose(pos + rot @ np.array([R.FOOT_CENTRE, 0, 0]), feet[i], atol=1e-5)


def test_transforms_place_the_base_in_the_world_from_the_pose_and_the_camera_looks_ahead(model):
    f = frames(V.link_transforms(model, joints(3), pose(3, x=0.3, yaw=0.4)))
    rot, pos = f["base"]
    assert np.allclose(pos, [0.3, 0.1, 0.42])
    assert np.isclose(np.arctan2(rot[1, 0], rot[0, 0]), 0.4)
    cam_rot, _ = f[V.CAMERA_FRAME]
    assert np.allclose(cam_rot[:, 2], rot[:, 0], atol=1e-9)  # optical z = the body's forward with the head straight
    assert {"world"} == {t.parent_frame_id for t in V.link_transforms(model, joints(3), pose(3)).transforms} - set(f)


def test_every_link_of_the_urdf_gets_a_transform_and_every_visual_a_primitive(model):
    ft = V.link_transforms(model, joints(0), pose(0))
    children = {t.child_frame_id for t in ft.transforms}
    assert {j.child for j in model.joints} <= children and "base" in children
    scene = V.robot_scene(model, 0.0)
    assert sum(len(e.cubes) + len(e.spheres) + len(e.cylinders) for e in scene.entities) == len(model.visuals) > 24
    assert all(e.frame_locked and e.frame_id in children for e in scene.entities)


def test_a_urdf_that_is_not_one_is_refused_with_the_reason():
    with pytest.raises(ValueError, match="not XML"):
        V.UrdfModel.parse("<robot")
    with pytest.raises(ValueError, match="root element"):
        V.UrdfModel.parse("<html/>")


def test_pairing_joins_joints_and_pose_of_one_tick_in_either_order_and_forgets_stale_halves():
    pair = V.TickPairing()
    assert pair.joints(joints(5)) is None
    got = pair.pose(pose(5))
    assert got is not None and got[0].tick == got[1].tick == 5
    assert pair.pose(pose(6)) is None
    assert pair.joints(joints(6)) is not None
    assert pair.joints(joints(7)) is None
    pair.joints(joints(7 + V.PAIRING_WINDOW + 1))
    assert pair.pose(pose(7)) is None  # its joints were dropped as stale


def test_pairing_keeps_a_bounded_number_of_halves_when_ticks_keep_decreasing():
    pair = V.TickPairing()
    for t in range(10_000, 0, -1):  # each older than the last: none is ever "stale"
        pair.joints(joints(t))
    assert len(pair._joints) <= 2 * V.PAIRING_WINDOW


def test_world_objects_become_primitives_of_their_shape_and_size_replacing_the_previous_scene():
    world = m.WorldState(tick=0, stamp=0.0, ground_friction=1.0, objects=[
        m.WorldObject(name="box", shape="box", size=[0.1, 0.2, 0.3], position=[1, 0, 0.15]),
        m.WorldObject(name="can", shape="cylinder", size=[0.05, 0.05, 0.2], position=[0, 1, 0.1], color=[1, 0, 0, 1]),
        m.WorldObject(name="ball", shape="sphere", size=[0.1, 0.1, 0.1], position=[0, -1, 0.1]),
    ])
    s = V.world_scene(world)
    assert s.deletions[0].type == 1
    box, can, ball = s.entities
    assert (box.cubes[0].size.x, box.cubes[0].size.z) == (0.1, 0.3)
    assert (can.cylinders[0].size.x, can.cylinders[0].size.z, can.cylinders[0].color.r) == (0.1, 0.2, 1.0)
    assert ball.spheres[0].size.y == 0.2


def test_world_objects_keep_their_roll_pitch_and_yaw_in_the_scene():
    world = m.WorldState(tick=0, stamp=0.0, ground_friction=1.0, objects=[
        m.WorldObject(name="ramp", shape="box", size=[1.0, 2.0, 0.1], position=[1, 0, 0.1], roll=0.1, pitch=-0.26, yaw=0.5),
    ])
    q = V.world_scene(world).entities[0].cubes[0].pose.orientation
    w, x, y, z = rpy_quaternion(0.1, -0.26, 0.5)
    assert (q.x, q.y, q.z, q.w) == pytest.approx((x, y, z, w))


def test_log_events_become_foxglove_log_lines_with_their_level_and_process():
    ev = m.LogEvent(process="sim", level="warning", event="stall", message="waited", key="phasmid/x")
    log = V.foxglove_log(ev, 1.5)
    assert (log.level, log.name, log.timestamp.sec) == (3, "sim", 1)
    assert "stall" in log.message and "phasmid/x" in log.message


@pytest.mark.parametrize("suffix", ["viz/transforms", "viz/robot", "viz/world", "viz/log"])
def test_derived_messages_match_foxglove_s_own_schema(model, suffix):
    deriver = V.SceneDeriver(R.urdf())
    out = dict(deriver.offer("sim/joints", joints(2)) + deriver.offer("sim/pose", pose(2)))
    out.update(deriver.offer("sim/world", m.WorldState(tick=0, stamp=0.0, ground_friction=1.0, objects=[
        m.WorldObject(name="b", shape="box", size=[0.1, 0.1, 0.1], position=[1, 0, 0.05])])))
    out.update(deriver.offer("log/sim", m.LogEvent(process="sim", level="info", event="e", message="m")))
    out["viz/robot"] = deriver.robot()
    msg = out[suffix]
    name = topic_for(suffix).type.schema_name
    assert problems(json.loads(msgspec.json.encode(msg)), descriptor(name)) == []


def test_the_schema_check_catches_what_foxglove_would_not_read():
    bad = {"transforms": [{"parent_frame_id": 3, "child": "x", "timestamp": {"sec": 1.5}}]}
    found = problems(bad, descriptor("foxglove.FrameTransforms"))
    assert len(found) == 3 and any("child" in p for p in found)


class FakeChannel:
    def __init__(self) -> None:
        self.sent: list[bytes] = []

    def log(self, msg: bytes, *, log_time: int | None = None) -> None:
        self.sent.append(msg)

    def has_sinks(self) -> bool:
        return True


def bridge() -> tuple[Bridge, dict[str, FakeChannel], list[str]]:
    made: dict[str, FakeChannel] = {}
    rejected: list[str] = []

    def make(topic: str, schema_name: str, schema: bytes) -> FakeChannel:
        made[topic] = FakeChannel()
        return made[topic]

    return Bridge("lauron", R.urdf(), make, 1_000_000, on_reject=lambda k, why: rejected.append(why.describe())), made, rejected


def test_the_bridge_forwards_payloads_unchanged_and_derives_transforms_once_per_tick():
    b, made, _ = bridge()
    raw = {k: msgspec.json.encode(v) for k, v in (("sim/joints", joints(4)), ("sim/pose", pose(4)))}
    b.offer(P + "sim/pose", raw["sim/pose"], 1)
    b.offer(P + "sim/joints", raw["sim/joints"], 2)
    b.offer(P + "legs/0/command", b'{"tick":4}', 3)  # not read: forwarded as it came
    assert made[P + "sim/pose"].sent == [raw["sim/pose"]] and made[P + "sim/joints"].sent == [raw["sim/joints"]]
    assert made[P + "legs/0/command"].sent == [b'{"tick":4}']
    assert len(made[P + "viz/transforms"].sent) == 1 and len(made[P + "viz/joints"].sent) == 1


def test_the_bridge_drops_invalid_joints_with_the_reason_and_skips_replayed_viz_keys():
    b, made, rejected = bridge()
    b.offer(P + "sim/joints", b'{"tick": "x"}', 1)
    b.offer(P + "viz/transforms", b'{"transforms": []}', 1)
    b.offer("phasmid/other/sim/joints", msgspec.json.encode(joints(1)), 1)
    assert rejected and "tick" in rejected[0]
    assert made[P + "sim/joints"].sent == [] and made[P + "viz/transforms"].sent == []
    assert "phasmid/other/sim/joints" not in made
    assert b.counts.skipped_viz == 1 and b.counts.forwarded == 0


def test_the_bridge_shows_a_re_sent_tick_once_and_derives_it_once():
    b, made, _ = bridge()
    for _ in range(3):  # a participant that waits re-sends its last ticks
        b.offer(P + "sim/pose", msgspec.json.encode(pose(4)), 1)
        b.offer(P + "sim/joints", msgspec.json.encode(joints(4)), 1)
        b.offer(P + "legs/0/command", b'{"tick":4}', 1)
    assert len(made[P + "sim/joints"].sent) == 1 and len(made[P + "legs/0/command"].sent) == 1
    assert len(made[P + "viz/transforms"].sent) == 1 and b.counts.duplicates == 6


def test_a_urdf_with_wrong_number_counts_is_refused_and_the_robot_in_use_stays():
    deriver = V.SceneDeriver(R.urdf())
    with pytest.raises(ValueError, match="numbers"):
        leg0 = R.LEGS[0].mount  # the first leg's mount: a joint origin, now with two numbers
        deriver.set_urdf(R.urdf().replace(f'xyz="{leg0[0]:.6g} {leg0[1]:.6g} {leg0[2]:.6g}"',
                                          f'xyz="{leg0[0]:.6g} {leg0[1]:.6g}"', 1))
    assert deriver.urdf_text == R.urdf() and deriver.offer("sim/pose", pose(1)) == []
    assert deriver.offer("sim/joints", joints(1))  # still derives with the model in use


def test_quaternions_keep_the_axis_of_half_turns():
    for axis in ([1.0, -1.0, 0.0], [0.0, 1.0, 1.0], [1.0, 0.0, 0.0]):
        a = np.array(axis) / np.linalg.norm(axis)
        r = 2 * np.outer(a, a) - np.eye(3)  # a half turn about a
        q = V.quaternions(r)[0]
        assert np.allclose(np.abs(q[:3]), np.abs(a)) and np.isclose(q[3], 0.0, atol=1e-12)
        assert np.allclose(_matrix(m.Quaternion(x=q[0], y=q[1], z=q[2], w=q[3])), r)


def test_the_bridge_makes_every_declared_channel_at_start_so_clients_see_them_all_on_connect():
    _b, made, _ = bridge()
    assert {P + "sim/pose", P + "viz/transforms", P + "legs/5/spikes", P + "braitenberg/neurons"} <= set(made)
    assert not [t for t in made if "*" in t]


def test_the_deriver_can_thin_the_per_tick_channels_to_every_nth_tick():
    deriver = V.SceneDeriver(R.urdf(), every=2)
    got = [s for t in range(6) for s, _ in deriver.offer("sim/pose", pose(t)) + deriver.offer("sim/joints", joints(t))]
    assert got.count("viz/transforms") == 3 and got.count("viz/joints") == 3  # ticks 0, 2, 4


def test_the_bridge_resends_the_robot_and_the_world_for_clients_that_join_later():
    b, made, _ = bridge()
    b.offer(P + "sim/world", msgspec.json.encode(m.WorldState(tick=0, stamp=0.0, ground_friction=1.0, objects=[])), 1)
    b.resend_static(2)
    b.resend_static(3)
    assert len(made[P + "viz/robot"].sent) == 2 and len(made[P + "viz/world"].sent) == 3


def test_the_shipped_layout_is_the_generated_one():
    assert L.SHIPPED.read_text() == L.layout_json("lauron")


@pytest.mark.parametrize("robot", ["lauron", "other_robot"])
def test_every_plot_path_follows_the_message_path_syntax_and_resolves_in_its_recorded_schema(robot):
    paths = [p for series in L.plot_paths(robot).values() for p, _label in series]
    text = L.layout_json(robot)
    assert paths and all(json.dumps(p)[1:-1] in text for p in paths)
    for p in paths:
        topic, parts = parse_path(p)
        assert topic.startswith(f"phasmid/{robot}/")
        t = topic_for(topic.removeprefix(f"phasmid/{robot}/"))
        assert t is not None, p
        assert resolves(m.json_schema(t.type), parts), p
    assert "lauron" not in text or robot == "lauron"


def test_the_path_check_refuses_two_indices_on_one_field_and_unknown_fields():
    with pytest.raises(ValueError):
        parse_path('"phasmid/lauron/sim/joints".position[0][2]')
    _topic, parts = parse_path('"phasmid/lauron/sim/pose".pose.position.w')
    assert not resolves(m.json_schema(m.BodyPose), parts)


def test_every_layout_topic_is_a_declared_topic_of_the_robot():
    layout = json.loads(L.layout_json("lauron"))
    found = set()

    def walk(node):
        if isinstance(node, dict):
            for k, v in node.items():
                if isinstance(k, str) and k.startswith("phasmid/"):
                    found.add(k)
                if isinstance(v, str) and v.startswith("phasmid/"):
                    found.add(v)
                walk(v)
        elif isinstance(node, list):
            for v in node:
                walk(v)

    walk(layout)
    assert found and all(topic_for(t.removeprefix("phasmid/lauron/")) for t in found)
    assert {t.pattern for t in TOPICS if t.derived} >= {"viz/transforms", "viz/robot", "viz/world", "viz/log"}


def test_recent_ticks_know_a_copy_within_the_window_and_anything_older():
    from phasmid.shared.runtime.recent_ticks import RecentTicks

    r = RecentTicks(window=4)
    assert [r.seen(t) for t in (0, 1, 1, 3, 2, 0)] == [False, False, True, False, False, True]
    assert [r.seen(t) for t in (8, 4, 5, 9)] == [False, True, False, False]


@pytest.mark.parametrize("keep_bytes", [32_000_000, 3_000])  # all kept to the close; derived every few ticks
def test_viz_derived_at_the_segment_s_close_are_the_ones_derived_live(keep_bytes):
    import io

    from mcap.reader import make_reader

    from phasmid.services.recorder.recording import Recording

    rng = np.random.default_rng(0)
    prefix = "phasmid/lauron/"
    samples = []
    for tick in range(40):
        q = np.tile(R.STANDING_POSE, (6, 1)) + rng.normal(0, 0.05, (6, 4))
        samples.append(("sim/pose", pose(tick, x=0.01 * tick)) if tick % 3 else ("sim/joints", joints(tick, q)))
        samples.append(("sim/joints", joints(tick, q)) if tick % 3 else ("sim/pose", pose(tick, x=0.01 * tick)))
        if tick == 17:
            samples.append(("log/sim", m.LogEvent(process="sim", level="info", event="x", message="a line", wall=1.0)))

    def recorded(viz_at: str) -> dict[str, list[tuple[int, int, bytes]]]:
        buf = io.BytesIO()
        rec = Recording(buf, "lauron", viz=V.SceneDeriver(R.urdf(), 2), viz_at=viz_at, viz_keep_bytes=keep_bytes)
        for i, (suffix, msg) in enumerate(samples):
            assert rec.add(prefix + suffix, msgspec.json.encode(msg), 1_000 + i)
        rec.finish()
        out: dict[str, list[tuple[int, int, bytes]]] = {}
        for _s, c, msg in make_reader(io.BytesIO(buf.getvalue())).iter_messages(log_time_order=True):
            if c.topic != prefix + "viz/robot":  # written at the start, with the wall clock
                out.setdefault(c.topic, []).append((msg.log_time, msg.publish_time, msg.data))
        return out

    live, later = recorded("live"), recorded("close")
    assert len(live[prefix + "viz/transforms"]) == 20 and len(live[prefix + "viz/log"]) == 1
    assert later == live


def _viz_samples() -> list[tuple[str, m.Message]]:
    rng = np.random.default_rng(2)
    out: list[tuple[str, m.Message]] = []
    for tick in range(30):
        q = np.tile(R.STANDING_POSE, (6, 1)) + rng.normal(0, 0.05, (6, 4))
        out += [("sim/joints", joints(tick, q)), ("sim/pose", pose(tick, x=0.01 * tick))]
    return out


def test_a_killed_recorder_s_segment_gets_its_per_tick_viz_from_recover(tmp_path):
    import io

    from mcap.reader import make_reader

    from phasmid.services.recorder.recording import Recording
    from phasmid.shared.recording.recover import recover

    def record(viz_at: str, finish: bool) -> bytes:
        buf = io.BytesIO()
        rec = Recording(buf, "lauron", viz=V.SceneDeriver(R.urdf(), 2), viz_at=viz_at)
        for i, (suffix, msg) in enumerate(_viz_samples()):
            rec.add(P + suffix, msgspec.json.encode(msg), 1_000 + i)
        rec.finish() if finish else rec.flush()  # not finished: what a SIGKILL leaves
        return buf.getvalue()

    def per_tick_viz(data: bytes) -> dict[str, list[tuple[int, int, bytes]]]:
        out: dict[str, list[tuple[int, int, bytes]]] = {}
        for _s, c, msg in make_reader(io.BytesIO(data)).iter_messages(log_time_order=True):
            if c.topic in (P + "viz/transforms", P + "viz/joints"):
                out.setdefault(c.topic, []).append((msg.log_time, msg.publish_time, msg.data))
        return out

    killed = tmp_path / "killed.mcap"
    killed.write_bytes(record("close", finish=False))
    res = recover(killed, tmp_path / "recovered.mcap")
    live = per_tick_viz(record("live", finish=True))
    assert res.derived == 30 and len(live[P + "viz/transforms"]) == 15
    assert per_tick_viz((tmp_path / "recovered.mcap").read_bytes()) == live
    # a segment that has its per-tick viz keeps them as they are: nothing derived twice
    whole = tmp_path / "whole.mcap"
    whole.write_bytes(record("live", finish=False))
    assert recover(whole, tmp_path / "again.mcap").derived == 0
