"""Your own layer from your own folder (docs/dataflow.md): a node and a replacement written outside
the repository with phasmid.api alone, run by ``phasmid run --dataflow`` per layer and packed; a
bad dataflow refused before any process starts; ``phasmid new node`` runs as written."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import msgspec
import pytest
from conftest import processes_mentioning
from mcap.reader import make_reader
from test_deployments_e2e import per_tick_payloads

from phasmid.shared.recording.segments import segments_of
from phasmid.shared.schema import messages as m
from phasmid.shared.settings.config import ConfigError, build_config

pytestmark = pytest.mark.e2e

DATAFLOW = """
extends = "phasmid"
remove = ["braitenberg"]

[nodes.body-load]
module = "body_load"
inputs = { "sim/contacts" = 0 }
outputs = ["body/load"]

[nodes.chatty]
module = "chatty"
inputs = { "sim/clock" = 0 }
outputs = []

[nodes.control]
module = "my_control"
inputs = {}
outputs = ["control/drive"]
"""

BODY_LOAD = '''
"""The body's mean leg load per tick, from the feet's sensed contact forces."""
import msgspec

from phasmid.api import Stamped


class BodyLoad(Stamped, kw_only=True):
    """``body/load``: the mean contact force of the feet on the ground (N, scaled) and how many there are."""

    mean: float
    loaded: int


TOPICS = {"body/load": BodyLoad}


class Params(msgspec.Struct):
    scale: float = 1.0


class BodyLoadNode:
    def __init__(self, ctx):
        self.scale = ctx.params.scale

    def step(self, tick, stamp, inputs):
        c = inputs["sim/contacts"]
        on = [f for f, touching in zip(c.force, c.contact) if touching]
        mean = round(self.scale * sum(on) / len(on), 6) if on else 0.0
        return [("body/load", BodyLoad(tick=tick, stamp=stamp, mean=mean, loaded=len(on)))]


def build(ctx):
    return BodyLoadNode(ctx)
'''

MY_CONTROL = '''
"""A control of my own: stand for half a second, then walk a left arc in the CPG tripod."""
from phasmid.api import Drive


class MyControl:
    def step(self, tick, stamp, inputs):
        direction = "left" if stamp >= 0.5 else "stop"
        return [("control/drive", Drive(tick=tick, stamp=stamp, direction=direction, pattern="cpg", turn=0.5,
                                         source="mine"))]


def build(ctx):
    return MyControl()
'''

# publishes a topic its dataflow entry does not declare: dropped, and said once
CHATTY = '''
from phasmid.api import SimClock


def build(ctx):
    return Chatty()


class Chatty:
    def step(self, tick, stamp, inputs):
        return [("body/secret", inputs["sim/clock"])]
'''

PACKED = """
description = "the brain and my body-load node in one process"
[processes]
brain = ["legs-local", "legs-motor", "patterns", "control", "experiment", "body-load"]
"""

TICKS = 500


def phasmid(*args: str, cwd: Path | None = None, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "phasmid.cli.main", *args], capture_output=True, text=True,
                          timeout=timeout, cwd=cwd)


@pytest.fixture(scope="module")
def mine(tmp_path_factory) -> Path:
    """The user's folder, outside the repository: a dataflow file, two nodes and a replacement."""
    folder = tmp_path_factory.mktemp("mine")
    for name, text in {"dataflow.toml": DATAFLOW, "body_load.py": BODY_LOAD, "my_control.py": MY_CONTROL,
                       "chatty.py": CHATTY, "packed.toml": PACKED}.items():
        (folder / name).write_text(textwrap.dedent(text).lstrip())
    return folder


@pytest.fixture(scope="module")
def runs(mine, tmp_path_factory) -> dict[str, Path]:
    """The same run per layer and packed (the deployment file names the user's node)."""
    base = tmp_path_factory.mktemp("runs")
    out = {}
    for name, extra in {"layers": (), "packed": ("--deployment", str(mine / "packed.toml"))}.items():
        run_dir = base / name
        r = phasmid("run", "forward", "--seed", "3", "--duration", f"{TICKS / 100:g}", "--dataflow",
                    str(mine / "dataflow.toml"), "--set", "body-load.scale=2.5", "--set", "sim.camera.enabled=false",
                    "--run-dir", str(run_dir), *extra)
        assert (run_dir / "metrics.json").exists(), r.stdout + r.stderr
        out[name] = run_dir
    return out


