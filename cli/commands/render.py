"""``phasmid render``: a recording on video, the robot walking with the time, the command and the pattern.

The recording's measured joints and base pose are played back into the sim's scene of the same
world (services/sim/playback.py), filmed offscreen on the CPU renderer and written by
imageio-ffmpeg (imageio's ffmpeg plugin; its wheel brings an ffmpeg binary): H.264 MP4, or GIF
with a palette made for the clip; or one still as PNG. ``read_walk`` and ``frame_ticks`` are plain functions of the
recording, testable without a renderer.
"""

from __future__ import annotations

import argparse
import bisect
import io
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from phasmid.shared.recording.segments import base_path
from phasmid.shared.schema import messages as m
from phasmid.shared.settings.config import Config

from ..options import command, film_config, one_recording
from .evaluate import ReadProgress

FORMATS = (".mp4", ".gif", ".png")  # .png: one still, the frame at --start
_FONT_PX = 15  # overlay text height at 360 rows; scaled with the picture's height
_BAND_ALPHA = 150  # of 255: the caption's band darkens the picture under it
_SKY_TOP, _SKY_HORIZON = (150, 180, 215), (215, 225, 232)  # RGB, top of the picture to its bottom


class RenderError(Exception):
    """The recording cannot be rendered (the message says why, in one line)."""


@dataclass
class Walk:
    """What a video needs of a recording, by tick: where the body and joints were, what was commanded."""

    ticks: list[int] = field(default_factory=list)  # ticks with both sim/joints and sim/pose, ascending
    stamps: list[float] = field(default_factory=list)  # their sim time (s)
    bodies: dict[int, Any] = field(default_factory=dict)  # tick -> BodyFrame
    drives: list[tuple[int, m.Drive]] = field(default_factory=list)  # control/drive changes (tick, drive)
    worlds: list[tuple[int, m.WorldState]] = field(default_factory=list)  # sim/world as it changed
    experiment: str = ""

    def drive_at(self, tick: int) -> m.Drive | None:
        """The drive in force at ``tick`` (the last change at or before it)."""
        return _in_force(self.drives, tick)

    def world_at(self, tick: int) -> m.WorldState | None:
        """The world at ``tick``; before its first message, the first one."""
        return _in_force(self.worlds, tick) or (self.worlds[0][1] if self.worlds else None)

    def extent(self) -> tuple[float, float, float, float]:
        """(x0, y0, x1, y1): the ground the body covered (m)."""
        xy = np.array([b.position[:2] for b in self.bodies.values()])
        return float(xy[:, 0].min()), float(xy[:, 1].min()), float(xy[:, 0].max()), float(xy[:, 1].max())


def _in_force(changes: list[tuple[int, Any]], tick: int) -> Any:
    """The value of the last (tick, value) change at or before ``tick``, or None."""
    k = bisect.bisect_right(changes, tick, key=lambda c: c[0]) - 1
    return changes[k][1] if k >= 0 else None


