"""Recording segments: naming, never truncating, and reading several files as one recording."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from phasmid.evaluation.health import health
from phasmid.evaluation.reader import Recording, RecordingError
from phasmid.evaluation.report import evaluate
from phasmid.services.recorder.recording import Recording as Writer
from phasmid.shared.recording.recover import recover
from phasmid.shared.recording.segments import (
    SegmentError,
    base_path,
    group,
    open_next_segment,
    resolve,
    segment_path,
    segments_of,
    split,
)
from phasmid.shared.runtime.codec import encode
from phasmid.shared.schema import messages as m

CLOCK = "phasmid/lauron/sim/clock"


def test_a_recording_is_the_name_given_and_a_restart_adds_numbered_segments():
    assert base_path("runs/x/run.mcap") == Path("runs/x/run.mcap")
    assert base_path("runs/x") == Path("runs/x/run.mcap")  # a folder: run.mcap inside it
    assert base_path("runs/x/walk.004.mcap") == Path("runs/x/walk.mcap")  # a segment's own base
    assert segment_path(Path("runs/x/walk.mcap"), 0) == Path("runs/x/walk.mcap")  # the name given
    assert segment_path(Path("runs/x/run.mcap"), 7) == Path("runs/x/run.007.mcap")
    assert split(Path("a/run.012.mcap")) == (Path("a/run.mcap"), 12)
    assert split(Path("a/run.recovered.mcap")) is None and split(Path("a/run.mcap")) is None


def test_a_new_segment_never_truncates_an_existing_file(tmp_path):
    base = tmp_path / "run.mcap"
    p0, f0 = open_next_segment(base)
    with f0:
        f0.write(b"first")
    segment_path(base, 3).write_bytes(b"fourth")  # a gap: the next one follows the last, not the gap
    p4, f4 = open_next_segment(base)
    f4.close()
    (tmp_path / "other.001.mcap").write_bytes(b"")  # another base's segment is not ours
    assert (p0.name, p4.name) == ("run.mcap", "run.004.mcap")
    assert p0.read_bytes() == b"first" and segment_path(base, 3).read_bytes() == b"fourth"
    assert segments_of(base) == [p0, segment_path(base, 3), p4]


def test_resolve_and_group_name_one_recording(tmp_path):
    for i in (1, 0, 10):
        segment_path(tmp_path / "run.mcap", i).write_bytes(b"")
    expected = [segment_path(tmp_path / "run.mcap", i) for i in (0, 1, 10)]
    assert resolve(tmp_path) == expected  # a folder
    assert resolve(tmp_path / "run.mcap") == expected  # the base
    assert resolve(expected[1]) == [expected[1]]  # one file is itself
    assert group([str(expected[1]), str(expected[0]), "other/run.mcap"]) == [expected[:2],
                                                                           [Path("other/run.mcap")]]
    (tmp_path / "run.recovered.mcap").write_bytes(b"")  # what `phasmid recover` wrote beside it
    assert resolve(tmp_path) == expected
    (tmp_path / "walk.mcap").write_bytes(b"")
    with pytest.raises(SegmentError, match="several recordings"):
        resolve(tmp_path)
    (tmp_path / "logs").mkdir()
    with pytest.raises(SegmentError, match="no recording"):
        resolve(tmp_path / "logs")


def test_a_first_segment_named_the_old_way_is_read_as_the_first(tmp_path):
    old = [tmp_path / "run.000.mcap", tmp_path / "run.001.mcap"]
    for p in old:
        p.write_bytes(b"")
    assert resolve(tmp_path) == old and resolve(tmp_path / "run.mcap") == old
    assert open_next_segment(tmp_path / "run.mcap")[0].name == "run.002.mcap"


def _write_segment(path: Path, ticks: range, t0_ns: int, finish: bool = True) -> None:
    """A recorder's file with sim/clock and sim/pose at 10 ms (receive times from t0_ns)."""
    with open(path, "wb") as f:
        w = Writer(f, "lauron")
        w.metadata("run", {"config": "{}", "segment": path.name})
        for k in ticks:
            st = k * 0.01
            t = t0_ns + (k - ticks[0]) * 10_000_000
            w.add(CLOCK, encode(m.SimClock(tick=k, stamp=st, physics_dt=0.002, control_dt=0.01, mode="lockstep")), t)
            w.add("phasmid/lauron/sim/pose", encode(m.BodyPose(
                tick=k, stamp=st, timestamp=m.Time.from_seconds(st),
                pose=m.Pose(position=m.Vector3(x=0.001 * k, y=0, z=0.41), orientation=m.Quaternion(x=0, y=0, z=0, w=1)),
                linear_velocity=m.Vector3(x=0, y=0, z=0), angular_velocity=m.Vector3(x=0, y=0, z=0))), t)
            if finish is False and k == ticks[-1] - 20:
                w.flush()  # what a SIGKILL leaves: flushed chunks, no summary or footer
        if finish:
            w.finish()
        else:
            w.flush()
            f.truncate(f.tell() - 100)  # the open chunk cut mid-record


@pytest.fixture
def two_segments(tmp_path) -> Path:
    """run.mcap (ticks 0..99) and run.001.mcap (ticks 150..199) 2 s later: a recorder restarted."""
    base = tmp_path / "run.mcap"
    _write_segment(segment_path(base, 0), range(0, 100), 1_000_000_000)
    _write_segment(segment_path(base, 1), range(150, 200), 1_000_000_000 + 99 * 10_000_000 + 2_000_000_000)
    return tmp_path


