"""The recorder survives its own death: a SIGKILLed recording is repaired by ``phasmid recover``,
and under ``phasmid up`` the restarted recorder writes the next segment beside the intact first."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import msgspec
import pytest
from bus_client import BusClient
from conftest import assert_nothing_left, body_x, command_forward, free_port, phasmid_up, pid_of, stop_up
from mcap.reader import make_reader

from phasmid.evaluation.health import health
from phasmid.evaluation.reader import Recording, RecordingError
from phasmid.shared.recording.segments import segment_path, segments_of
from phasmid.shared.schema import messages as m
from phasmid.shared.settings.config import build_config

pytestmark = pytest.mark.e2e


def test_killed_recorder_loses_at_most_half_a_second_after_recover(procs, tmp_path):
    base = tmp_path / "killed.mcap"
    out = segment_path(base, 0)  # the recorder's first segment
    procs.start("recorder", "phasmid.services", "--nodes", "recorder", "--out", str(base))
    procs.start("legs-motor", "phasmid.services", "--nodes", "sweep", "--hold")
    procs.wait_alive("recorder", "legs-motor")
    procs.start("sim", "phasmid.services", "--nodes", "sim", overrides=("sim.camera.enabled=false", "time.max_ticks=0"))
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


def test_a_recorder_restarted_by_up_writes_the_next_segment_and_eval_reads_both(tmp_path):
    port = free_port()
    up, _banner = phasmid_up(tmp_path, port, "--services", "sim,sweep,recorder")
    run_dir = tmp_path / "run"
    bus = BusClient(build_config(overrides=[f'bus.connect=["tcp/127.0.0.1:{port}"]']))
    try:
        assert bus.wait_for(lambda: bus.count("sim/clock") > 200, timeout=30)
        killed_at = time.time_ns()
        os.kill(pid_of("recorder", f"127.0.0.1:{port}"), signal.SIGKILL)
        assert bus.wait_for(lambda: any(e.event == "restart" and e.value == "recorder" for e in bus.logs("launcher")),
                            timeout=30)
        second = segment_path(run_dir / "run.mcap", 1)
        deadline = time.monotonic() + 30
        while not (second.exists() and second.stat().st_size > 10_000) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert second.exists(), "the restarted recorder wrote no second segment"
        time.sleep(1.0)  # let it record a while
    finally:
        bus.close()
        up.send_signal(signal.SIGINT)
        out, _ = up.communicate(timeout=60)
    assert up.returncode == 0, out
    first = segment_path(run_dir / "run.mcap", 0)
    assert sorted(p.name for p in run_dir.glob("*.mcap")) == ["run.001.mcap", "run.mcap"]
    with pytest.raises(RecordingError, match="recover"):  # killed: no footer, but not truncated by the restart
        Recording(first)
    with Recording(second) as rec:  # stopped cleanly
        assert rec.channels["sim/clock"].count > 50

    r = subprocess.run([sys.executable, "-m", "phasmid.cli.main", "eval", str(run_dir)], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    assert "cut short" in r.stderr and "run.mcap" in r.stderr  # the killed segment was salvaged
    evaluated = json.loads((run_dir / "eval" / "metrics.json").read_text())
    segs = evaluated["health"]["segments"]
    assert [s["file"] for s in segs] == ["run.recovered.mcap", "run.001.mcap"]
    gap = segs[1]["gap_before_s"]  # from the last message of the first segment to the first of the second
    assert 0 < gap < 20, segs
    assert "gap before (s)" in (run_dir / "eval" / "report.html").read_text()
    with Recording(run_dir / "eval" / "run.recovered.mcap") as rec:
        end = rec.segments()[0].end_ns
    lost = (killed_at - end) / 1e9
    assert lost <= 0.5, f"the first segment ends {lost:.2f} s before the kill"
    print(f"gap between the segments {gap:.2f} s; first segment {segs[0]['messages']} messages (ends {lost:.2f} s "
          f"before the kill), second {segs[1]['messages']}")

    r = subprocess.run([sys.executable, "-m", "phasmid.cli.main", "recover", str(run_dir)], capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 0 and "from 2 file(s)" in r.stdout, r.stderr
    with Recording(run_dir / "run.recovered.mcap") as rec:
        assert rec.channels["sim/clock"].count == evaluated["health"]["channels"]["sim/clock"]["count"]


@pytest.fixture
def small_disk(tmp_path):
    """A 1 MB tmpfs (root only): a disk that fills within seconds of recording."""
    disk = tmp_path / "disk"
    disk.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(disk)], capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.strip()}")
    try:
        yield disk
    finally:
        subprocess.run(["umount", "-l", str(disk)], capture_output=True)


def test_a_full_disk_pauses_the_recording_the_robot_walks_on_and_it_resumes_when_space_is_freed(tmp_path, small_disk):
    filler = small_disk / "filler"
    filler.write_bytes(b"\0" * 800_000)  # leaves ~200 KB: a few seconds of recording
    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    up, _banner = phasmid_up(tmp_path, port, "--deployment", "packed", "--out", str(small_disk / "run.mcap"))
    bus = BusClient(build_config(overrides=[f'bus.connect=["{ep}"]']))
    try:

        def events(name: str) -> list[m.LogEvent]:
            return [e for e in bus.logs("recorder") if e.event == name]

        assert bus.wait_for(lambda: bus.count("sim/pose") > 10, timeout=60)
        command_forward(ep, 60)
        assert bus.wait_for(lambda: events("disk_error"), timeout=60), "the disk never filled"
        assert "the robot keeps running" in events("disk_error")[0].message
        x0 = body_x(bus)
        time.sleep(3.0)
        assert body_x(bus) - x0 > 0.1, f"walked {body_x(bus) - x0:.3f} m while the disk was full"
        filler.unlink()
        assert bus.wait_for(lambda: events("recording_resumed"), timeout=30), "the recording never resumed"
        time.sleep(1.0)
        assert [e for e in bus.logs("launcher") if e.event == "restart"] == [], "a process died"
        assert up.poll() is None
    finally:
        stop_up(up, bus)
    assert_nothing_left(port)
    resumed = segments_of(small_disk / "run.mcap")[-1]
    assert resumed.name != "run.mcap"
    with Recording(resumed) as rec:  # closed with its footer and report
        report = json.loads(rec.metadata()["recording_report"]["json"])
        assert rec.channels["sim/pose"].count > 10
    assert sum(report["lost"].values()) > 0 and any(k.endswith("sim/pose") for k in report["lost"]), report["lost"]
    with Recording(resumed) as rec:  # the health table counts them per channel
        table = health(rec)["channels"]
    assert table["sim/pose"]["lost"] == sum(n for k, n in report["lost"].items() if k.endswith("/sim/pose")) > 0
