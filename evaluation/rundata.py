"""Everything the report shows, read from a recording in one pass per topic group.

Arrays, not message lists: a 30-minute run is 180,000 ticks, so the loader keeps numbers only
(and thins the high-rate per-leg spike topics to at most ``MAX_SPIKE_SAMPLES`` ticks).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from phasmid.shared import robot as R

from .metrics import Series, load_series
from .reader import Recording

MAX_SPIKE_SAMPLES = 6000  # ticks of population rates kept per leg (a minute at 10 ms, thinned beyond)
TRACE_FIELDS = ("motivation", "activity", "reflection")


@dataclass
class LegTraces:
    t: np.ndarray
    swing: np.ndarray  # (n, 3) motivation, activity, reflection
    stance: np.ndarray
    u: np.ndarray


@dataclass
class RunData:
    """A recording's content for the evaluation."""

    series: Series
    legs: dict[int, LegTraces] = field(default_factory=dict)
    patterns_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    patterns: dict[str, np.ndarray] = field(default_factory=dict)  # name -> (n, 3)
    joints_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    joints: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))  # measured, chosen leg
    commands_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    commands: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    spikes_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    spikes: dict[str, np.ndarray] = field(default_factory=dict)  # population name -> rates (chosen leg)
    brait_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    brait_spikes: np.ndarray = field(default_factory=lambda: np.zeros((0, 8)))
    brait_rates: np.ndarray = field(default_factory=lambda: np.zeros((0, 8)))
    brait_red: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # left, right, non-red
    drive_changes: list[tuple[float, str, str]] = field(default_factory=list)  # (t, direction, source)
    events: list[dict[str, Any]] = field(default_factory=list)
    criteria: dict[str, dict[str, float]] = field(default_factory=dict)
    experiment: str = ""
    leg: int = 0


def load(rec: Recording, leg: int = 0) -> RunData:
    """Read the report's data for ``leg`` (joint and spike plots) and everything else."""
    data = RunData(series=load_series(rec), leg=leg)
    rows: dict[int, list] = {i: [] for i in range(R.LEG_COUNT)}
    for _s, b, _ in rec.messages(*[f"legs/{i}/behaviour" for i in range(R.LEG_COUNT)]):
        rows[b.leg].append((b.stamp, b.swing.motivation, b.swing.activity, b.swing.reflection,
                            b.stance.motivation, b.stance.activity, b.stance.reflection, b.u))
    for i, r in rows.items():
        if r:
            a = np.array(r)
            data.legs[i] = LegTraces(a[:, 0], a[:, 1:4], a[:, 4:7], a[:, 7])
    pt, pv = [], {}
    for _s, st, _ in rec.messages("patterns/state"):
        pt.append(st.stamp)
        for name, tr in st.patterns.items():
            pv.setdefault(name, []).append((tr.motivation, tr.activity, tr.reflection))
    data.patterns_t = np.array(pt)
    data.patterns = {k: np.array(v) for k, v in pv.items()}
    jt, jv = [], []
    for _s, j, _ in rec.messages("sim/joints"):
        jt.append(j.stamp)
        jv.append(j.position[leg])
    data.joints_t, data.joints = np.array(jt), np.array(jv).reshape(-1, 4)
    ct, cv = [], []
    for _s, c, _ in rec.messages(f"legs/{leg}/command"):
        ct.append(c.stamp)
        cv.append(c.q)
    data.commands_t, data.commands = np.array(ct), np.array(cv).reshape(-1, 4)
    channel = f"legs/{leg}/spikes"
    n_spk = rec.channels[channel].count if rec.has(channel) else 0
    every = max(1, n_spk // MAX_SPIKE_SAMPLES)
    st_, sv = [], {}
    for k, (_s, sp, _) in enumerate(rec.messages(channel)):
        if k % every:
            continue
        st_.append(sp.stamp)
        for p in sp.populations:
            sv.setdefault(p.name, []).append(p.rate)
    data.spikes_t, data.spikes = np.array(st_), {k: np.array(v) for k, v in sv.items()}
    bt, bs, br, bred = [], [], [], []
    for _s, n, _ in rec.messages("braitenberg/neurons"):
        bt.append(n.stamp)
        bs.append(n.spikes)
        br.append(n.rate)
        bred.append((n.red_left, n.red_right, n.non_red))
    if bt:
        data.brait_t, data.brait_spikes = np.array(bt), np.array(bs)
        data.brait_rates, data.brait_red = np.array(br), np.array(bred)
    last = None
    for _s, d, _ in rec.messages("control/drive"):
        key = (d.direction, d.source)
        if key != last:
            data.drive_changes.append((d.stamp, d.direction, d.source))
            last = key
    for _s, e, _ in rec.messages("experiment/events"):
        data.events.append({"t": e.stamp, "event": e.event, **e.detail})
        if e.event == "start":
            data.criteria = e.detail.get("criteria", {}) or {}
            data.experiment = e.detail.get("experiment", "")
    return data