def test_segments_read_as_one_recording_in_order(two_segments):
    with Recording(two_segments) as rec:
        assert rec.channels["sim/clock"].count == 150  # summed over the segments
        ticks = [msg.tick for _s, msg, _t in rec.messages("sim/clock")]
        scanned: list[int] = []
        rec.scan([("sim/clock", lambda _s, msg, _r: scanned.append(msg.tick), False)])
        assert ticks == scanned == [*range(0, 100), *range(150, 200)]
        assert rec.metadata()["run"]["segment"] == "run.mcap"  # the first segment's run metadata
        h = health(rec)
    assert [s["file"] for s in h["segments"]] == ["run.mcap", "run.001.mcap"]
    assert h["segments"][0]["gap_before_s"] is None
    assert h["segments"][1]["gap_before_s"] == pytest.approx(2.0)  # last of one to first of the next
    assert h["segments"][1]["messages"] == 100


def test_a_list_of_files_is_one_recording_and_a_missing_one_is_named(two_segments):
    files = segments_of(two_segments / "run.mcap")
    with Recording(files) as rec:
        assert rec.path == two_segments / "run.mcap" and rec.channels["sim/pose"].count == 150
    with pytest.raises(RecordingError, match=r"run\.005\.mcap"):
        Recording([files[0], two_segments / "run.005.mcap"])


def test_eval_salvages_a_killed_segment_and_reports_the_gap(tmp_path):
    base = tmp_path / "run.mcap"
    _write_segment(segment_path(base, 0), range(0, 300), 1_000_000_000, finish=False)
    _write_segment(segment_path(base, 1), range(400, 500), 6_000_000_000)
    with pytest.raises(RecordingError, match="recover"):
        Recording(tmp_path)
    ev = evaluate(tmp_path, workdir=tmp_path / "eval")
    assert any("cut short" in n and "run.mcap" in n for n in ev.notes)
    files = [s["file"] for s in ev.health["segments"]]
    assert files == ["run.recovered.mcap", "run.001.mcap"]
    assert ev.health["segments"][1]["gap_before_s"] > 2.0
    assert ev.health["channels"]["sim/clock"]["count"] >= 100 + 250  # at most the open chunk lost


def test_recover_merges_the_segments_of_a_folder(two_segments, tmp_path):
    out = tmp_path / "elsewhere" / "merged.mcap"  # beside them it would be a second recording of the folder
    out.parent.mkdir()
    res = recover(resolve(two_segments), out)
    assert res.messages == 300 and res.channels == 2 and res.stopped_by == ""
    with Recording(out) as rec:
        assert rec.channels["sim/clock"].count == 150
        assert health(rec)["segments"][1]["gap_before_s"] == pytest.approx(2.0)  # kept in the merged file
    r = subprocess.run([sys.executable, "-m", "phasmid.cli.main", "recover", str(two_segments)], capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert "from 2 file(s)" in r.stdout and (two_segments / "run.recovered.mcap").exists()


def test_re_sent_camera_frames_and_commands_are_recorded_once_and_log_events_all(tmp_path):
    frame = m.CameraImage(tick=10, stamp=0.1, timestamp=m.Time.from_seconds(0.1), width=2, height=1, step=6,
                          data=bytes(6))
    cmd = m.ControlCommand(direction="forward", tick=10, stamp=0.1)
    log = m.LogEvent(level="info", process="sim", event="x", message="y", tick=10)
    with open(tmp_path / "r.mcap", "wb") as f:
        w = Writer(f, "lauron")
        kept = [w.add(key, encode(msg), 1000 + i) for i, (key, msg) in enumerate(
            [("phasmid/lauron/sim/camera", frame)] * 3 + [("phasmid/lauron/control/cmd/braitenberg", cmd)] * 2
            + [("phasmid/lauron/log/sim", log)] * 2)]
        w.finish()
    assert kept == [True, False, False, True, False, True, True]
    with Recording(tmp_path / "r.mcap") as rec:
        counts = {}
        for key, _msg, _t in rec.messages("sim/camera", "control/cmd/braitenberg", "log/sim"):
            counts[key] = counts.get(key, 0) + 1
    assert counts == {"sim/camera": 1, "control/cmd/braitenberg": 1, "log/sim": 2}


def test_segments_split_by_size_and_read_back_as_one_recording(tmp_path):
    from phasmid.services.recorder.segment_writer import SegmentWriter
    from phasmid.shared.settings.config import build_config

    cfg = build_config(overrides=["recorder.split_mb=0.001", "recorder.viz=false", "run.id=test-run"])
    logs = []
    writer = SegmentWriter(cfg, tmp_path / "run.mcap", lambda name: {"run_id": cfg.run.id, "segment": name},
                           lambda *a, **k: logs.append(a), {}, None, lambda *a: None)
    for tick in range(30):
        writer.add("phasmid/lauron/sim/clock", encode(m.SimClock(tick=tick, stamp=tick * 0.01, physics_dt=0.002,
                                                                  control_dt=0.01, mode="lockstep")), 1000 + tick)
        if tick % 10 == 9:
            writer.flush()  # past 1 KB: the segment ends and the next begins
    writer.close()
    files = segments_of(tmp_path / "run.mcap")
    assert len(files) >= 2 and files[0].name == "run.mcap" and logs == []
    with Recording(tmp_path) as rec:
        assert rec.channels["sim/clock"].count == 30
        assert [t for _k, msg, _t in rec.messages("sim/clock") for t in [msg.tick]] == list(range(30))
