"""``phasmid render`` and ``phasmid eval --video``: a recording on video, read back with an
independent decoder (PyAV, FFmpeg's libraries); the frame schedule, the overlay and the film
cameras as plain functions."""

from __future__ import annotations

import itertools
import math
import re
import subprocess
import sys
from pathlib import Path

import av
import numpy as np
import pytest

from phasmid.cli.commands.render import frame_ticks, overlay_text, parse_size
from phasmid.shared.schema import messages as m
from phasmid.shared.settings.config import RenderConfig

SMALL = ["--set", "render.width=320", "--set", "render.height=180"]


def phasmid(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "phasmid.cli.main", *args], capture_output=True, text=True, timeout=300)


def decoded(path: Path) -> tuple[list[np.ndarray], float]:
    """Every frame (RGB) of a video and its frame rate, through PyAV."""
    with av.open(str(path)) as c:
        stream = c.streams.video[0]
        frames = [f.to_ndarray(format="rgb24") for f in c.decode(stream)]
        return frames, float(stream.average_rate or 0)


# --- plain functions ----------------------------------------------------------------------------


def test_frames_follow_the_rate_and_hold_the_last_tick_over_a_gap():
    stamps = [0.0, 0.01, 0.02, 0.03, 0.2, 0.21]  # ticks 4-19 were never recorded
    ticks = [0, 1, 2, 3, 20, 21]
    frames = frame_ticks(stamps, ticks, rate=20)
    assert [t for t, _ in frames] == pytest.approx([0.0, 0.05, 0.1, 0.15, 0.2])
    assert [k for _, k in frames] == [0, 3, 3, 3, 20]  # the gap holds the picture, no motion is made up
    assert [k for _, k in frame_ticks(stamps, ticks, rate=20, start=0.1, duration=0.1)] == [3, 3, 20]
    assert frame_ticks(stamps, ticks, rate=20, start=5.0) == []


def test_the_overlay_names_the_time_the_command_and_the_pattern():
    drive = m.Drive(tick=120, stamp=1.2, direction="left", pattern="cruse", speed=0.5, source="cli")
    text = overlay_text(1.2, drive, "circle")
    assert "t =   1.2 s" in text and "circle" in text and "left" in text and "0.50" in text
    assert "from cli" in text and "pattern cruse" in text
    assert "no command yet" in overlay_text(0.0, None, "")


def test_film_cameras_stand_where_they_are_named_and_look_at_the_robot():
    from phasmid.services.sim.playback import camera_pose

    cfg, body = RenderConfig(), np.array([2.0, 1.0, 0.25])
    for camera, heading, where in (("chase", 0.0, lambda p: p[0] < body[0] and abs(p[1] - body[1]) < 1e-9),
                                   ("chase", math.pi / 2, lambda p: p[1] < body[1]),
                                   ("side", 0.0, lambda p: p[1] > body[1]),
                                   ("top", 0.0, lambda p: p[2] > body[2] + 3 and abs(p[0] - body[0]) < 1e-9)):
        pose = camera_pose(camera, body, heading, 0.0, cfg)
        eye = np.asarray(pose.p)
        assert where(eye), (camera, heading, eye)
        forward = pose.to_transformation_matrix()[:3, 0]  # SAPIEN cameras look along their +x
        to_body = body - eye
        assert np.dot(forward, to_body / np.linalg.norm(to_body)) > 0.98, camera


def test_a_size_is_width_by_height():
    assert parse_size("640x360") == (640, 360)
    for bad in ("640", "axb", "8x8"):
        with pytest.raises(ValueError, match="--size"):
            parse_size(bad)


# --- through the command line, on a real recording ----------------------------------------------


@pytest.mark.e2e
def test_render_writes_a_video_whose_frames_show_the_robot_moving_under_the_overlay(experiment_runs, tmp_path):
    rec = experiment_runs["forward"]["recording"]
    out = tmp_path / "walk.mp4"
    r = phasmid("render", rec, "--out", str(out), "--size", "320x180", "--rate", "20", "--start", "4", "--duration", "2")
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == str(out)
    assert re.search(r"rendering walk\.mp4: frame 41 of 41 \(100 %\)", r.stderr)  # the progress line
    frames, rate = decoded(out)
    assert len(frames) == 41 and rate == pytest.approx(20)
    assert frames[0].shape == (180, 320, 3)
    # the overlay: white text in a dark band at the top
    band, below = frames[0][:20].astype(float), frames[0][40:].astype(float)
    assert (band.max(axis=2) > 200).sum() > 50 and np.median(band) < np.median(below)
    # the robot walks: the picture changes from frame to frame (the chase camera follows, the legs move)
    steps = [np.abs(a.astype(int) - b.astype(int)).mean() for a, b in itertools.pairwise(frames)]
    assert min(steps) > 0.05 and np.abs(frames[0].astype(int) - frames[-1].astype(int)).mean() > 1.0


