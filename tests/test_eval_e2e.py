"""``phasmid eval``: reports from recordings of all five experiments, rendered in headless
Chromium; the same metrics as ``phasmid run``; comparisons; bad and cut-short files."""

from __future__ import annotations

import base64
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from test_walking_e2e import phasmid_run

from phasmid.evaluation import figures as F
from phasmid.evaluation.reader import Recording
from phasmid.evaluation.report import evaluate
from phasmid.evaluation.rundata import load
from phasmid.services.recorder.params import RecorderParams as RecorderConfig
from phasmid.shared.recording.segments import segments_of

pytestmark = pytest.mark.e2e

EXPERIMENTS = ("forward", "circle", "zigzag", "obstacle", "braitenberg")


def phasmid_eval(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "phasmid.cli.main", "eval", *args], capture_output=True, text=True,
                          timeout=300)


@pytest.fixture
def runs(experiment_runs):
    """The five experiments' short runs, shared by the whole session (tests/conftest.py)."""
    return experiment_runs


def chromium() -> str:
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    assert exe, "Chromium is needed to render the report (scripts/setup.sh --test installs it)"
    return exe


def render(html_path, tmp_path) -> tuple[str, str]:
    """Open the page in headless Chromium: its DOM after load and what Chromium logged."""
    args = [chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
            "--disable-background-networking", "--disable-component-update", "--disable-sync",
            f"--user-data-dir={tmp_path / 'chromium'}", "--enable-logging=stderr", "--v=0", "--dump-dom",
            html_path.as_uri()]
    r = subprocess.run(args, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    return r.stdout, r.stderr


@pytest.mark.parametrize("name", EXPERIMENTS)
def test_eval_reports_every_experiment_and_chromium_renders_it(runs, name, tmp_path):
    rec = runs[name]["recording"]
    out = tmp_path / "report"
    r = phasmid_eval(rec, "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr
    dom, log = render(out / "report.html", tmp_path)
    assert "Uncaught" not in log and "CONSOLE" not in log  # no script errors (the page has no scripts)
    images = re.findall(r'<img alt="[^"]*" src="data:image/png;base64,([^"]+)"', dom)
    assert len(images) >= (8 if name == "braitenberg" else 7)
    for b64 in images:
        assert base64.b64decode(b64)[:8] == b"\x89PNG\r\n\x1a\n"
    assert "Recording health" in dom and "Criteria" in dom
    # what matters first: the verdict, then the trajectory, then the metrics by kind, with units
    assert dom.index("Criteria") < dom.index("Body trajectory") < dom.index("<h2>Metrics</h2>") \
        < dom.index("Recording health")
    assert "<h3>progress</h3>" in dom and "<th>unit</th>" in dom
    if name == "forward":  # metrics of other experiments are left out of its report
        assert "circle_radius" not in dom and "zigzag" not in dom and "surface_distance" not in dom


def test_every_figure_has_labelled_axes_with_units(runs):
    with Recording(runs["braitenberg"]["recording"]) as rec:
        data = load(rec)
    ev_metrics = runs["braitenberg"]["metrics"]
    figs = [F.trajectory([("run", data)]), F.footfall(data), F.behaviours(data), F.pattern_timeline(data), F.joints(data),
            F.motor_spikes(data), F.braitenberg(data), F.phases([("run", ev_metrics)]),
            F.coordination(data, ev_metrics), F.coordination_compare([("a", ev_metrics), ("b", ev_metrics)])]
    for fig in figs:
        for ax in fig.axes:
            if not ax.get_visible():
                continue
            x, y = ax.get_xlabel(), ax.get_ylabel()
            shared_x = ax.get_shared_x_axes().get_siblings(ax)
            assert y and "(" in y, f"{fig.axes[0].get_title()}: y label {y!r}"
            assert (x and "(" in x) or any(o.get_xlabel() for o in shared_x if o is not ax), \
                f"{fig.axes[0].get_title()}: x label {x!r}"


@pytest.mark.parametrize("name", ["forward", "braitenberg"])
def test_eval_metrics_equal_those_phasmid_run_printed(runs, name, tmp_path):
    r = phasmid_eval(runs[name]["recording"], "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    evaluated = json.loads((tmp_path / "metrics.json").read_text())
    run = runs[name]
    for k, v in run["metrics"].items():
        assert evaluated["metrics"][k] == pytest.approx(v, rel=1e-9, abs=1e-12), k
    assert evaluated["pass"] == run["pass"]
    assert [c["pass"] for c in evaluated["criteria"]] == [c["pass"] for c in run["criteria"]]


def test_eval_compares_two_runs_or_more_side_by_side(runs, tmp_path):
    names = ("forward", "circle", "zigzag")
    r = phasmid_eval(*(runs[n]["recording"] for n in names), "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    page = (tmp_path / "compare.html").read_text()
    assert all(n in page for n in names) and "circle − forward" in page and "zigzag − forward" in page
    assert "<h2>Criteria</h2>" in page and "distance" in page and "turns" in page  # each run's criteria, by metric
    assert page.count("<img") == 6  # trajectories, phases, coordination, and the three footfalls side by side
    for letter in "ABC":
        assert (tmp_path / letter / "report.html").exists() and (tmp_path / letter / "metrics.json").exists()


@pytest.mark.parametrize("content, message", [(b"", "empty file"), (b"GIF89a definitely not mcap", "not an MCAP file")])
def test_eval_refuses_bad_files_in_one_line(tmp_path, content, message):
    f = tmp_path / "bad.mcap"
    f.write_bytes(content)
    r = phasmid_eval(str(f), "--out", str(tmp_path / "out"))
    assert r.returncode == 1
    assert message in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    r = phasmid_eval(str(tmp_path / "missing.mcap"))
    assert r.returncode == 1 and "no such file" in r.stderr and "Traceback" not in r.stderr


def test_eval_refuses_to_read_two_runs_in_one_folder_as_one_recording(tmp_path):
    for _ in range(2):  # the second run's segment lands beside the first one's: run.001.mcap
        _rc, result, log = phasmid_run(tmp_path, "forward", "--duration", "1", "--deployment", "packed")
        assert result, log
    folder = tmp_path / "forward"
    assert sorted(p.name for p in folder.glob("run*.mcap")) == ["run.001.mcap", "run.mcap"]
    r = phasmid_eval(str(folder), "--out", str(tmp_path / "out"))
    assert r.returncode == 1 and "Traceback" not in r.stderr
    assert "belong to different runs" in r.stderr and "run.mcap (run " in r.stderr and "run.001.mcap (run " in r.stderr
    r = phasmid_eval(str(folder / "run.001.mcap"), "--out", str(tmp_path / "out"))  # one run's file: fine
    assert r.returncode == 0, r.stderr


def test_eval_of_a_cut_short_file_says_what_is_missing(runs, tmp_path):
    src = runs["forward"]["recording"]
    with open(src, "rb") as f:
        data = f.read()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])  # as if the recorder died two thirds in
    r = phasmid_eval(str(cut), "--out", str(tmp_path / "out"))
    assert r.returncode == 0, r.stderr
    assert "cut short" in r.stderr
    page = (tmp_path / "out" / "report.html").read_text()
    assert "cut short" in page and "<img" in page


def test_eval_of_a_recording_without_leg_channels_states_what_is_missing(tmp_path):
    from phasmid.services.recorder.recording import Recording as Writer
    from phasmid.shared.runtime.codec import encode
    from phasmid.shared.schema import messages as m

    path = tmp_path / "sim_only.mcap"
    with open(path, "wb") as f:
        w = Writer(f, "lauron")
        for tick in range(200):
            st = tick * 0.01
            w.add("phasmid/lauron/sim/clock", encode(m.SimClock(tick=tick, stamp=st, physics_dt=0.002, control_dt=0.01,
                                                                mode="lockstep")), tick * 1_000_000)
            w.add("phasmid/lauron/sim/pose", encode(m.BodyPose(
                tick=tick, stamp=st, timestamp=m.Time.from_seconds(st),
                pose=m.Pose(position=m.Vector3(x=0.001 * tick, y=0, z=0.41), orientation=m.Quaternion(x=0, y=0, z=0, w=1)),
                linear_velocity=m.Vector3(x=0, y=0, z=0), angular_velocity=m.Vector3(x=0, y=0, z=0))), tick * 1_000_000)
        w.finish()
    ev = evaluate(path, workdir=tmp_path)
    assert any("legs/0/behaviour is missing" in n for n in ev.notes)
    r = phasmid_eval(str(path), "--out", str(tmp_path / "out"))
    assert r.returncode == 0 and "Traceback" not in r.stderr
    assert "legs/0/behaviour is missing" in (tmp_path / "out" / "report.html").read_text()


def test_demo_walks_judges_and_writes_the_report(tmp_path):
    run_dir = tmp_path / "demo"  # the demo's run has a bus of its own (a free port)
    r = subprocess.run([sys.executable, "-m", "phasmid.cli.main", "demo", "--run-dir", str(run_dir),
                        "--set", "sim.camera.enabled=false",
                        # a small, sparse film: the render's own tests (test_render.py) look at pictures
                        "--set", "render.width=160", "--set", "render.height=90", "--set", "render.rate=2"],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "verdict: PASS" in r.stdout
    # it ends with the film of the walk
    assert r.stdout.strip().splitlines()[-1] == f"the walk on video: {run_dir / 'eval' / 'walk.mp4'}"
    assert '<video controls' in (run_dir / "eval" / "report.html").read_text()
    judged = json.loads((run_dir / "metrics.json").read_text())
    report = json.loads((run_dir / "eval" / "metrics.json").read_text())
    assert (run_dir / "eval" / "report.html").stat().st_size > 10_000
    assert report["pass"] is True and report["criteria"] == judged["criteria"]


def test_amputee_coupling_pairs_the_legs_around_the_gap_and_measures_their_phase():
    assert F.coupled_pair([2]) == (0, 4) and F.coupled_pair([5]) == (1, 3) and F.coupled_pair([]) is None
    t = np.arange(0, 10, 0.01)
    front = (t % 1.0) < 0.3  # swings 0.3 s of every second
    hind = ((t - 0.5) % 1.0) < 0.3  # half a cycle later
    sw = np.zeros((len(t), 6), dtype=bool)
    sw[:, 0], sw[:, 4] = front, hind
    ph = F.relative_phases(sw, t, 0, 4)
    assert len(ph) >= 8 and np.allclose(ph, 0.5, atol=0.02)


@pytest.mark.parametrize("name", ["obstacle", "braitenberg"])
def test_a_run_recording_opens_in_3d_with_transforms_and_scenes_that_match_foxglove_schemas(runs, name):
    """What Foxglove's 3D panel reads from a recording: a FrameTransforms per tick, the robot's and
    the world's SceneUpdates (the obstacle box, the red target), checked against Foxglove's own
    definitions and against the JSON Schema recorded with each channel."""
    import jsonschema
    from foxglove_schemas import descriptor, problems
    from mcap.reader import make_reader

    seen: dict[str, list[dict]] = {}
    schemas: dict[str, tuple[str, dict]] = {}
    for path in segments_of(Path(runs[name]["recording"]).parent / "run.mcap"):
        with open(path, "rb") as f:
            for schema, channel, message in make_reader(f).iter_messages():
                suffix = channel.topic.removeprefix("phasmid/lauron/")
                if suffix in ("viz/transforms", "viz/robot", "viz/world", "viz/log", "sim/joints"):
                    seen.setdefault(suffix, []).append(json.loads(message.data))
                    schemas[suffix] = (schema.name, json.loads(schema.data))
    every = RecorderConfig().viz_every  # one per that many ticks (50 Hz by default)
    assert len(seen["viz/transforms"]) == len([j for j in seen["sim/joints"] if j["tick"] % every == 0])
    for suffix in ("viz/transforms", "viz/robot", "viz/world", "viz/log"):
        schema_name, json_schema = schemas[suffix]
        assert schema_name.startswith("foxglove."), suffix
        for msg in seen[suffix][:50] + seen[suffix][-50:]:
            assert problems(msg, descriptor(schema_name)) == [], suffix
            jsonschema.validate(msg, json_schema)
    objects = [e for s in seen["viz/world"] for e in s["entities"]]
    assert objects and all(e["frame_id"] == "world" for e in objects)
    links = {t["child_frame_id"] for t in seen["viz/transforms"][-1]["transforms"]}
    assert {e["frame_id"] for s in seen["viz/robot"] for e in s["entities"]} <= links


def test_a_run_told_to_write_walk_mcap_leaves_walk_mcap_and_eval_reads_it(tmp_path):
    out = tmp_path / "walk.mcap"
    _rc, result, log = phasmid_run(tmp_path, "forward", "--duration", "1", "--deployment", "packed", "--out", str(out))
    assert result, log
    assert out.is_file() and not list(tmp_path.glob("walk.0*.mcap")), sorted(p.name for p in tmp_path.rglob("*.mcap"))
    assert result["recording"] == str(out)
    r = phasmid_eval(str(out), "--out", str(tmp_path / "eval"))
    assert r.returncode == 0, r.stderr
    assert json.loads((tmp_path / "eval" / "metrics.json").read_text())["recording"] == str(out)


def test_a_run_s_results_stay_beside_its_recording(tmp_path):
    r = subprocess.run([sys.executable, "-m", "phasmid.cli.main", "run", "forward", "--duration", "1", "--deployment",
                        "packed", "--set", "sim.camera.enabled=false", "--out", "walk.mcap"],
                       capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert (tmp_path / "walk.mcap").is_file(), r.stdout + r.stderr
    results = tmp_path / "walk"
    assert (results / "metrics.json").is_file() and (results / "logs" / "sim.log").is_file()
    assert not (tmp_path / "runs").exists()  # nothing left in the working directory's runs/
    r = phasmid_eval(str(tmp_path / "walk.mcap"))
    assert r.returncode == 0, r.stderr
    assert (results / "eval" / "report.html").is_file()
