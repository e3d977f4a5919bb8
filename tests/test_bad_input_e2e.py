"""Every service, on every topic it consumes: bad input is logged with key, path and value,
and the service keeps running."""

from __future__ import annotations

import pytest
from bus_client import BusClient

pytestmark = pytest.mark.e2e

# process -> (module, topics it consumes)
CONSUMERS = {
    # one leg in this process: the others' behaviours are inputs too
    "legs-local": ("phasmid.services.legs.local", ["sim/joints", "sim/contacts", "patterns/motivation", "legs/4/behaviour"]),
    "legs-motor": ("phasmid.services.legs.motor", [f"legs/{i}/behaviour" for i in range(6)]),
    "patterns": ("phasmid.services.patterns", ["legs/3/behaviour", "control/drive", "sim/imu"]),
    "control": ("phasmid.services.control", ["sim/clock", "control/cmd/gamepad"]),
    "experiment": ("phasmid.services.experiment", ["sim/pose"]),
    "braitenberg": ("phasmid.services.braitenberg", ["sim/clock", "sim/camera"]),
}
GARBAGE = [b'{"tick": "soon"}', b"\xff\xfe not json", b'{"tick": 1, "stamp": 0.01, "surprise": true}']


def test_every_consumed_topic_rejects_garbage_and_the_service_survives(procs):
    for name, (module, _topics) in CONSUMERS.items():
        extra = {"experiment": ("--experiment", "forward"), "legs-local": ("--legs", "0")}.get(name, ())
        procs.start(name, module, *extra, overrides=("time.mode=realtime",))
    procs.wait_alive(*CONSUMERS, timeout=60)
    bus = BusClient(procs.config())
    try:
        for _name, (_module, topics) in CONSUMERS.items():
            for topic in topics:
                for g in GARBAGE:
                    bus.put(topic, g)
        for name, (_module, topics) in CONSUMERS.items():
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