@pytest.mark.e2e
def test_render_makes_a_gif_from_above_and_refuses_what_it_cannot_write(experiment_runs, tmp_path):
    rec = experiment_runs["circle"]["recording"]
    out = tmp_path / "circle.gif"
    r = phasmid("render", rec, "--out", str(out), "--camera", "top", "--size", "160x120", "--rate", "5")
    assert r.returncode == 0, r.stderr
    frames, _ = decoded(out)
    assert len(frames) == 61 and frames[0].shape == (120, 160, 3)  # 12 s at 5 per second, both ends
    assert np.abs(frames[0].astype(int) - frames[-1].astype(int)).mean() > 1.0
    r = phasmid("render", rec, "--out", str(tmp_path / "walk.avi"))
    assert r.returncode == 1 and "give a .mp4, .gif or .png" in r.stderr and "Traceback" not in r.stderr
    r = phasmid("render", str(tmp_path / "missing.mcap"))
    assert r.returncode == 1 and "no such file" in r.stderr.lower() and "Traceback" not in r.stderr
    r = phasmid("render", rec, "--size", "321x180")
    assert r.returncode == 1 and "even" in r.stderr


@pytest.mark.e2e
def test_eval_video_puts_the_film_beside_the_report_which_shows_it(experiment_runs, tmp_path):
    rec = experiment_runs["forward"]["recording"]
    r = phasmid("eval", rec, "--out", str(tmp_path), "--video", *SMALL, "--set", "render.rate=5")
    assert r.returncode == 0, r.stderr
    assert str(tmp_path / "walk.mp4") in r.stdout.splitlines()
    frames, _ = decoded(tmp_path / "walk.mp4")
    assert len(frames) == 61 and frames[0].shape == (180, 320, 3)
    page = (tmp_path / "report.html").read_text()
    assert '<video controls width="640" src="walk.mp4" poster="data:image/png;base64,' in page
    assert page.index("Body trajectory") < page.index("<video") < page.index("<h2>Metrics</h2>")


@pytest.mark.e2e
def test_the_filmed_robot_stands_where_the_recording_says(experiment_runs):
    """Each link of the played-back robot is where the recorded joints and pose put it, as the
    URDF's own kinematics (shared/recording/visualization.py) computes it."""
    from phasmid.cli.commands.render import read_walk
    from phasmid.evaluation.reader import Recording
    from phasmid.services.sim.playback import Playback
    from phasmid.shared.recording.visualization import UrdfModel, link_transforms
    from phasmid.shared.settings.config import Config
    from phasmid.shared.world import robot as R

    rec_path = experiment_runs["circle"]["recording"]
    walk = read_walk(rec_path)
    tick = walk.ticks[len(walk.ticks) // 2]
    with Recording(rec_path) as rec:
        joints = next(j for _s, j, _t in rec.messages("sim/joints") if j.tick == tick)
        pose = next(p for _s, p, _t in rec.messages("sim/pose") if p.tick == tick)
    play = Playback(Config(), [], 1.0, "chase", (64, 48), walk.extent())
    play.pose_robot(walk.bodies[tick])
    world: dict[str, np.ndarray] = {}
    transforms = link_transforms(UrdfModel.parse(R.urdf()), joints, pose).transforms
    for t in transforms:  # parents come before children
        local = np.eye(4)
        q = t.rotation
        local[:3, :3] = _matrix(q.x, q.y, q.z, q.w)
        local[:3, 3] = [t.translation.x, t.translation.y, t.translation.z]
        world[t.child_frame_id] = (world[t.parent_frame_id] if t.parent_frame_id in world else np.eye(4)) @ local
    for name, link in play.robot.links.items():
        assert np.asarray(link.entity_pose.p) == pytest.approx(world[name][:3, 3], abs=1e-4), name


def _matrix(x: float, y: float, z: float, w: float) -> np.ndarray:
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
