"""Recording health: messages per channel, tick gaps, lockstep stalls, rejected inputs,
real-time factor, the latency of each hop of the loop (from the recorder's receive times) and the
segments with the gaps between them."""

from __future__ import annotations

import contextlib
import json
from typing import Any

import numpy as np

from phasmid.shared.schema import dataflow
from phasmid.shared.world import robot as R

from .reader import Recording

# Hops of the lockstep loop, from the dataflow: (name, upstream topic, downstream topic, tick offset
# of the downstream). The receive-time difference of a tick's two messages is the hop's latency
# (transport + compute).


class HealthBuilder:
    """Collects log events and the receive times of the hop topics during one scan."""

    def __init__(self, dt: float) -> None:
        self.dt = dt
        self.stalls: list[dict[str, Any]] = []
        self.errors: list[dict[str, Any]] = []
        self.rejected = 0
        self.times: dict[str, dict[int, int]] = {}
        self.sim_rtf: float | None = None

    def registrations(self) -> list[tuple[str, Any, bool]]:
        topics = {"sim/clock", *(t for _n, up, down, _o in dataflow.active().hops() for t in (up, down))}
        return [("log/*", self._log, False)] + [(t, self._time, True) for t in sorted(topics)]

    def _log(self, _s: str, ev: Any, _r: Any) -> None:
        if ev.event == "finished" and (ev.node or ev.process) == "sim":
            with contextlib.suppress(ValueError):
                self.sim_rtf = float(ev.value)
        elif ev.event == "stall":
            self.stalls.append({"process": ev.process, "tick": ev.tick, "message": ev.message})
        elif ev.event == "rejected_input":
            self.rejected += 1
        elif ev.level == "error":
            self.errors.append({"process": ev.process, "event": ev.event, "message": ev.message})

    def _time(self, suffix: str, _msg: Any, record: Any) -> None:
        # the publish time is the message's simulated stamp: its tick, without decoding it
        tick = round(record.publish_time / 1e9 / self.dt)
        self.times.setdefault(suffix, {}).setdefault(tick, record.log_time)

    def build(self, rec: Recording) -> dict[str, Any]:
        report = recorder_report(rec)
        channels = {}
        for suffix, ch in sorted(rec.channels.items()):
            row: dict[str, Any] = {"count": ch.count, "schema": ch.schema}
            if report and ch.topic in report.get("channels", {}):
                c = report["channels"][ch.topic]
                row.update(missing_ticks=c["missing_ticks"], duplicates=c["duplicates"], rejected=c["rejected"])
            if report:
                row["lost"] = report["lost"].get(ch.topic, 0)
            channels[suffix] = row
        for key, n in sorted((report or {}).get("lost", {}).items()):  # lost entirely: no channel of its own
            if key not in {ch.topic for ch in rec.channels.values()}:
                channels[key.split("/", 2)[-1]] = {"count": 0, "schema": "", "lost": n}
        out: dict[str, Any] = {"channels": channels, "stalls": self.stalls, "rejected_inputs": self.rejected,
                               "errors": self.errors, "recorder_report": report is not None}
        out["mode"] = rec.run_config().get("time", {}).get("mode", "unknown")
        clock = self.times.get("sim/clock", {})
        if self.sim_rtf is not None:
            out["real_time_factor"] = self.sim_rtf  # the sim's own count: simulated time / its wall time
        elif len(clock) > 10:  # a run cut short: from the recorder's receive times (late if it lagged)
            ticks = sorted(clock)
            span = (clock[ticks[-1]] - clock[ticks[0]]) / 1e9
            out["real_time_factor"] = (ticks[-1] - ticks[0]) * self.dt / span if span > 0 else 0.0
        latencies = {}
        for name, up, down, offset in dataflow.active().hops():
            a, b = self.times.get(up, {}), self.times.get(down, {})
            d = [(b[k + offset] - a[k]) / 1e6 for k in a if k + offset in b]
            if d:
                latencies[name] = {"median_ms": float(np.median(d)), "p95_ms": float(np.percentile(d, 95))}
        out["hop_latency"] = latencies
        out["legs_recorded"] = [i for i in range(R.LEG_COUNT) if rec.has(f"legs/{i}/behaviour")]
        out["segments"] = segment_rows(rec)
        return out


def recorder_report(rec: Recording) -> dict[str, Any] | None:
    """The recorders' stop reports, summed over the segments that have one (a killed recorder
    wrote none); None when no segment has one."""
    reports = [json.loads(md["recording_report"]["json"]) for md in rec.segment_metadata() if "recording_report" in md]
    if not reports:
        return None
    channels: dict[str, dict[str, int]] = {}
    lost: dict[str, int] = {}  # per key, what a full or failing disk cost (rosbag2's lost messages)
    for r in reports:
        for topic, c in r.get("channels", {}).items():
            row = channels.setdefault(topic, {"missing_ticks": 0, "duplicates": 0, "rejected": 0})
            for k in row:
                row[k] += c.get(k, 0)
        for key, n in r.get("lost", {}).items():
            lost[key] = lost.get(key, 0) + n
    return {"messages": sum(r.get("messages", 0) for r in reports), "channels": channels, "lost": lost}


def segment_rows(rec: Recording) -> list[dict[str, Any]]:
    """Per segment: its file, messages, first and last receive time (s after the recording's
    first message) and the gap before it (s from the previous segment's last message to its
    first: how long nothing was recorded, e.g. while a crashed recorder was restarted)."""
    segs = rec.segments()
    t0 = min((s.start_ns for s in segs if s.messages), default=0)
    rows, prev_end = [], None
    for s in segs:
        row: dict[str, Any] = {"file": s.path.name, "messages": s.messages,
                               "first_s": (s.start_ns - t0) / 1e9 if s.messages else None,
                               "last_s": (s.end_ns - t0) / 1e9 if s.messages else None, "gap_before_s": None}
        if s.messages:
            if prev_end is not None:
                row["gap_before_s"] = (s.start_ns - prev_end) / 1e9
            prev_end = s.end_ns
        rows.append(row)
    return rows


def control_dt(rec: Recording) -> float:
    return float(rec.run_config().get("time", {}).get("control_dt", 0.01))


def health(rec: Recording) -> dict[str, Any]:
    """Channel counts, gaps, stalls, rejections, real-time factor, hop latencies (one pass)."""
    b = HealthBuilder(control_dt(rec))
    rec.scan(b.registrations())
    return b.build(rec)
