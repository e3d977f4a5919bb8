"""End to end through real processes: router, sim, recorder and a stand-still commander."""

from __future__ import annotations

import json
import time

import msgspec
import pytest
from bus_client import BusClient
from mcap.reader import make_reader

from phasmid.shared.recording.segments import segment_path
from phasmid.shared.runtime.bus import open_session
from phasmid.shared.schema import messages as m
from phasmid.shared.world import robot as R

pytestmark = pytest.mark.e2e

NO_CAMERA = ("sim.camera.enabled=false",)


def test_robot_stands_at_spec_height_and_every_key_is_recorded_with_a_schema(procs, tmp_path):
    out = tmp_path / "run.mcap"  # the recorder writes the recording under that name
    ticks = 250  # 2.5 s at 10 ms
    procs.start("recorder", "phasmid.services", "--nodes", "recorder", "--out", str(out))
    procs.start("legs-motor", "phasmid.services", "--nodes", "sweep", "--hold")
    procs.wait_alive("recorder", "legs-motor")
    procs.start("sim", "phasmid.services", "--nodes", "sim", overrides=(f"time.max_ticks={ticks}",))
    assert procs.wait_exit("sim", timeout=90) == 0, procs.log("sim")
    time.sleep(0.5)
    assert procs.stop("recorder") == 0, procs.log("recorder")

    with open(segment_path(out, 0), "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        counts = summary.statistics.channel_message_counts
        by_topic = {ch.topic: (cid, ch) for cid, ch in summary.channels.items()}
        for suffix in ["sim/clock", "sim/joints", "sim/contacts", "sim/pose"]:
            cid, ch = by_topic[f"phasmid/lauron/{suffix}"]
            assert counts[cid] == ticks + 1, f"{suffix}: {counts[cid]} messages for {ticks + 1} ticks"
        for i in range(6):
            # the commander runs one tick ahead of the sim (lag 1): ticks 0..251, each exactly once
            cid, ch = by_topic[f"phasmid/lauron/legs/{i}/command"]
            got = sorted(msgspec.json.decode(msg.data, type=m.LegCommand).tick
                         for _s, _c, msg in reader.iter_messages(topics=[ch.topic]))
            assert got == list(range(ticks + 2)), f"legs/{i}/command ticks {got[:3]}..{got[-3:]}"
        for topic, (_cid, ch) in by_topic.items():
            assert ch.schema_id != 0, f"{topic} has no schema"
            assert summary.schemas[ch.schema_id].encoding == "jsonschema"
        assert summary.schemas[by_topic["phasmid/lauron/sim/camera"][1].schema_id].name == "foxglove.RawImage"
        assert summary.schemas[by_topic["phasmid/lauron/sim/pose"][1].schema_id].name == "foxglove.PoseInFrame"
        cam_id = by_topic["phasmid/lauron/sim/camera"][0]
        assert counts[cam_id] == ticks // 10 + 1

        pose_at_2s = contacts_at_2s = None
        for _s, ch, msg in reader.iter_messages(topics=["phasmid/lauron/sim/pose", "phasmid/lauron/sim/contacts"]):
            if ch.topic.endswith("pose"):
                p = msgspec.json.decode(msg.data, type=m.BodyPose)
                if p.tick == 200:
                    pose_at_2s = p
            else:
                c = msgspec.json.decode(msg.data, type=m.FootContacts)
                if c.tick == 200:
                    contacts_at_2s = c
        assert pose_at_2s is not None and contacts_at_2s is not None
        assert abs(pose_at_2s.pose.position.z - R.standing_height()) <= 0.03
        assert abs(pose_at_2s.pose.position.z - 0.41) <= 0.03  # docs/robot.md: the standing height
        assert contacts_at_2s.contact == [True] * 6
        assert not contacts_at_2s.body_contact
        metadata = {md.name: md.metadata for md in reader.iter_metadata()}
        assert json.loads(metadata["run"]["config"])["bus"]["robot"] == "lauron"
        assert metadata["run"]["git_revision"]
        assert "recording_report" in metadata
        attachments = {a.name: a.data for a in reader.iter_attachments()}
        assert attachments["robot.urdf"].startswith(b"<?xml")
    assert "sim/clock" in procs.log("recorder")  # the per-channel report printed at stop


def _lockstep_commander(bus: BusClient, tick: int, legs: range) -> None:
    for i in legs:
        bus.put(f"legs/{i}/command", m.LegCommand(tick=tick, stamp=tick * 0.01, leg=i, q=list(R.STANDING_POSE)))


def test_sim_waits_for_a_missing_command_and_names_its_publisher(procs):
    procs.start("sim", "phasmid.services", "--nodes", "sim", overrides=(*NO_CAMERA, "time.stall_timeout=1.0"))
    procs.wait_alive("sim")
    bus = BusClient(procs.config())
    try:
        assert bus.wait_for(lambda: bus.count("sim/clock") >= 1)  # tick 0 (re-sent while the sim waits)
        _lockstep_commander(bus, 0, range(5))  # leg 5 missing
        sent = time.time()
        assert bus.wait_for(lambda: any(e.event == "stall" and e.wall > sent for e in bus.logs("sim")), timeout=10)
        stall = next(e for e in bus.logs("sim") if e.event == "stall" and e.wall > sent)
        assert "legs/5/command" in stall.message and "legs-motor" in stall.message
        assert "legs/4/command" not in stall.message  # only the missing one is named
        assert max(msgspec.json.decode(b, type=m.SimClock).tick for b in bus.samples["sim/clock"]) == 0
        _lockstep_commander(bus, 0, range(5, 6))
        assert bus.wait_for(lambda: bus.last("sim/clock", m.SimClock).tick == 1, timeout=10)
    finally:
        bus.close()


def test_a_blocked_lockstep_wait_wakes_itself_without_a_message_on_the_bus_and_stops_at_once(procs):
    """A lockstep wait blocks on its inputs' ring channel (shared/runtime/inbox.py); a watchdog wakes it
    every 0.1 s with a nudge meant for this session only, so the sim, with no commander at all,
    keeps re-sending tick 0 and reporting its stall, no other process ever sees a nudge, and a
    SIGTERM ends the blocked wait at once."""
    procs.start("sim", "phasmid.services", "--nodes", "sim", overrides=(*NO_CAMERA, "time.stall_timeout=0.5"))
    procs.wait_alive("sim")
    bus = BusClient(procs.config())
    try:
        assert bus.wait_for(lambda: bus.count("sim/clock") >= 3, timeout=10)  # re-sent every 0.25 s
        assert bus.wait_for(lambda: sum(e.event == "stall" for e in bus.logs("sim")) >= 2, timeout=10)
        with bus.cond:
            seen = {k: list(v) for k, v in bus.samples.items()}
    finally:
        bus.close()
    # the nudges (on legs/*/command's subscriptions: its own key, the bundles' bundle/inbox-nudge/<node>) stayed in the sim
    assert not any(k.startswith("legs/") or "/inbox-nudge" in k for k in seen), sorted(seen)
    assert all(payload for payloads in seen.values() for payload in payloads)  # no empty sample anywhere
    t0 = time.monotonic()
    assert procs.stop("sim") == 0
    assert time.monotonic() - t0 < 3.0, procs.log("sim")[-2000:]


def _record_run(procs, tmp_path, name: str, ticks: int) -> dict[str, list[bytes]]:
    out = tmp_path / f"{name}.mcap"
    procs.start(f"rec-{name}", "phasmid.services", "--nodes", "recorder", "--out", str(out))
    procs.start("legs-motor", "phasmid.services", "--nodes", "sweep", "--stand", "0.5", "--per-leg", "0.5", overrides=NO_CAMERA)
    procs.wait_alive(f"rec-{name}", "legs-motor")
    procs.start("sim", "phasmid.services", "--nodes", "sim", overrides=(*NO_CAMERA, f"time.max_ticks={ticks}"))
    assert procs.wait_exit("sim", 90) == 0
    procs.stop("legs-motor")
    time.sleep(0.3)
    procs.stop(f"rec-{name}")
    payloads: dict[str, list[bytes]] = {}
    with open(segment_path(out, 0), "rb") as f:
        for _s, ch, msg in make_reader(f).iter_messages(log_time_order=False):
            if "/sim/" in ch.topic:
                payloads.setdefault(ch.topic, []).append(msg.data)
    return payloads


def test_two_lockstep_runs_with_the_same_inputs_give_identical_sim_payloads(procs, tmp_path):
    a = _record_run(procs, tmp_path, "a", 400)
    b = _record_run(procs, tmp_path, "b", 400)
    assert len(a["phasmid/lauron/sim/joints"]) == 401
    for topic in ("sim/joints", "sim/pose", "sim/contacts", "sim/clock"):
        key = f"phasmid/lauron/{topic}"
        assert a[key] == b[key], f"{topic} differs between two identical runs"
    # the sweep really moved the joints, so the comparison is not between two still robots
    first = msgspec.json.decode(a["phasmid/lauron/sim/joints"][0], type=m.JointState)
    later = msgspec.json.decode(a["phasmid/lauron/sim/joints"][120], type=m.JointState)
    assert first.position != later.position


BAD_COMMANDS = {
    "malformed JSON": b'{"tick": 1, "stamp": ',
    "wrong type": json.dumps({"tick": 0, "stamp": 0.0, "leg": 2, "q": [0, 0, "high", -2.0]}).encode(),
    "out of range": json.dumps({"tick": 0, "stamp": 0.0, "leg": 9, "q": [0, 0, 1.5, -2.0]}).encode(),
    "unknown field": json.dumps({"tick": 0, "stamp": 0.0, "leg": 1, "q": [0, 0, 1.5, -2.0], "turbo": True}).encode(),
    "too few joints": json.dumps({"tick": 0, "stamp": 0.0, "leg": 1, "q": [0, 0, 1.5]}).encode(),
    "oversized": b'{"tick": 0, "pad": "' + b"x" * 5_000_000 + b'"}',
    "empty": b"",
}


def test_bad_leg_commands_are_logged_with_key_path_and_value_and_cost_nothing_else(procs, tmp_path):
    out = tmp_path / "bad.mcap"
    procs.start("recorder", "phasmid.services", "--nodes", "recorder", "--out", str(out))
    procs.start("sim", "phasmid.services", "--nodes", "sim", overrides=NO_CAMERA)
    procs.wait_alive("sim", "recorder")
    bus = BusClient(procs.config())
    try:
        assert bus.wait_for(lambda: bus.count("sim/clock") >= 1)
        for i, payload in enumerate(BAD_COMMANDS.values()):
            bus.put(f"legs/{i % 6}/command", payload)
        assert bus.wait_for(lambda: len([e for e in bus.logs("sim") if e.event == "rejected_input"]) >= len(BAD_COMMANDS))
        events = [e for e in bus.logs("sim") if e.event == "rejected_input"]
        by_path = {e.path: e for e in events}
        assert by_path["$.q[2]"].value == '"high"' and "legs/1/command" in by_path["$.q[2]"].key
        assert by_path["$.leg"].value == "9"
        assert any("turbo" in e.message for e in events)
        assert any("exceeds the limit" in e.message for e in events)
        assert any("malformed JSON" in e.message for e in events)
        # nothing was lost: a full set of valid commands still advances the sim
        _lockstep_commander(bus, 0, range(6))
        assert bus.wait_for(lambda: bus.last("sim/clock", m.SimClock).tick >= 1, timeout=10)
        assert procs.procs["sim"].poll() is None
        # the recorder refused the same garbage on its typed channel, and said so
        assert bus.wait_for(lambda: len([e for e in bus.logs("recorder") if e.event == "rejected_input"]) >= 5)
    finally:
        bus.close()
    procs.stop("sim")
    time.sleep(0.3)
    procs.stop("recorder")
    with open(segment_path(out, 0), "rb") as f:
        reader = make_reader(f)
        cmds = [msg for _s, ch, msg in reader.iter_messages() if ch.topic.endswith("/command")]
        logs = [msg for _s, ch, msg in reader.iter_messages() if "/log/" in ch.topic]
    assert len(cmds) == 6  # only the valid ones
    assert any(b"rejected_input" in msg.data for msg in logs)  # the log events are recorded


def test_world_queryable_adds_lists_removes_and_rejects_bad_requests(procs):
    procs.start("sim", "phasmid.services", "--nodes", "sim", overrides=(*NO_CAMERA, "time.mode=realtime", "sim.max_objects=2"))
    procs.wait_alive("sim")
    bus = BusClient(procs.config())
    try:
        box = {"op": "add", "object": {"name": "crate", "shape": "box", "size": [0.4, 0.4, 0.2], "position": [1.5, 0, 0.1]}}
        reply = msgspec.json.decode(bus.query("sim/world", json.dumps(box))[0], type=m.WorldReply)
        assert reply.ok and [o.name for o in reply.objects] == ["crate"]
        again = msgspec.json.decode(bus.query("sim/world", json.dumps(box))[0], type=m.WorldReply)
        assert not again.ok and "exists" in again.error
        bad = msgspec.json.decode(bus.query("sim/world", '{"op": "explode"}')[0], type=m.WorldReply)
        assert not bad.ok and "explode" in bad.error
        assert bus.wait_for(lambda: any(w.startswith(b'{"tick"') and b"added crate" in w
                                        for w in bus.samples.get("sim/world", [])))
        for name in ("second", "third"):  # the world holds at most sim.max_objects
            box["object"]["name"] = name
            added = msgspec.json.decode(bus.query("sim/world", json.dumps(box))[0], type=m.WorldReply)
        assert not added.ok and "the most it may (sim.max_objects)" in added.error
        for name in ("crate", "second"):
            gone = msgspec.json.decode(bus.query("sim/world", json.dumps({"op": "remove", "name": name}))[0],
                                       type=m.WorldReply)
        assert gone.ok and gone.objects == []
        assert any(e.event == "rejected_input" for e in bus.logs("sim"))
        assert bus.last("sim/clock", m.SimClock).mode == "realtime"
    finally:
        bus.close()


def test_a_sim_without_a_tick_limit_ignores_an_end_and_rejects_a_bad_one(procs):
    procs.start("sim", "phasmid.services", "--nodes", "sim", overrides=(*NO_CAMERA, "time.mode=realtime"))
    procs.wait_alive("sim")
    bus = BusClient(procs.config())
    try:
        bus.put("experiment/end", b'{"tick": 1, "stamp": 0.01, "end_tick": "now"}')
        bus.put("experiment/end", m.RunEnd(tick=1, stamp=0.01, end_tick=2, reason="test"))
        assert bus.wait_for(lambda: {"rejected_input", "end_ignored"} <= {e.event for e in bus.logs("sim")}, timeout=10)
        assert any(e.path == "$.end_tick" for e in bus.logs("sim") if e.event == "rejected_input")
        tick = bus.last("sim/clock", m.SimClock).tick
        assert bus.wait_for(lambda: bus.last("sim/clock", m.SimClock).tick > tick + 20, timeout=10)
        assert procs.procs["sim"].poll() is None
    finally:
        bus.close()


def test_every_payload_names_its_schema_in_the_zenoh_encoding(procs):
    encodings: dict[str, str] = {}
    with open_session(procs.config().bus) as session:
        sub = session.declare_subscriber("phasmid/lauron/**", lambda s: encodings.setdefault(
            str(s.key_expr).removeprefix("phasmid/lauron/"), str(s.encoding)))
        procs.start("legs-motor", "phasmid.services", "--nodes", "sweep", "--hold")
        procs.wait_alive("legs-motor")
        procs.start("sim", "phasmid.services", "--nodes", "sim", overrides=("time.max_ticks=20",))
        assert procs.wait_exit("sim", timeout=90) == 0, procs.log("sim")
        sub.undeclare()
    # per-tick topics travel in bundles (shared/runtime/bundle.py); the rest one sample per message
    assert encodings["bundle/sim/sim"] == "application/json;phasmid.Bundle"
    assert encodings["bundle/legs-motor/sweep"] == "application/json;phasmid.Bundle"
    assert encodings["sim/world"] == "application/json;phasmid.WorldState"
    assert encodings["log/sim"] == "application/json;phasmid.LogEvent"


def test_with_bundles_off_every_per_tick_payload_names_its_schema_in_the_zenoh_encoding(procs):
    encodings: dict[str, str] = {}
    off = ("bus.bundle=never",)
    with open_session(procs.config().bus) as session:
        sub = session.declare_subscriber("phasmid/lauron/**", lambda s: encodings.setdefault(
            str(s.key_expr).removeprefix("phasmid/lauron/"), str(s.encoding)))
        procs.start("legs-motor", "phasmid.services", "--nodes", "sweep", "--hold", overrides=off)
        procs.wait_alive("legs-motor")
        procs.start("sim", "phasmid.services", "--nodes", "sim", overrides=("time.max_ticks=20", *off))
        assert procs.wait_exit("sim", timeout=90) == 0, procs.log("sim")
        sub.undeclare()
    assert not [k for k in encodings if k.startswith("bundle/")], sorted(encodings)
    assert encodings["sim/joints"] == "application/json;phasmid.JointState"
    assert encodings["sim/pose"] == "application/json;foxglove.PoseInFrame"
    assert encodings["legs/0/command"] == "application/json;phasmid.LegCommand"


def test_a_subscriber_callback_keeps_its_python_thread_state_from_one_message_to_the_next(procs):
    """Callbacks run on zenoh's receive threads; a fresh Python thread state per message cost a
    16 KiB map and unmap each (shared/runtime/bus.py, keep_thread_state). A thread-local set in one
    callback is still there in the next only if the state was kept."""
    import threading

    from phasmid.shared.runtime.bus import subscribe

    cfg = procs.config()
    local = threading.local()
    seen = {"kept": 0, "fresh": 0}
    with open_session(cfg.bus) as rx, open_session(cfg.bus) as tx:
        def on_message(_key: str, _msg: m.SimClock) -> None:
            seen["kept" if getattr(local, "mark", False) else "fresh"] += 1
            local.mark = True

        subs = subscribe(rx, "phasmid/lauron/sim/clock", m.SimClock, on_message, lambda *_a: None, 1 << 20)
        time.sleep(0.5)
        for k in range(200):
            tx.put("phasmid/lauron/sim/clock", msgspec.json.encode(
                m.SimClock(tick=k, stamp=k * 0.01, physics_dt=0.002, control_dt=0.01, mode="lockstep")))
            time.sleep(0.001)
        deadline = time.monotonic() + 10
        while sum(seen.values()) < 200 and time.monotonic() < deadline:
            time.sleep(0.05)
        for sub in subs:
            sub.undeclare()
    assert sum(seen.values()) == 200
    assert seen["fresh"] <= 8 and seen["kept"] >= 192, seen  # once per receive thread at most


def test_the_sim_waits_for_the_run_s_recorder_so_the_recording_starts_at_tick_0(procs, tmp_path):
    """Services start side by side; with ``sim.start_after = ["recorder"]`` (what the launchers
    set) a recorder that comes up late still records the world's start and every tick."""
    over = (*NO_CAMERA, 'sim.start_after=["recorder"]', "time.max_ticks=200")
    bus = BusClient(procs.config())
    try:
        procs.start("legs-motor", "phasmid.services", "--nodes", "sweep", "--hold", overrides=over)
        procs.start("sim", "phasmid.services", "--nodes", "sim", overrides=over)
        procs.wait_alive("sim", "legs-motor")
        time.sleep(2.0)
        assert bus.count("sim/clock") == 0, "the sim ticked before the recorder was up"
        out = tmp_path / "late.mcap"
        procs.start("recorder", "phasmid.services", "--nodes", "recorder", "--out", str(out), overrides=over)
        assert procs.wait_exit("sim", timeout=90) == 0, procs.log("sim")
    finally:
        bus.close()
    procs.stop("recorder")
    with open(segment_path(out, 0), "rb") as f:
        reader = make_reader(f)
        ticks = [json.loads(msg.data)["tick"] for _s, ch, msg in reader.iter_messages()
                 if ch.topic.endswith("sim/clock")]
    with open(segment_path(out, 0), "rb") as f:
        worlds = [json.loads(msg.data) for _s, ch, msg in make_reader(f).iter_messages() if ch.topic.endswith("sim/world")]
    assert ticks[0] == 0 and ticks == sorted(set(ticks)) and len(ticks) == 201
    assert worlds and worlds[0]["reason"] == "start"


def test_a_service_exempts_its_start_up_objects_from_garbage_collection(procs):
    """Once announced, a process's modules and built models are frozen (shared/runtime/service.py,
    freeze_startup): a full collection in the loop no longer walks them. Its status says how many."""
    procs.start("legs-motor", "phasmid.services", "--nodes", "sweep", "--hold")
    procs.wait_alive("legs-motor")
    with open_session(procs.config().bus) as session:
        replies = [r.ok for r in session.get("phasmid/lauron/status/legs-motor", timeout=5.0) if r.ok is not None]
    assert replies
    gc_state = json.loads(replies[0].payload.to_string())["gc"]
    assert gc_state["frozen"] > 10_000, gc_state  # numpy, zenoh, msgspec and phasmid alone
    assert len(gc_state["collections"]) == 3
