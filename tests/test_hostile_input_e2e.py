"""Messages meant to wedge, take over or crash a run, sent to a live `phasmid up`: a tick far
ahead of the run's clock, messages of another run, payloads nested too deeply for any decoder,
stamps beyond MCAP's time. Each is rejected with a log event; the robot walks, no process dies, the recording
keeps every key."""

from __future__ import annotations

import time

import msgspec
import pytest
from bus_client import BusClient
from conftest import assert_nothing_left, body_x, command_forward, free_port, phasmid_up, stop_up
from mcap.reader import make_reader

from phasmid.shared.runtime.codec import encode
from phasmid.shared.schema import messages as m
from phasmid.shared.settings.config import build_config

pytestmark = pytest.mark.e2e

FAR_AHEAD = 10**12  # the largest tick the schema admits: valid, but no run's clock is there
DEEP = b"[" * 3000  # deeper than msgspec's recursion limit
MADE_UP = 300  # more than recorder.max_keys_per_topic and control.max_sources
STRAY_RUN = b"an-earlier-run"
STRAY_Q = [0.0, 0.77, 0.77, 0.77]


def _hostile(bus: BusClient) -> None:
    """Every hostile message of this test, on the keys the walking loop and the recorder use."""
    bus.put("legs/0/command", m.LegCommand(tick=FAR_AHEAD, stamp=1.0, leg=0, q=[0.0, 0.5, 0.5, 0.5], walking=False))
    joints = msgspec.json.decode(bus.samples["sim/joints"][-1], type=m.JointState)
    bus.put("sim/joints", msgspec.structs.replace(joints, tick=FAR_AHEAD))
    bus.put("bundle/intruder/sim", msgspec.json.encode(
        {"tick": FAR_AHEAD, "items": {"sim/joints": msgspec.Raw(encode(msgspec.structs.replace(joints, tick=FAR_AHEAD)))}}))
    bus.put("intruder/deep", DEEP)  # a key of no topic: the recorder decodes it untyped
    bus.put("legs/1/command", DEEP)
    bus.put("legs/1/command", b'{"tick": 5, "stamp": 1e300, "leg": 1, "q": [0, 0, 0, 0]}')
    bus.put("legs/1/command", b'{"tick": 5, "stamp": 2e10, "leg": 1, "q": [0, 0, 0, 0]}')  # past MCAP's uint64 ns
    # well-formed, on a tick the run is about to reach, but sent by a process of another run
    soon = msgspec.json.decode(bus.samples["sim/clock"][-1], type=m.SimClock).tick + 5
    for t in range(soon, soon + 5):
        bus.session.put(bus.keys.key("legs/0/command"), encode(m.LegCommand(tick=t, stamp=t * 0.01, leg=0, q=STRAY_Q)),
                        attachment=b"run=" + STRAY_RUN)
    made_up = encode(m.ControlCommand(direction="left", hold=86400.0))
    for i in range(MADE_UP):  # keys and command sources a sender makes up, each once
        bus.session.put(bus.keys.key(f"made/up/{i}"), b'{"x": 1}')
        bus.session.put(bus.keys.key(f"control/cmd/made-up-{i}"), made_up)


@pytest.mark.parametrize("mode", ["realtime", "lockstep"])
def test_a_tick_far_ahead_deep_nesting_and_huge_stamps_cost_nothing(tmp_path, mode):
    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    up, _banner = phasmid_up(tmp_path, port, "--deployment", "packed", *(["--lockstep"] if mode == "lockstep" else []))
    bus = BusClient(build_config(overrides=[f'bus.connect=["{ep}"]']))
    try:

        def clock() -> int:
            return bus.last("sim/clock", m.SimClock).tick

        assert bus.wait_for(lambda: bus.count("sim/pose") > 10 and bus.count("sim/joints") > 0, timeout=60)
        _hostile(bus)
        spoofed_at = clock()
        x0 = body_x(bus)
        command_forward(ep, 8)
        assert bus.wait_for(lambda: clock() > spoofed_at + 300, timeout=60), f"the clock stopped at {clock()}"
        time.sleep(2.0)
        assert body_x(bus) - x0 > 0.15, f"walked {body_x(bus) - x0:.3f} m after the hostile messages"

        def reasons(process: str) -> str:
            return "\n".join(e.message for e in bus.logs(process) if e.event == "rejected_input")

        assert bus.wait_for(lambda: "ahead of the run's clock" in reasons("sim"), timeout=10), reasons("sim")
        assert "ahead of the run's clock" in reasons("brain"), reasons("brain")
        assert "from another run (an-earlier-run" in reasons("sim"), reasons("sim")
        recorder = reasons("recorder")
        for what in ("legs/0/command", "sim/joints"):
            assert f"{what}: tick {FAR_AHEAD} is ahead of the run's clock" in recorder, recorder
        assert "intruder/deep: nested too deeply" in recorder, recorder
        assert "legs/0/command: from another run (an-earlier-run" in recorder, recorder
        assert "legs/1/command: Expected `object`, got `array`" in recorder, recorder
        assert "at $.stamp (value 1e300)" in recorder and "at $.stamp (value 20000000000.0)" in recorder, recorder
        assert [e.value for e in bus.logs("launcher") if e.event == "restart"] == [], "a process died"
        assert up.poll() is None
    finally:
        stop_up(up, bus)
    assert_nothing_left(port)
    ticks: dict[str, list[int]] = {"legs/0/command": [], "sim/joints": []}
    unlisted: set[str] = set()
    with open(tmp_path / "run" / "run.mcap", "rb") as f:  # closed with its footer: the recorder lived
        reader = make_reader(f)
        channels = [c.topic for c in reader.get_summary().channels.values()]
        for _s, channel, message in reader.iter_messages():
            suffix = channel.topic.split("/", 2)[-1]
            if suffix in ticks:
                ticks[suffix].append(msgspec.json.decode(message.data)["tick"])
                assert msgspec.json.decode(message.data).get("q") != STRAY_Q, "another run's command was recorded"
            elif suffix == "recording/unlisted":
                unlisted.add(msgspec.json.decode(message.data, type=m.UnlistedSample).key)
    sources = [c for c in channels if "/control/cmd/" in c]
    assert len(sources) <= 64 and len(channels) < 120, f"{len(channels)} channels"
    assert len(unlisted) >= 2 * MADE_UP - 64 and "phasmid/lauron/made/up/0" in unlisted
    for suffix, seen in ticks.items():
        assert max(seen) < FAR_AHEAD, f"{suffix}: the spoofed tick was recorded"
        assert len([t for t in seen if t > spoofed_at]) > 200, f"{suffix}: the real ticks after the spoof are missing"