def read_walk(recording: str | Path | list[Path]) -> Walk:
    """One pass over a recording for its bodies (``sim/joints`` + ``sim/pose`` of each tick), the
    drive changes, the world and the experiment's name. RenderError when it cannot be read or
    lacks the body."""
    from phasmid.evaluation.reader import Recording, RecordingError
    from phasmid.services.sim import BodyFrame

    joints: dict[int, m.JointState] = {}
    poses: dict[int, m.BodyPose] = {}
    walk = Walk()

    def on_drive(_s: str, d: m.Drive, _r: object) -> None:
        last = walk.drives[-1][1] if walk.drives else None
        if last is None or (d.direction, d.pattern, d.speed, d.source) != (last.direction, last.pattern, last.speed, last.source):
            walk.drives.append((d.tick, d))

    def on_event(_s: str, e: m.ExperimentEvent, _r: object) -> None:
        if e.event == "start" and not walk.experiment:
            walk.experiment = str(e.detail.get("experiment", ""))

    try:
        with Recording(recording) as rec:
            missing = [s for s in ("sim/joints", "sim/pose") if not rec.has(s)]
            if missing:
                raise RenderError(f"{rec.path}: no {' and no '.join(missing)}: nothing to play back")
            rec.scan([("sim/joints", lambda _s, j, _r: joints.setdefault(j.tick, j), False),
                      ("sim/pose", lambda _s, p, _r: poses.setdefault(p.tick, p), False),
                      ("sim/world", lambda _s, w, _r: walk.worlds.append((w.tick, w)), False),
                      ("control/drive", on_drive, False), ("experiment/events", on_event, False)])
    except RecordingError as e:
        raise RenderError(str(e)) from e
    for tick in sorted(joints.keys() & poses.keys()):
        j, p = joints[tick], poses[tick]
        pos, q = p.pose.position, p.pose.orientation
        walk.ticks.append(tick)
        walk.stamps.append(p.stamp)
        walk.bodies[tick] = BodyFrame((pos.x, pos.y, pos.z), (q.x, q.y, q.z, q.w), j.position, j.head)
    if not walk.ticks:
        raise RenderError("the recording has no tick with both sim/joints and sim/pose: nothing to play back")
    return walk


def frame_ticks(stamps: list[float], ticks: list[int], rate: float, start: float = 0.0,
                duration: float | None = None) -> list[tuple[float, int]]:
    """(time since the walk's first tick, tick shown) for each frame at ``rate`` per second, from
    ``start`` s for ``duration`` s (default: to the end): the last recorded tick at or before each
    frame's time, so a gap in the recording holds the picture rather than inventing motion."""
    t0, t_end = stamps[0], stamps[-1]
    first = t0 + max(0.0, start)
    last = t_end if duration is None else min(t_end, first + duration)
    n = int(np.floor((last - first) * rate + 1e-9)) + 1 if last >= first else 0
    out = []
    for k in range(n):
        t = first + k / rate
        i = max(0, bisect.bisect_right(stamps, t + 1e-9) - 1)
        out.append((t - t0, ticks[i]))
    return out


def overlay_text(t: float, drive: m.Drive | None, experiment: str) -> str:
    """The caption of one frame: the time, the experiment, the command and the pattern."""
    head = f"t = {t:5.1f} s" + (f"  |  {experiment}" if experiment else "")
    if drive is None:
        return head + "  |  no command yet"
    return f"{head}  |  {drive.direction}, speed {drive.speed:.2f}, from {drive.source}  |  pattern {drive.pattern}"


class Composer:
    """A film frame from a rendered picture: a sky where nothing was drawn (alpha 0), and the
    caption in a dark band at the top. Works on Pillow images, in C: about 2 ms a 640x360 frame."""

    def __init__(self, width: int, height: int) -> None:
        from PIL import Image, ImageFont

        rows = np.linspace(0.0, 1.0, height)[:, None, None]
        sky = np.asarray(_SKY_TOP) * (1 - rows) + np.asarray(_SKY_HORIZON) * rows
        self.sky = Image.fromarray(np.broadcast_to(np.concatenate([sky, np.full((height, 1, 1), 255)], axis=2),
                                                   (height, width, 4)).astype(np.uint8), "RGBA")
        self.px = max(9, round(_FONT_PX * height / 360))
        self.band = round(self.px * 1.7)
        try:
            self.font = ImageFont.load_default(size=self.px)
        except (TypeError, OSError):  # a Pillow without FreeType: its small bitmap font
            self.font = ImageFont.load_default()

    def compose(self, picture: np.ndarray, text: str):
        """The frame (a Pillow RGB image) of an RGBA picture with its caption."""
        from PIL import Image, ImageDraw

        img = Image.alpha_composite(self.sky, Image.fromarray(picture, "RGBA")).convert("RGB")
        draw = ImageDraw.Draw(img, "RGBA")  # RGBA colours on an RGB image: blended into it
        draw.rectangle((0, 0, img.width, self.band), fill=(0, 0, 0, _BAND_ALPHA))
        draw.text((round(self.px * 0.6), round(self.px * 0.3)), text, fill=(255, 255, 255), font=self.font)
        return img


