"""Recording health: messages per channel, tick gaps, lockstep stalls, rejected inputs,
real-time factor and the latency of each hop of the loop (from the recorder's receive times)."""

from __future__ import annotations

import json
from typing import Any

import numpy as np
from phasmid.shared import robot as R

from .reader import Recording

# Hops of the lockstep loop: (name, upstream topic, downstream topic, tick offset of the downstream).
# The receive-time difference of a tick's two messages is the hop's latency (transport + compute).
HOPS = (
    ("sim -> legs-local", "sim/joints", "legs/0/behaviour", 0),
    ("legs-local -> patterns", "legs/0/behaviour", "patterns/motivation", 0),
    ("legs-local -> legs-motor", "legs/0/behaviour", "legs/0/command", 1),
    ("legs-motor -> sim", "legs/0/command", "sim/clock", 1),
    ("sim -> control", "sim/clock", "control/drive", 0),
)


def _receive_times(rec: Recording, suffix: str) -> dict[int, int]:
    out: dict[int, int] = {}
    for _s, msg, t in rec.messages(suffix):
        tick = getattr(msg, "tick", None)
        if tick is not None and tick not in out:
            out[tick] = t
    return out


def health(rec: Recording) -> dict[str, Any]:
    """Channel counts, gaps, stalls, rejections, real-time factor, hop latencies."""
    meta = rec.metadata()
    report = json.loads(meta["recording_report"]["json"]) if "recording_report" in meta else None
    channels = {}
    for suffix, ch in sorted(rec.channels.items()):
        row: dict[str, Any] = {"count": ch.count, "schema": ch.schema}
        if report and ch.topic in report.get("channels", {}):
            c = report["channels"][ch.topic]
            row.update(missing_ticks=c["missing_ticks"], duplicates=c["duplicates"], rejected=c["rejected"])
        channels[suffix] = row
    stalls, rejected, errors = [], 0, []
    for suffix in [s for s in rec.channels if s.startswith("log/")]:
        for _s, ev, _ in rec.messages(suffix):
            if ev.event == "stall":
                stalls.append({"process": ev.process, "tick": ev.tick, "message": ev.message})
            elif ev.event == "rejected_input":
                rejected += 1
            elif ev.level == "error":
                errors.append({"process": ev.process, "event": ev.event, "message": ev.message})
    clock = _receive_times(rec, "sim/clock")
    out: dict[str, Any] = {"channels": channels, "stalls": stalls, "rejected_inputs": rejected, "errors": errors,
                           "recorder_report": report is not None}
    cfg = rec.run_config()
    dt = float(cfg.get("time", {}).get("control_dt", 0.01))
    out["mode"] = cfg.get("time", {}).get("mode", "unknown")
    if len(clock) > 10:
        ticks = sorted(clock)
        span = (clock[ticks[-1]] - clock[ticks[0]]) / 1e9
        out["real_time_factor"] = (ticks[-1] - ticks[0]) * dt / span if span > 0 else 0.0
    latencies = {}
    cache: dict[str, dict[int, int]] = {"sim/clock": clock}
    for name, up, down, offset in HOPS:
        if not (rec.has(up) and rec.has(down)):
            continue
        for s in (up, down):
            if s not in cache:
                cache[s] = _receive_times(rec, s)
        a, b = cache[up], cache[down]
        d = [(b[k + offset] - a[k]) / 1e6 for k in a if k + offset in b]
        if d:
            latencies[name] = {"median_ms": float(np.median(d)), "p95_ms": float(np.percentile(d, 95))}
    out["hop_latency"] = latencies
    out["legs_recorded"] = [i for i in range(R.LEG_COUNT) if rec.has(f"legs/{i}/behaviour")]
    return out
