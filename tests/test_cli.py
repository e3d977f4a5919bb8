"""The command line people expect: --version, a bare ``phasmid``, ``phasmid topics``."""

from __future__ import annotations

import importlib.metadata
import json
import subprocess
import sys
from pathlib import Path

import pytest

from phasmid.cli.main import main
from phasmid.shared.schema import messages as m
from phasmid.shared.schema.topics import TOPICS


def test_version_comes_from_the_installed_package(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0
    assert capsys.readouterr().out.strip() == f"phasmid {importlib.metadata.version('phasmid')}"


def test_the_console_script_answers_version():
    exe = Path(sys.executable).with_name("phasmid")  # the entry point pip installed next to this python
    if not exe.exists():
        pytest.skip(f"no console script at {exe}")
    r = subprocess.run([str(exe), "--version"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and r.stdout.startswith("phasmid ")


def test_bare_phasmid_prints_the_help_and_succeeds(capsys):
    assert main([]) == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: phasmid")
    for command in ("up", "run", "eval", "topics"):
        assert command in out


def test_topics_lists_every_topic_with_type_schema_publisher_and_rate(capsys):
    assert main(["topics"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split() == ["key", "type", "schema", "publisher", "rate", "per", "tick"]
    assert len(lines) == 1 + len(TOPICS)
    pose = next(line for line in lines if line.startswith("phasmid/lauron/sim/pose "))
    assert pose.split() == ["phasmid/lauron/sim/pose", "BodyPose", "foxglove.PoseInFrame", "sim", "every", "tick",
                            "(100", "Hz)", "yes"]
    camera = next(line for line in lines if line.startswith("phasmid/lauron/sim/camera "))
    assert "sim.camera.every ticks (10 Hz)" in camera


@pytest.mark.parametrize(("expr", "expected"), [
    ("sim/*", {"sim/clock", "sim/joints", "sim/contacts", "sim/pose", "sim/imu", "sim/antennae", "sim/camera", "sim/world"}),
    ("phasmid/lauron/sim/pose", {"sim/pose"}),
    ("legs/3/command", {"legs/*/command"}),  # a concrete leg matches the per-leg pattern
    ("control/**", {"control/drive", "control/cmd/experiment", "control/cmd/braitenberg", "control/cmd/*"}),
])
def test_a_key_expression_filters_the_topics(capsys, expr, expected):
    assert main(["topics", expr]) == 0
    keys = {line.split()[0].removeprefix("phasmid/lauron/") for line in capsys.readouterr().out.splitlines()[1:]}
    assert keys == expected


def test_topics_of_another_robot_and_no_match(capsys):
    assert main(["topics", "sim/clock", "--robot", "r2"]) == 0
    assert capsys.readouterr().out.splitlines()[1].startswith("phasmid/r2/sim/clock ")
    assert main(["topics", "nothing/here"]) == 1
    assert "no topic matches" in capsys.readouterr().err
    assert main(["topics", "sim//pose"]) == 2
    assert "Invalid Key Expr" in capsys.readouterr().err


def test_topics_schema_is_the_recorders_json_schema(capsys):
    assert main(["topics", "sim/pose", "--schema"]) == 0
    assert json.loads(capsys.readouterr().out) == {"phasmid/lauron/sim/pose": m.json_schema(m.BodyPose)}


def test_field_descriptions_reach_the_json_schemas_and_the_topic_table(capsys):
    assert main(["topics", "sim/imu", "--schema"]) == 0
    imu = json.loads(capsys.readouterr().out)["phasmid/lauron/sim/imu"]["properties"]
    assert imu["angular_velocity"]["description"] == "rad/s" and imu["angular_velocity"]["type"] == "object"
    hold = m.json_schema(m.ControlCommand)["properties"]["hold"]
    assert hold["description"] == "seconds the command stays valid"


def test_a_held_command_reaches_the_control_in_copies_and_says_so_when_nobody_listens(procs):
    import threading
    import time

    import msgspec

    from phasmid.shared.runtime.bus import open_session

    cmd = [sys.executable, "-m", "phasmid.cli.main", "cmd", "forward", "--hold", "2", "--router", procs.endpoint]
    alone = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert alone.returncode == 1 and "subscribes to phasmid/lauron/control/cmd/cli" in alone.stderr
    got: list[m.ControlCommand] = []
    lock = threading.Lock()
    with open_session(procs.config().bus) as s:
        def on(sample):
            with lock:
                got.append(msgspec.json.decode(sample.payload.to_bytes(), type=m.ControlCommand))

        sub = s.declare_subscriber("phasmid/lauron/control/cmd/*", on)
        sent = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
        time.sleep(0.3)
        sub.undeclare()
    assert sent.returncode == 0, sent.stderr
    holds = [c.hold for c in got]
    assert len(holds) >= 2 and holds[0] <= 2.0 and holds == sorted(holds, reverse=True)  # what is left of the hold


class _Ring:
    """Stands in for a zenoh subscriber with a ring channel of one."""

    def __init__(self) -> None:
        self.newest = None

    def put(self, sample) -> None:
        self.newest = sample

    def try_recv(self):
        sample, self.newest = self.newest, None
        return sample


class _FakeSession:
    """Stands in for a zenoh session: a newest-only subscriber per key."""

    def __init__(self) -> None:
        self.subscribers: dict[str, _Ring] = {}

    def declare_subscriber(self, key, _handler):
        return self.subscribers.setdefault(key, _Ring())


class _Payload:
    def __init__(self, data: bytes) -> None:
        self.data = data

    def to_bytes(self) -> bytes:
        return self.data


class _Sample:
    def __init__(self, msg) -> None:
        import msgspec

        self.payload = _Payload(msgspec.json.encode(msg))


class _Stream:
    def __init__(self, tty: bool) -> None:
        self.text, self.tty = "", tty

    def write(self, s: str) -> int:
        self.text += s
        return len(s)

    def flush(self) -> None:
        pass

    def isatty(self) -> bool:
        return self.tty


@pytest.mark.parametrize("tty", [True, False])
def test_run_progress_shows_simulated_time_speed_and_distance_in_place_on_a_terminal(tty):
    from phasmid.cli.orchestration import headless
    from phasmid.shared.settings.config import Config

    session, stream = _FakeSession(), _Stream(tty)
    progress = headless.Progress(session, Config(), ticks=3000, stream=stream)
    pose = {"tick": 0, "stamp": 0.0, "timestamp": {"sec": 0, "nsec": 0},
            "pose": {"position": {"x": 1.0, "y": 0.0, "z": 0.4}, "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}},
            "linear_velocity": {"x": 0, "y": 0, "z": 0}, "angular_velocity": {"x": 0, "y": 0, "z": 0}}
    pose["pose"]["position"]["x"] = 3.0  # 3 m from the start pose (the origin)
    session.subscribers["phasmid/lauron/sim/pose"].put(_Sample(pose))
    session.subscribers["phasmid/lauron/sim/clock"].put(_Sample(
        m.SimClock(tick=1500, stamp=15.0, physics_dt=0.002, control_dt=0.01, mode="lockstep")))
    progress.last = 0.0  # it is time for a line
    progress.show()
    progress.close()
    assert "15.0 of 30.0 s simulated" in stream.text and "3.00 m from the start" in stream.text
    assert stream.text.startswith("\r") == tty and stream.text.endswith("\n")


def test_eval_read_progress_counts_bytes_and_says_nothing_for_a_quick_file(capsys):
    from phasmid.cli.commands.evaluate import ReadProgress

    quick = ReadProgress()
    quick(10, 100)
    quick(100, 100)
    assert capsys.readouterr().err == ""
    slow = ReadProgress()
    slow.last = 0.0
    slow(50_000_000, 200_000_000)
    assert "read 25 % (50 of 200 MB)" in capsys.readouterr().err


def test_two_runs_started_in_one_second_get_folders_of_their_own(tmp_path):
    from phasmid.cli.options import new_run_dir as _new_run_dir

    folders = [_new_run_dir(None, tmp_path / "runs") for _ in range(3)]
    assert len(set(folders)) == 3 and all(f.is_dir() for f in folders)
    assert _new_run_dir(str(tmp_path / "mine"), tmp_path / "runs") == tmp_path / "mine"