def open_writer(out: Path, size: tuple[int, int], rate: float, quality: float):
    """An imageio-ffmpeg writer (a generator to ``send`` RGB frames to) for ``out``'s format."""
    import imageio_ffmpeg

    if out.suffix.lower() == ".gif":
        # one palette for the whole clip (ffmpeg buffers it), ordered dither: far smaller and
        # cleaner than the web-safe palette ffmpeg uses by default
        params = ["-filter_complex", "split[a][b];[a]palettegen=stats_mode=diff[p];[b][p]paletteuse=dither=bayer",
                  "-loop", "0"]
        writer = imageio_ffmpeg.write_frames(str(out), size, fps=rate, codec="gif", pix_fmt_out="rgb8",
                                             macro_block_size=1, output_params=params, ffmpeg_log_level="error")
    else:
        # x264's "veryfast" preset halves the encoder's CPU per frame for a file ~20 % larger: the
        # encoder shares the machine's cores with the renderer
        writer = imageio_ffmpeg.write_frames(str(out), size, fps=rate, codec="libx264", quality=quality,
                                             macro_block_size=2, ffmpeg_log_level="error",
                                             output_params=["-preset", "veryfast"])
    writer.send(None)  # start ffmpeg
    return writer


def frame_progress(out: Path) -> ReadProgress:
    """``progress(frames done, frames in all)`` of one film: the evaluation's progress line, with
    every render's closing line shown."""
    return ReadProgress(lambda done, total, seconds: f"  rendering {out.name}: frame {done} of {total} "
                        f"({100 * done / max(total, 1):.0f} %) in {seconds:.0f} s", quiet_when_quick=False)


@dataclass
class Rendered:
    """What ``render`` wrote: the video, its frames, the time they span, how long it took, and a
    still (PNG) from the middle of the walk for reports."""

    path: Path
    frames: int
    walked_s: float
    wall_s: float
    still_png: bytes


def render(cfg: Config, recording: str | Path | list[Path], out: Path, camera: str | None = None,
           size: tuple[int, int] | None = None, rate: float | None = None, start: float = 0.0,
           duration: float | None = None, progress: Callable[[int, int], None] | None = None) -> Rendered:
    """Film a recording into ``out`` (.mp4 or .gif); the options default to ``cfg.render``."""
    from phasmid.services.sim import Playback, RenderUnavailable

    t_begin = time.monotonic()
    r = cfg.render
    camera = camera or r.camera
    width, height = size or (r.width, r.height)
    rate = rate or r.rate
    if out.suffix.lower() not in FORMATS:
        raise RenderError(f"{out}: give a .mp4, .gif or .png file name (the format follows it; .png: one still)")
    if out.suffix.lower() == ".mp4" and (width % 2 or height % 2):
        raise RenderError(f"--size {width}x{height}: H.264 needs an even width and height")
    walk = read_walk(recording)
    frames = frame_ticks(walk.stamps, walk.ticks, rate, start, duration)
    still_only = out.suffix.lower() == ".png"
    frames = frames[:1] if still_only else frames
    if not frames:
        raise RenderError(f"nothing to render from {start} s: the walk lasts {walk.stamps[-1] - walk.stamps[0]:.1f} s")
    world = walk.world_at(frames[0][1])
    try:
        play = Playback(cfg, list(world.objects) if world else [], world.ground_friction if world else 1.0,
                        camera, (width, height), walk.extent())  # type: ignore[arg-type]
    except RenderUnavailable as e:
        raise RenderError(str(e)) from e
    composer = Composer(width, height)
    out.parent.mkdir(parents=True, exist_ok=True)
    writer = None if still_only else open_writer(out, (width, height), rate, r.quality)
    still = b""
    shown_world = world
    try:
        for k, (t, tick) in enumerate(frames):
            now_world = walk.world_at(tick)
            if now_world is not shown_world and now_world is not None:  # `sim/world add/remove` during the run
                play.scene.clear()
                for obj in now_world.objects:
                    play.scene.add(obj)
                shown_world = now_world
            frame = composer.compose(play.frame(walk.bodies[tick], 1.0 / rate),
                                     overlay_text(t, walk.drive_at(tick), walk.experiment))
            if writer is not None:
                writer.send(frame.tobytes())
            if k == len(frames) // 2:
                buf = io.BytesIO()
                frame.save(buf, format="PNG")
                still = buf.getvalue()
            if progress is not None:
                progress(k + 1, len(frames))
    finally:
        if writer is not None:
            writer.close()
    if still_only:
        out.write_bytes(still)
    return Rendered(out, len(frames), frames[-1][0] - frames[0][0] + 1.0 / rate, time.monotonic() - t_begin, still)


