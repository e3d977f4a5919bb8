"""The run's recording as a sequence of segments: the next one opened when the current one is
full (``recorder.split_mb``) or old (``recorder.split_s``), and when the disk failed and works
again (docs/recording-and-evaluation.md, Disk faults, and segments by size and age).

A write that fails (ENOSPC, EIO) closes the segment as far as the disk allows, says so on the
log and in the status, and the recorder goes on draining the bus: the robot keeps running, and
the messages of the pause are counted as lost. Every ``recorder.retry_s`` it tries a new
segment; the first that takes its header resumes the recording.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from phasmid.shared.recording.segments import open_next_segment
from phasmid.shared.recording.visualization import SceneDeriver
from phasmid.shared.runtime.service import OTHER_KEYS
from phasmid.shared.runtime.tick_horizon import horizon_of
from phasmid.shared.settings.config import Config, node_params
from phasmid.shared.world import robot as R

from .params import RecorderParams
from .recording import Recording
from .write_behind import WriteBehind

HEADER_WITHIN = 2.0  # s a new segment's header may take to reach the disk before it counts as failed
LOST_KEYS = 256  # keys whose lost messages are counted one by one; the rest together


class SegmentWriter:
    """Writes the samples it is given into the current segment of ``base``."""

    def __init__(self, cfg: Config, base: Path, metadata: Callable[[str], dict[str, str]],
                 log: Callable[..., None], status: dict[str, Any], viz: SceneDeriver | None,
                 on_reject: Callable[..., None]) -> None:
        self.cfg = cfg
        self.params: RecorderParams = node_params(cfg, "recorder", RecorderParams)
        self.base = base
        self.metadata = metadata  # the `run` metadata of a segment, by its file name
        self.log = log
        self.status = status
        self.viz = viz
        self.on_reject = on_reject
        self.horizon = horizon_of(cfg)  # one for the run: a new segment does not forget the clock
        self.rec: Recording | None = None
        self.file: WriteBehind | None = None
        self.out: Path | None = None
        self.opened = 0.0
        self.lost: dict[str, int] = {}  # per key, messages not recorded since the last segment's start
        self.reports: list[dict[str, Any]] = []
        self.urdf: bytes | None = None
        self._retry_at = 0.0
        self._backlog_limit = int(self.params.backlog_mb * 1e6)
        self.open()

    # --- segments ------------------------------------------------------------------------------

    def open(self) -> bool:
        """Start the next segment; False (and closed again) when the disk does not take it."""
        rc = self.params
        try:
            out, f = open_next_segment(self.base)
        except OSError as e:
            self._paused(f"cannot create a segment of {self.base}: {e.strerror or e}")
            return False
        wb = WriteBehind(f)
        try:
            rec = Recording(wb, self.cfg.bus.robot, compression=rc.compression, chunk_size=rc.chunk_size,
                            max_payload=self.cfg.bus.max_payload, on_reject=self.on_reject, viz=self.viz,
                            horizon=self.horizon, max_keys_per_topic=rc.max_keys_per_topic, viz_at=rc.viz_at,
                            viz_keep_bytes=int(rc.viz_keep_mb * 1e6))
            rec.metadata("run", self.metadata(out.name))
            if self.lost:
                rec.lost = dict(self.lost)  # what the pause before this segment cost, in its report
            if self.urdf is not None:
                rec.attach("robot.urdf", "application/xml", self.urdf)
            rec.flush()
            wb.drain(HEADER_WITHIN)  # a disk that cannot take the header is no better than before
        except OSError as e:
            self._discard(wb, out)
            self._paused(f"cannot write {out}: {e.strerror or e}")
            return False
        resumed = str(self.status.get("recording", "")).startswith("paused")
        self.rec, self.file, self.out, self.opened = rec, wb, out, time.monotonic()
        self.lost = {}
        self.status.update(out=str(out), recording="writing")
        if resumed:
            self.log("info", "recording_resumed", f"writing works again: recording resumed into {out}")
        return True

    def _discard(self, wb: WriteBehind, out: Path) -> None:
        """A segment the disk did not take even its header of: removed, it holds nothing."""
        with contextlib.suppress(OSError):
            wb.close(timeout=1.0)
        with contextlib.suppress(OSError):
            out.unlink()

    def close(self) -> dict[str, Any] | None:
        """End the current segment with its report and footer; its report, or None if the disk
        failed on the way (the segment then ends where the disk stopped: `phasmid recover`)."""
        rec, wb, self.rec, self.file = self.rec, self.file, None, None
        if rec is None or wb is None:
            return None
        try:
            if self.urdf is None:
                rec.attach("robot.urdf", "application/xml", R.urdf().encode())
                rec.metadata("urdf", {"source": "recorder (the sim did not answer sim/urdf)"})
            report = rec.finish()
            wb.close()
        except OSError as e:
            with contextlib.suppress(OSError):
                wb.close(timeout=1.0)
            self.log("error", "disk_error", f"{self.out} ends early: {e.strerror or e}")
            return None
        self.reports.append(report)
        return report

    def _paused(self, why: str) -> None:
        if not str(self.status.get("recording", "")).startswith("paused"):  # logged once per pause
            self.log("error", "disk_error", f"{why}; the robot keeps running, what comes meanwhile is counted as "
                     f"lost, and a new segment is tried every {self.params.retry_s:g} s")
        self.status.update(recording=f"paused: {why}")
        self._retry_at = time.monotonic() + self.params.retry_s

    def _failed(self, e: OSError) -> None:
        """The disk failed under the current segment: close it as far as it goes, pause."""
        wb, self.rec, self.file = self.file, None, None
        if wb is not None:
            with contextlib.suppress(OSError):
                wb.close(timeout=1.0)
        self._paused(f"cannot write {self.out}: {e.strerror or e}")

    # --- samples -------------------------------------------------------------------------------

    def add(self, key: str, data: bytes, receive_ns: int) -> None:
        """Record one sample, or count it as lost (paused, or the disk too far behind)."""
        if self.rec is None or self.file is None:
            self._lose(key)
            return
        if self.file.backlog > self._backlog_limit:  # the disk is that far behind: this one is dropped
            self.lost_in(self.rec.lost, key)
            return
        try:
            self.rec.add(key, data, receive_ns)
        except OSError as e:
            self._failed(e)
            self._lose(key)

    def _lose(self, key: str) -> None:
        self.lost_in(self.lost, key)

    @staticmethod
    def lost_in(table: dict[str, int], key: str) -> None:
        """One more message lost on ``key`` (at most LOST_KEYS keys counted one by one)."""
        if key not in table and len(table) >= LOST_KEYS:
            key = OTHER_KEYS
        table[key] = table.get(key, 0) + 1

    def set_urdf(self, urdf: bytes) -> None:
        """The sim's URDF: attached to this segment and to every later one."""
        self.urdf = urdf
        if self.rec is not None:
            try:
                self.rec.attach("robot.urdf", "application/xml", urdf)
                self.rec.set_urdf(urdf.decode(), time.time_ns())
            except OSError as e:
                self._failed(e)
            except (ValueError, UnicodeDecodeError) as e:
                self.log("warning", "urdf_unreadable", f"the sim's URDF cannot be drawn ({e}); the robot is drawn "
                         "from this installation's URDF")

    def flush(self) -> None:
        """Push the open chunk to the file; split or retry where it is time to."""
        now = time.monotonic()
        if self.rec is None:
            if now >= self._retry_at:
                self.open()
            return
        rc = self.params
        try:
            self.rec.flush()
            assert self.file is not None
            self.file.flush()
        except OSError as e:
            self._failed(e)
            return
        self.status["messages"] = sum(r["messages"] for r in self.reports) + self.rec.messages
        if (rc.split_mb and self.file.tell() >= rc.split_mb * 1e6) or (rc.split_s and now - self.opened >= rc.split_s):
            self.close()
            self.open()
