"""``phasmid replay``: a recording is published again, in order, with its timing (scaled), to our
client and to zenoh's own CLI; ``phasmid replay --check`` runs one layer against a recording."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import msgspec
import pytest
from bus_client import BusClient
from mcap.reader import make_reader
from mcap.writer import Writer

from phasmid.shared.recording.segments import segments_of
from phasmid.shared.schema import messages as m
from phasmid.shared.settings.config import build_config
from phasmid.shared.settings.run_config import serve

pytestmark = pytest.mark.e2e

TICKS = 11  # 0.1 s apart in recorded time: 1 s from the first to the last


def _segment(path, ticks: range, offset_s: float) -> list[bytes]:
    payloads = []
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        clock = w.register_channel(topic="phasmid/lauron/sim/clock", message_encoding="json", schema_id=0)
        log = w.register_channel(topic="phasmid/lauron/log/sim", message_encoding="json", schema_id=0)
        for t in ticks:
            data = msgspec.json.encode(m.SimClock(tick=t, stamp=round(t * 0.1, 3), physics_dt=0.002, control_dt=0.01, mode="lockstep"))
            ns = int((offset_s + t * 0.1) * 1e9)
            w.add_message(clock, log_time=ns, publish_time=ns, data=data)
            w.add_message(log, log_time=ns, publish_time=ns, data=b'{"event": "x"}')
            payloads.append(data)
        w.finish()
    return payloads


def test_replay_publishes_the_segments_in_order_scaled_in_time_and_only_the_chosen_keys(procs, tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    expected = _segment(run / "run.mcap", range(0, 6), 0.0) + _segment(run / "run.001.mcap", range(6, TICKS), 0.0)
    bus = BusClient(procs.config())
    try:
        t0 = time.monotonic()
        r = subprocess.run([sys.executable, "-m", "phasmid.cli.main", "replay", str(run), "--rate", "2",
                            "--topics", "sim/**", "--router", procs.endpoint], capture_output=True, text=True, timeout=60)
        took = time.monotonic() - t0
        assert r.returncode == 0, r.stdout + r.stderr
        assert f"replayed {TICKS} messages over 1.0 s of recorded time" in r.stdout
        assert bus.wait_for(lambda: bus.count("sim/clock") == TICKS, timeout=10)
        assert bus.samples["sim/clock"] == expected  # the recorded payloads, in recorded order
        assert bus.count("log/sim") == 0  # --topics left it out
        assert took >= 0.45  # 1 s of recording at 2x cannot go out faster than 0.5 s
    finally:
        bus.close()


def test_replay_without_a_router_publishes_on_a_bus_of_its_own_and_says_where(procs, tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    _segment(run / "run.mcap", range(0, TICKS), 0.0)
    live = BusClient(procs.config())  # a live robot's bus: the replay must not reach it
    r = subprocess.Popen([sys.executable, "-m", "phasmid.cli.main", "replay", str(run), "--loop", "--rate", "4"],
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    own = None
    try:
        first = r.stdout.readline()
        found = re.search(r"a bus of its own on (tcp/127\.0\.0\.1:\d+)", first)
        assert found, first
        own = BusClient(build_config(overrides=[f'bus.connect=["{found.group(1)}"]']))
        assert own.wait_for(lambda: own.count("sim/clock") >= TICKS, timeout=20), "nothing on the replay's own bus"
        assert live.count("sim/clock") == 0
    finally:
        r.send_signal(signal.SIGINT)
        r.communicate(timeout=20)
        live.close()
        if own is not None:
            own.close()
    assert r.returncode == 0


def test_replay_refuses_a_bus_that_serves_a_run(procs, tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    _segment(run / "run.mcap", range(0, TICKS), 0.0)
    cfg = procs.config()
    live = BusClient(cfg)
    serving = serve(live.session, cfg)  # as a launcher that owns a run does
    try:
        r = subprocess.run([sys.executable, "-m", "phasmid.cli.main", "replay", str(run), "--router", procs.endpoint],
                           capture_output=True, text=True, timeout=60)
        assert r.returncode == 2, r.stdout + r.stderr
        assert "serves a run" in r.stderr and "Leave out --router" in r.stderr
        time.sleep(0.5)
        assert live.count("sim/clock") == 0
    finally:
        serving.undeclare()
        live.close()


# --- a real run: replay to zenoh's own CLI, and one layer checked against the recording -------------------


@pytest.fixture(scope="module")
def recorded_run(tmp_path_factory) -> Path:
    """A 3 s lockstep `phasmid run forward` (camera off): its recording's segment."""
    run_dir = tmp_path_factory.mktemp("replay_run") / "run"
    r = subprocess.run([sys.executable, "-m", "phasmid.cli.main", "run", "forward", "--duration", "3",
                        "--run-dir", str(run_dir), "--set", "sim.camera.enabled=false"],
                       capture_output=True, text=True, timeout=600)
    segments = segments_of(run_dir / "run.mcap")
    assert segments, r.stdout + r.stderr
    return segments[0]