def parse_size(text: str) -> tuple[int, int]:
    """``WxH`` -> (W, H); ValueError naming the expected form."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ValueError(f"--size {text!r}: give WIDTHxHEIGHT, e.g. 640x360") from None
    if not (16 <= w <= 3840 and 16 <= h <= 2160):
        raise ValueError(f"--size {text!r}: between 16x16 and 3840x2160")
    return w, h


def main_render(cfg: Config, recording: str | Path | list[Path], out: Path, **options: Any) -> int:
    """``phasmid render``: 0 and the video's path on stdout, or 1 and one line saying why."""
    try:
        done = render(cfg, recording, out, progress=frame_progress(out), **options)
    except RenderError as e:
        print(f"phasmid render: {e}", file=sys.stderr)
        return 1
    except Exception as e:  # the renderer or ffmpeg failing in a way nobody foresaw: one line
        print(f"phasmid render: cannot render {recording}: {type(e).__name__}: {e}", file=sys.stderr)
        return 1
    print(f"rendered {done.frames} frames ({done.walked_s:.1f} s of walking) in {done.wall_s:.1f} s", file=sys.stderr)
    print(done.path)
    return 0


def register(sub: Any) -> None:
    """The ``render`` command and its options."""
    rd = command(sub, "render", cmd_render, "the walk on video: the recorded joints and pose played back into the "
                 "sim's scene, filmed offscreen (MP4 or GIF)", config=False)
    rd.add_argument("recordings", nargs="+", metavar="RECORDING", help="a file, a run folder or segment files: one recording")
    rd.add_argument("--out", help="the video, .mp4 or .gif, or one still, .png (default: walk.mp4 in a run folder, X.mp4 beside X.mcap)")
    rd.add_argument("--camera", choices=("chase", "side", "top", "head"),
                    help="chase (behind, default), side, top, or head (the robot's own camera)")
    rd.add_argument("--size", metavar="WxH", help="picture size (default 640x360)")
    rd.add_argument("--rate", type=float, help="frames per second (default 20)")
    rd.add_argument("--start", type=float, default=0.0, help="s into the walk to begin at (default 0)")
    rd.add_argument("--duration", type=float, help="s of walk to film (default: to the end)")
    rd.add_argument("--set", dest="film_settings", action="append", default=[], metavar="render.KEY=VALUE",
                    help="any other setting of the film, e.g. render.shader=default (repeatable; shared/settings/config.py)")


def default_video(recording: str | list[Path]) -> Path:
    """walk.mp4 beside a recording file, or inside a run folder."""
    first = Path(recording if isinstance(recording, str) else recording[0])
    if first.is_dir():
        return first / "walk.mp4"
    base = base_path(first) if isinstance(recording, list) else first
    return base.parent / (base.stem + ".mp4")


def cmd_render(_cfg: None, a: argparse.Namespace) -> int:
    """Film the one recording named."""
    recording = one_recording(a.recordings, "render")
    cfg = film_config(a, "render")
    if recording is None or cfg is None:
        return 2
    try:
        size = parse_size(a.size) if a.size else None
    except ValueError as e:
        print(f"phasmid render: {e}", file=sys.stderr)
        return 2
    out = Path(a.out) if a.out else default_video(recording)
    return main_render(cfg, recording, out, camera=a.camera, size=size, rate=a.rate, start=a.start, duration=a.duration)