def _messages(run_dir: Path, topic: str) -> list[tuple[dict, bytes]]:
    out = []
    for path in segments_of(run_dir / "run.mcap"):
        with open(path, "rb") as f:
            for _schema, _channel, message in make_reader(f).iter_messages(topics=[f"phasmid/lauron/{topic}"]):
                out.append((json.loads(message.data), message.data))
    return out


def test_a_node_of_your_own_runs_from_its_folder_with_its_parameters_and_its_topic_recorded(runs):
    run_dir = runs["layers"]
    with open(run_dir / "run.mcap", "rb") as f:
        summary = make_reader(f).get_summary()
    channels = {c.topic: c for c in summary.channels.values()}
    load = channels["phasmid/lauron/body/load"]
    schema = summary.schemas[load.schema_id]
    assert (schema.name, schema.encoding, load.metadata["publisher"]) == ("phasmid.BodyLoad", "jsonschema", "body-load")
    assert set(json.loads(schema.data)["properties"]) == {"tick", "stamp", "mean", "loaded"}
    contacts = {d["tick"]: msgspec.json.decode(raw, type=m.FootContacts) for d, raw in _messages(run_dir, "sim/contacts")}
    loads = {d["tick"]: d for d, _raw in _messages(run_dir, "body/load")}
    assert sorted(loads) == list(range(TICKS + 1))  # one per tick, from the first
    for tick, d in loads.items():
        on = [f for f, touching in zip(contacts[tick].force, contacts[tick].contact, strict=True) if touching]
        assert d["loaded"] == len(on) and d["mean"] == pytest.approx(2.5 * sum(on) / max(len(on), 1), abs=1e-5)
    assert loads[400]["mean"] > 2.5 * 100  # ~42 kg on three to six feet, scaled by --set body-load.scale
    # the removed node is gone, the node that said more than it declared was cut short and named
    assert "phasmid/lauron/braitenberg/neurons" not in channels and "phasmid/lauron/body/secret" not in channels
    said = [d for d, _raw in _messages(run_dir, "log/chatty") if d["event"] == "undeclared_output"]
    assert len(said) == 1 and "body/secret" in said[0]["message"], said


def test_the_replacement_s_drive_is_what_the_robot_does(runs):
    drives = [d for d, _raw in _messages(runs["layers"], "control/drive")]
    assert {d["source"] for d in drives} == {"mine"}
    assert all(d["direction"] == ("left" if d["stamp"] >= 0.5 else "stop") for d in drives)
    metrics = json.loads((runs["layers"] / "metrics.json").read_text())["metrics"]
    assert metrics["heading_change"] > 20  # the left arc it asked for (the experiment's own command is ignored)


def test_both_deployments_record_the_same_payloads_with_the_user_s_nodes(runs, user_dataflow):
    # this process reads the user's topics too
    user_dataflow(DATAFLOW, body_load=BODY_LOAD, my_control=MY_CONTROL, chatty=CHATTY)
    a, b = per_tick_payloads(runs["layers"]), per_tick_payloads(runs["packed"])
    assert "phasmid/lauron/body/load" in a and sorted(a) == sorted(b)
    assert [k for k in a if a[k] != b[k]] == []
    logs = {p.stem for p in (runs["packed"] / "logs").glob("*.log")}
    assert "brain" in logs and "body-load" not in logs  # packed with the brain, as the deployment file says



def test_replay_check_runs_a_node_of_your_own_against_its_recorded_inputs(runs, mine, tmp_path):
    r = phasmid("replay", str(runs["layers"] / "run.mcap"), "--check", "--service", "body-load", "--dataflow",
                str(mine / "dataflow.toml"), "--run-dir", str(tmp_path / "check"))
    assert r.returncode == 0, r.stdout + r.stderr
    assert "identical: every output of body-load is the recorded one" in r.stdout

