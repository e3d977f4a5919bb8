"""Every service, on every topic it consumes: bad input is logged with key, path and value,
and the service keeps running."""

from __future__ import annotations

import pytest
from bus_client import BusClient

from phasmid.shared.recording.segments import segments_of

pytestmark = pytest.mark.e2e

# process (its node) -> the topics it consumes
CONSUMERS = {
    # one leg in this process: the others' behaviours are inputs too
    "legs-local": ["sim/joints", "sim/contacts", "patterns/motivation", "legs/4/behaviour"],
    "legs-motor": [f"legs/{i}/behaviour" for i in range(6)],
    "patterns": ["legs/3/behaviour", "control/drive", "sim/imu"],
    "control": ["sim/clock", "control/cmd/gamepad"],
    "experiment": ["sim/pose"],
    "braitenberg": ["sim/clock", "sim/camera"],
}
GARBAGE = [b'{"tick": "soon"}', b"\xff\xfe not json", b'{"tick": 1, "stamp": 0.01, "surprise": true}']


def test_every_consumed_topic_rejects_garbage_and_the_service_survives(procs):
    for name in CONSUMERS:
        extra = {"experiment": ("--experiment", "forward"), "legs-local": ("--legs", "0")}.get(name, ())
        procs.start(name, "phasmid.services", "--nodes", name, *extra, overrides=("time.mode=realtime",))
    procs.wait_alive(*CONSUMERS, timeout=60)
    bus = BusClient(procs.config())
    try:
        for topics in CONSUMERS.values():
            for topic in topics:
                for g in GARBAGE:
                    bus.put(topic, g)
        for name, topics in CONSUMERS.items():
            def rejected(name=name, topics=topics) -> set[str]:
                return {e.key.split("/", 2)[-1] for e in bus.logs(name) if e.event == "rejected_input"}

            assert bus.wait_for(lambda name=name, topics=topics: set(topics) <= rejected(name, topics), timeout=20), \
                f"{name} did not report bad input on {set(topics) - rejected()}"
            events = [e for e in bus.logs(name) if e.event == "rejected_input"]
            assert any(e.path == "$.tick" and e.value == '"soon"' for e in events), name
            assert any("malformed JSON" in e.message for e in events), name
            assert any("surprise" in e.message for e in events), name
        for name in CONSUMERS:
            assert procs.procs[name].poll() is None, f"{name} died:\n{procs.log(name)[-2000:]}"
    finally:
        bus.close()


def test_lockstep_services_and_the_recorder_reject_bad_bundles_and_keep_the_good_items(procs, tmp_path):
    """Bundles (shared/runtime/bundle.py) carry per-tick messages in lockstep runs: a malformed bundle, an
    item that is no per-tick topic and an item of the wrong shape are each named in a
    rejected_input event; the recorder still records the good item of the same bundle."""
    import json

    import msgspec
    from mcap.reader import make_reader

    from phasmid.shared.runtime.codec import encode
    from phasmid.shared.schema import messages as m

    out = tmp_path / "bad.mcap"
    procs.start("recorder", "phasmid.services", "--nodes", "recorder", "--out", str(out))
    procs.start("legs-motor", "phasmid.services", "--nodes", "legs-motor")
    procs.start("experiment", "phasmid.services", "--nodes", "experiment", "--experiment", "forward")
    procs.wait_alive("recorder", "legs-motor", "experiment", timeout=120)
    bus = BusClient(procs.config())
    good = encode(m.LegCommand(tick=0, stamp=0.0, leg=0, q=[0.0, 0.1, 0.2, 0.3]))
    try:
        bus.put("bundle/intruder/legs-local", b"\xff not json")
        bus.put("bundle/intruder/legs-local", b'{"tick": 0, "items": {"legs/0/behaviour": {"tick": "soon"}}}')
        bus.put("bundle/intruder/sim", b'{"tick": 0, "items": {"sim/camera": {}, "sim/pose": {"tick": 0}}}')
        bus.put("bundle/intruder/legs-motor", msgspec.json.encode(
            {"tick": 0, "items": {"legs/0/command": msgspec.Raw(good), "legs/0/spikes": {"surprise": 1}}}))

        def events(name: str) -> list[m.LogEvent]:
            return [e for e in bus.logs(name) if e.event == "rejected_input"]

        assert bus.wait_for(lambda: len(events("legs-motor")) >= 2 and len(events("experiment")) >= 2
                            and any(e.key.endswith("legs/0/spikes") for e in events("recorder")), timeout=20), \
            json.dumps({n: [e.message for e in events(n)] for n in ("legs-motor", "experiment", "recorder")})
        motor = events("legs-motor")
        assert any(e.key.endswith("bundle/intruder/legs-local") and "malformed JSON" in e.message for e in motor)
        assert any(e.key.endswith("legs/0/behaviour") and e.path == "$.tick" for e in motor)
        experiment = events("experiment")
        assert any(e.key.endswith("bundle/intruder/sim") and e.path == "$.items.sim/camera" for e in experiment)
        assert any(e.key.endswith("sim/pose") for e in experiment)
        assert any(e.key.endswith("bundle/intruder/sim") and e.path == "$.items.sim/camera" for e in events("recorder"))
        for name in ("recorder", "legs-motor", "experiment"):
            assert procs.procs[name].poll() is None, f"{name} died:\n{procs.log(name)[-2000:]}"
    finally:
        bus.close()
    assert procs.stop("recorder") == 0
    recorded = {}
    for path in segments_of(tmp_path / "bad.mcap"):
        with open(path, "rb") as f:
            for _s, channel, message in make_reader(f).iter_messages():
                recorded.setdefault(channel.topic, []).append(message.data)
    assert recorded["phasmid/lauron/legs/0/command"] == [good]  # the good item, byte for byte
    assert "phasmid/lauron/legs/0/spikes" not in recorded
    assert not [t for t in recorded if "/bundle/" in t]
