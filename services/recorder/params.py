"""The recorder's parameters: ``[recorder]`` in a run's configuration."""

from __future__ import annotations

from typing import Annotated, Literal

from msgspec import Meta, Struct

from phasmid.shared.settings.config import NonNegFloat, PositiveFloat, PositiveInt


class RecorderParams(Struct, kw_only=True, forbid_unknown_fields=True):
    """MCAP recording (docs/recording-and-evaluation.md)."""

    out: str = ""  # the recording X.mcap (X.001.mcap, … after a restart) or a folder; empty: runs/<timestamp>/run.mcap
    keyexpr: str = "**"  # below phasmid/<robot>/
    # At least every 0.5 s (docs/recording-and-evaluation.md); half that keeps the loss of a SIGKILL well under.
    flush_interval: PositiveFloat = 0.25
    compression: Literal["zstd", "lz4", "none"] = "zstd"
    chunk_size: PositiveInt = 256 * 1024
    # Derive Foxglove's viz/* channels (transforms, joints by name, scene, log;
    # shared/recording/visualization.py) so a recording opens in 3D...
    viz: bool = True
    # ...with the transforms and joints on every n-th tick: 2 (50 Hz, smooth in Foxglove's 3D
    # panel) halves what they cost the loop (benchmark recorder_viz, docs/performance.md). The
    # live view sends every tick.
    viz_every: Annotated[int, Meta(ge=1, le=100)] = 2
    # When the per-tick ones are derived: "close" (each segment's, from its sim/joints and sim/pose
    # kept meanwhile: the run's loop does not pay for them) or "live" (as their sources come).
    viz_at: Literal["close", "live"] = "close"
    # MB of kept sources at most; past it they are derived at once (a long realtime run's memory)
    viz_keep_mb: PositiveFloat = 32.0
    # Keys of one topic pattern with a channel of their own (legs/*/command: six); the keys past
    # them, and keys of no topic, share the recording/unlisted channel.
    max_keys_per_topic: Annotated[int, Meta(ge=1)] = 64
    # A segment ends and the next begins past this size (MB) or age (s); 0: never. A long
    # `phasmid up` then leaves files of a size one can copy and open.
    split_mb: NonNegFloat = 0.0
    split_s: NonNegFloat = 0.0
    # MB the disk may be behind the recorder (services/recorder/write_behind.py); past it each
    # message is dropped and counted as lost, so a slow disk never holds up the publishers.
    backlog_mb: PositiveFloat = 64.0
    # s between attempts to open a new segment after the disk failed (ENOSPC, EIO).
    retry_s: PositiveFloat = 2.0
