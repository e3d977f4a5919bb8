"""The recorder's own loop: every topic under phasmid/<robot>/ into MCAP (docs/recording-and-evaluation.md).

``--out runs/x/run.mcap`` names the recording; this process writes its next free segment (that
file first, then ``runs/x/run.001.mcap``, …: segments.py), and never truncates a file: a recorder
restarted after a crash leaves its predecessor's segment as it was.

Consumes ``phasmid/<robot>/**``; publishes only its own log events. zenoh queues the samples;
the main thread validates them and hands them to the segment (segment_writer.py), whose own
thread writes them (write_behind.py); every ``recorder.flush_interval`` seconds the open chunk
goes to the disk, so a SIGKILL loses at most that much. At stop it drains the queue, writes the
per-channel report as metadata and prints it.
"""

from __future__ import annotations

import json
import socket
import subprocess
import threading
import time
from datetime import UTC, datetime
from pathlib import Path

import zenoh

from phasmid.shared.recording.visualization import SceneDeriver
from phasmid.shared.runtime.bundle import Unpacker
from phasmid.shared.runtime.run_identity import foreign_run
from phasmid.shared.runtime.service import Service
from phasmid.shared.settings.config import config_to_json, node_params
from phasmid.shared.settings.run_config import identity
from phasmid.shared.world import robot as R

from .params import RecorderParams
from .recording import format_report
from .segment_writer import SegmentWriter

DRAIN_QUIET = 0.3  # s without a new sample after a stop request before the file is closed
DRAIN_MAX = 3.0  # s after a stop request at most, even while samples keep coming
FIFO_CAPACITY = 100_000  # samples zenoh may queue for us (~2 s of a walking run at full speed)
DRAIN_BATCH = 2_000  # samples written before the loop looks at flushing and stopping again
POLL_INTERVAL = 0.005  # s to sleep when the queue is empty (fewer wake-ups; a tick's messages then come as one batch)
URDF_QUERY_EVERY = 0.5  # s between attempts to fetch the URDF from the sim
URDF_QUERY_FOR = 30.0  # s before falling back to the URDF this process generates itself


def git_revision() -> str:
    """The source revision of this installation ("<sha>[-dirty]"), or "unknown"."""
    here = Path(__file__).resolve().parent
    try:
        sha = subprocess.run(["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True, text=True,
                             timeout=5, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(here), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=5).stdout.strip()
        return sha + ("-dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def default_out_path() -> Path:
    return Path("runs") / datetime.now().strftime("%Y%m%d-%H%M%S") / "run.mcap"


def run(svc: Service, base: Path, command_line: str) -> int:
    """Record until stopped into the segments of ``base``, from its next free one."""
    cfg = svc.config
    params = node_params(cfg, "recorder", RecorderParams)
    started = datetime.now(UTC).isoformat()

    def run_metadata(segment: str) -> dict[str, str]:
        return {
            "config": config_to_json(cfg),  # the run's, as served on run/config (docs/deployment.md)
            **identity(cfg),
            "git_revision": git_revision(),
            "command_line": command_line,
            "seed": str(cfg.run.seed),
            "run_id": cfg.run.id,
            "robot": cfg.bus.robot,
            "host": socket.gethostname(),
            "started": started,
            "segment": segment,
        }

    # The viz/* channels start from this installation's URDF (the sim's is the same code, and
    # the run's version check makes it the same version) and switch to the sim's when it answers.
    viz = SceneDeriver(R.urdf(), params.viz_every) if params.viz else None
    writer = SegmentWriter(cfg, base, run_metadata, svc.log, svc.status, viz, svc.reject)
    # A FIFO handler (no Python callback per sample) drained in batches by this thread: the
    # per-sample callback and thread hand-off cost ~45 µs of CPU per message here, the
    # drain loop ~10 µs (benchmarks: recorder_bus). The thread never waits for the disk
    # (write_behind.py), so the FIFO never fills and holds up the router.
    sub = svc.raw_subscribe(svc.keys.key(params.keyexpr), zenoh.handlers.FifoChannel(FIFO_CAPACITY))
    urdf: dict[str, bytes | None] = {}
    # the sim may come up after the recorder: ask until it answers
    urdf_thread = threading.Thread(target=lambda: urdf.update(
        data=svc.first_answer(svc.keys.key("sim/urdf"), URDF_QUERY_EVERY, URDF_QUERY_FOR)), daemon=True)
    urdf_thread.start()
    svc.announce()
    svc.log("info", "recording", f"recording {svc.keys.key(params.keyexpr)} to {writer.out}")
    last_flush = time.monotonic()
    last_sample = time.monotonic()
    clock_key = svc.keys.key("sim/clock")
    run_id = cfg.run.id
    unpacker = Unpacker(svc.keys, cfg.bus.max_payload)
    attached = False
    stop_by: float | None = None
    while True:
        svc.beat()
        got = 0
        while got < DRAIN_BATCH:
            sample = sub.try_recv()
            if sample is None:
                break
            got += 1
            if (foreign := foreign_run(sample, run_id)) is not None:  # not this run's: never recorded as its own
                svc.reject(str(sample.key_expr), foreign)
                continue
            t0 = time.thread_time()  # CPU time: the recorder's work in the run's work share (benchmarks)
            receive_ns = time.time_ns()
            # a bundle's items each on their own channel, as if they had come one by one
            for key, data in unpacker.expand(str(sample.key_expr), sample.payload.to_bytes(), svc.reject):
                writer.add(key, data, receive_ns)
                svc.sections.ticks += key == clock_key  # the recorder's ticks: the sim's
            svc.sections.add("recording", time.thread_time() - t0)
        if got:
            last_sample = time.monotonic()
        else:
            if svc.stopping and time.monotonic() - last_sample > DRAIN_QUIET:
                break
            time.sleep(POLL_INTERVAL)
        if svc.stopping:
            stop_by = stop_by or time.monotonic() + DRAIN_MAX
            if time.monotonic() > stop_by:
                break
        if not attached and urdf.get("data"):
            writer.set_urdf(urdf["data"])  # type: ignore[arg-type]
            attached = True
        now = time.monotonic()
        if now - last_flush >= params.flush_interval:
            with svc.sections.time("flush"):
                writer.flush()
            last_flush = now
    svc.loop_done()  # closing the last segment can take a while: not a hung loop
    report = writer.close()
    if report is not None:
        print(format_report(report), flush=True)
        svc.log("info", "recording_report", json.dumps(report)[:4000])
    return 0
