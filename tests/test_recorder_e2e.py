"""The recorder survives its own death: a SIGKILLed recording is repaired by ``phasmid recover``."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import msgspec
import pytest
from mcap.reader import make_reader

from phasmid.services.recorder.segments import segment_path
from phasmid.shared import messages as m

pytestmark = pytest.mark.e2e


def test_killed_recorder_loses_at_most_half_a_second_after_recover(procs, tmp_path):
    base = tmp_path / "killed.mcap"
    out = segment_path(base, 0)  # the recorder's first segment
    procs.start("recorder", "phasmid.services.recorder", "--out", str(base))
    procs.start("legs-motor", "phasmid.services.sweep", "--hold")
    procs.wait_alive("recorder", "legs-motor")
    procs.start("sim", "phasmid.services.sim", overrides=("sim.camera.enabled=false", "time.max_ticks=0"))
    procs.wait_alive("sim")
    time.sleep(3.0)
    killed_at = time.time_ns()
    procs.procs["recorder"].send_signal(signal.SIGKILL)
    procs.wait_exit("recorder", 10)

    with open(out, "rb") as f, pytest.raises(Exception):  # noqa: B017 - any reader error: the footer is missing
        list(make_reader(f).iter_messages())

    fixed = tmp_path / "fixed.mcap"
    r = subprocess.run([sys.executable, "-m", "phasmid.cli.main", "recover", str(out), "-o", str(fixed)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert "recovered" in r.stdout

    with open(fixed, "rb") as f:
        reader = make_reader(f)
        clocks = [(msg.log_time, msgspec.json.decode(msg.data, type=m.SimClock).tick)
                  for _s, _c, msg in reader.iter_messages(topics=["phasmid/lauron/sim/clock"])]
        names = {md.name for md in reader.iter_metadata()}
    assert clocks, "nothing recovered"
    ticks = [t for _, t in clocks]
    assert ticks == list(range(ticks[0], ticks[0] + len(ticks))), "the recovered ticks have holes"
    lost = (killed_at - clocks[-1][0]) / 1e9
    assert lost <= 0.5, f"the last recovered message is {lost:.2f} s older than the kill"
    assert "run" in names and "recovered" in names


def test_recover_rejects_a_file_that_is_not_mcap(tmp_path):
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"definitely not an mcap file")
    r = subprocess.run([sys.executable, "-m", "phasmid.cli.main", "recover", str(junk)], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 1
    assert "not an MCAP file" in r.stderr
    assert "Traceback" not in r.stderr
