"""``phasmid replay``: a recording is published again, in order, with its timing (scaled)."""

from __future__ import annotations

import subprocess
import sys
import time

import msgspec
import pytest
from bus_client import BusClient
from mcap.writer import Writer

from phasmid.shared import messages as m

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
    expected = _segment(run / "run.000.mcap", range(0, 6), 0.0) + _segment(run / "run.001.mcap", range(6, TICKS), 0.0)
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