BAD = {
    "an input nobody produces": ('[nodes.x]\nmodule = "quiet"\ninputs = { "body/none" = 0 }\noutputs = []\n',
                                 "node x: input body/none"),
    "a missing module": ('[nodes.x]\nmodule = "nowhere_to_be_found"\noutputs = []\n', "node x: module nowhere_to_be_found not found"),
    "a module that fails to import": ('[nodes.x]\nmodule = "broken"\noutputs = []\n', "node x: module broken fails to import"),
    "an undeclared output": ('[nodes.x]\nmodule = "loud"\ninputs = { "sim/clock" = 0 }\noutputs = []\n',
                             "node x: its module brings topic loud/out"),
    "a loop of lag 0": ('[nodes.x]\nmodule = "loud"\ninputs = { "sim/clock" = 0, "loud/out" = 0 }\noutputs = ["loud/out"]\n',
                        "node x: inputs at lag 0 make a loop"),
    "a replacement without an output others wait for": ('[nodes.control]\nmodule = "quiet"\ninputs = {}\noutputs = []\n',
                                                        "node control: the replacement does not publish control/drive"),
    "a removal others depend on": ('remove = ["patterns"]\n', "node patterns: removed, but"),
}
MODULES = {"quiet.py": "def build(ctx):\n    return None\n", "broken.py": "raise RuntimeError('broken on purpose')\n",
           "loud.py": "from phasmid.api import SimClock\nTOPICS = {'loud/out': SimClock}\n"
                      "def build(ctx):\n    return None\n"}


@pytest.mark.parametrize("case", BAD)
def test_a_bad_dataflow_is_refused_in_one_line_naming_the_file_and_the_node(tmp_path, case):
    text, expected = BAD[case]
    for name, source in MODULES.items():
        (tmp_path / name).write_text(source)
    bad = tmp_path / "dataflow.toml"
    bad.write_text('extends = "phasmid"\n' + text)
    run_dir = tmp_path / "run"
    r = phasmid("run", "forward", "--dataflow", str(bad), "--run-dir", str(run_dir), timeout=120)
    assert r.returncode == 2, r.stdout + r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and str(bad) in lines[0] and expected in lines[0], r.stderr
    assert not (run_dir / "logs").exists() and processes_mentioning(str(run_dir)) == []  # nothing was started


def test_a_parameter_no_node_has_or_a_wrong_value_is_refused(user_dataflow):
    user_dataflow('extends = "phasmid"\n[nodes.body-load]\nmodule = "body_load"\ninputs = { "sim/contacts" = 0 }\n'
                  'outputs = ["body/load"]\n', body_load=BODY_LOAD)
    path = str(user_dataflow.folder / "dataflow.toml")
    assert build_config(overrides=[f"dataflow={path}", "body-load.scale=2.5"]).params["body-load"] == {"scale": 2.5}
    assert build_config(overrides=[f"dataflow={path}"]).params["body-load"] == {"scale": 1.0}  # defaults filled in
    with pytest.raises(ConfigError, match=r"\[body-load\] \(node body-load's Params\)"):
        build_config(overrides=[f"dataflow={path}", "body-load.scale=fast"])
    with pytest.raises(ConfigError, match=r"no section \[bodyload\]"):
        build_config(overrides=[f"dataflow={path}", "bodyload.scale=2"])
    with pytest.raises(ConfigError, match=r"no section \[body-load\]"):  # phasmid's own dataflow has no such node
        build_config(overrides=["body-load.scale=2"])


def test_phasmid_new_node_writes_a_folder_that_runs_forward_with_no_edit(tmp_path):
    folder = tmp_path / "outside" / "hello"
    r = phasmid("new", "node", "hello", "--dir", str(folder))
    assert r.returncode == 0, r.stderr
    assert {p.name for p in folder.iterdir()} >= {"hello.py", "dataflow.toml", "test_hello.py", "README.md"}
    own_test = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(folder)],
                              capture_output=True, text=True, timeout=120, cwd=folder)
    assert own_test.returncode == 0, own_test.stdout + own_test.stderr
    run_dir = tmp_path / "run"
    r = phasmid("run", "forward", "--dataflow", str(folder / "dataflow.toml"), "--run-dir", str(run_dir),
                "--set", "sim.camera.enabled=false")
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    status = _messages(run_dir, "hello/status")
    assert len(status) == 3001 and status[-1][0]["ticks"] == 3001  # every tick of the 30 s walk
    assert phasmid("new", "node", "hello", "--dir", str(folder)).returncode == 2  # never over a folder in use
    experiment = phasmid("new", "experiment", "my-walk", "--dir", str(tmp_path))
    assert experiment.returncode == 0 and (tmp_path / "my-walk.toml").exists()