def _payloads(path: Path, topic: str) -> list[bytes]:
    with open(path, "rb") as f:
        return [msg.data for _s, _c, msg in make_reader(f).iter_messages(topics=[topic], log_time_order=True)]


def test_a_replayed_run_reaches_zenoh_s_own_cli_subscriber_on_sim_pose_and_leaves_out_the_derived_viz(
        procs, recorded_run):
    zenoh_cli = Path(sys.executable).with_name("zenoh")
    sub = subprocess.Popen([str(zenoh_cli), "--mode", "client", "--connect", procs.endpoint, "subscribe",
                            "-k", "phasmid/lauron/sim/pose", "--decoder", "text"],
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                           env={**os.environ, "PYTHONUNBUFFERED": "1"})  # its lines reach us before it is stopped
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(iter(sub.stdout.readline, "")), daemon=True)
    reader.start()
    bus = BusClient(procs.config())
    recorded = _payloads(recorded_run, "phasmid/lauron/sim/pose")
    try:
        deadline = time.monotonic() + 30
        while not lines and time.monotonic() < deadline:  # the CLI is subscribed once it prints a probe
            bus.put("sim/pose", b'{"probe": true}')
            time.sleep(0.3)
        assert lines, "the zenoh CLI never received a probe"
        probes = len(lines)
        time.sleep(0.5)
        r = subprocess.run([sys.executable, "-m", "phasmid.cli.main", "replay", str(recorded_run), "--rate", "4",
                            "--router", procs.endpoint], capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, r.stdout + r.stderr
        assert bus.wait_for(lambda: bus.count("sim/pose") >= len(recorded), timeout=20)
        assert not [k for k in bus.samples if k.startswith("viz/")]  # derived: a view derives them again
        deadline = time.monotonic() + 10
        while len([x for x in lines if '"tick"' in x]) < len(recorded) and time.monotonic() < deadline:
            time.sleep(0.2)
    finally:
        sub.terminate()
        sub.wait(timeout=10)
        bus.close()
    got = [x for x in lines[probes:] if '"tick"' in x]
    assert len(got) == len(recorded), "".join(lines[-5:])
    assert [json.loads(x[x.index("{"):]) for x in got] == [json.loads(p) for p in recorded]


def _check(recording: Path, service: str, tmp_path: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "phasmid.cli.main", "replay", str(recording), "--check",
                           "--service", service, "--run-dir", str(tmp_path / f"check_{service}")],
                          capture_output=True, text=True, timeout=600)


@pytest.mark.parametrize("service", ["legs-motor", "legs-local"])
def test_replay_check_finds_every_output_of_the_layer_identical_on_an_unmodified_recording(
        recorded_run, service, tmp_path):
    r = _check(recorded_run, service, tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    assert f"identical: every output of {service} is the recorded one" in r.stdout
    assert re.search(r"over \d{3} recorded ticks", r.stderr)


def _altered_copy(src: Path, dst: Path, topic: str, tick: int, change) -> None:
    """``src`` with one message (``topic`` at ``tick``) changed by ``change(dict)``."""
    with open(src, "rb") as f_in, open(dst, "wb") as f_out:
        reader = make_reader(f_in)
        w = Writer(f_out)
        w.start()
        summary = reader.get_summary()
        sids = {sid: w.register_schema(s.name, s.encoding, s.data) for sid, s in summary.schemas.items()}
        cids = {cid: w.register_channel(c.topic, c.message_encoding, sids.get(c.schema_id, 0), c.metadata)
                for cid, c in summary.channels.items()}
        for md in reader.iter_metadata():
            w.add_metadata(md.name, md.metadata)
        for _s, channel, msg in reader.iter_messages(log_time_order=False):
            data = msg.data
            if channel.topic == topic and json.loads(data)["tick"] == tick:
                body = json.loads(data)
                change(body)
                data = json.dumps(body, separators=(",", ":")).encode()
            w.add_message(cids[channel.id], log_time=msg.log_time, publish_time=msg.publish_time, data=data,
                          sequence=msg.sequence)
        w.finish()


@pytest.mark.parametrize(("service", "topic", "tick", "field"), [
    ("legs-motor", "phasmid/lauron/legs/2/command", 120, "q[1]"),
    ("legs-local", "phasmid/lauron/legs/4/behaviour", 150, "u"),
])
def test_replay_check_names_the_tick_key_and_field_of_an_altered_output(recorded_run, service, topic, tick, field,
                                                                         tmp_path):
    altered = tmp_path / "altered.mcap"

    def change(body):
        if field == "q[1]":
            body["q"][1] = round(body["q"][1] + 0.001, 6)
        else:
            body[field] = round(min(1.0, body[field] + 0.01) if body[field] < 1 else 0.5, 6)

    _altered_copy(recorded_run, altered, topic, tick, change)
    r = _check(altered, service, tmp_path)
    assert r.returncode == 1, r.stdout + r.stderr
    assert f"DIFFERS at tick {tick}, {topic}: $.{field}: recorded" in r.stdout
