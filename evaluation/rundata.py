"""Everything the report shows, read from a recording in one pass per topic group.

Arrays, not message lists: a 30-minute run is 180,000 ticks, so the loader keeps numbers only
(and thins the high-rate per-leg spike topics to at most ``MAX_SPIKE_SAMPLES`` ticks).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import msgspec
import numpy as np

from phasmid.shared.schema import messages as m
from phasmid.shared.world import robot as R

from .columns import Columns
from .metrics import Series, SeriesBuilder
from .reader import Recording

MAX_SPIKE_SAMPLES = 6000  # ticks of population rates kept per leg (a minute at 10 ms, thinned beyond)
TRACE_FIELDS = ("motivation", "activity", "reflection")
POSTURE_NAMES = ("body_height", "levelling", "load")  # services/legs/local/body_posture.py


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
    # the posture behaviours (body_height, levelling, load) as the chosen leg's node rated them:
    # (n, 6) activity of each, then reflection of each; and every leg's posture height (n, 6, lift units)
    posture_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    posture: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))
    heights_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    heights: np.ndarray = field(default_factory=lambda: np.zeros((0, R.LEG_COUNT)))


class RunDataBuilder:
    """Collects a ``RunData`` (besides its ``Series``) during one ``Recording.scan``."""

    def __init__(self, leg: int, spike_every: int) -> None:
        self.leg = leg
        self.spike_every = max(1, spike_every)
        self.legs = {i: Columns(8) for i in range(R.LEG_COUNT)}
        self.posture = Columns(7)
        self.heights: dict[int, list[float]] = {}  # tick -> six legs' heights (a leg that never said: 0)
        self.height_t: dict[int, float] = {}
        self.pat_t = Columns(1)
        self.pat: dict[str, Columns] = {}
        self.joints = Columns(5)
        self.commands = Columns(5)
        self.spikes_seen = 0
        self.spikes_t = Columns(1)
        self.spikes: dict[str, Columns] = {}
        self.brait = Columns(20)  # stamp, 8 spike counts, 8 rates, red left, red right, non-red
        self.drive: list[tuple[float, str, str]] = []
        self.events: list[dict[str, Any]] = []
        self.spike_decoder = msgspec.json.Decoder(m.LegSpikes)

    def registrations(self) -> list[tuple[str, Any, bool]]:
        return [("legs/*/behaviour", self._behaviour, False), ("patterns/state", self._pattern, False),
                ("sim/joints", self._joints, False), (f"legs/{self.leg}/command", self._command, False),
                (f"legs/{self.leg}/spikes", self._spikes, True), ("braitenberg/neurons", self._brait, False),
                ("control/drive", self._drive, False), ("experiment/events", self._event, False)]

    def _behaviour(self, _s: str, b: Any, _r: Any) -> None:
        self.legs[b.leg].add(b.stamp, b.swing.motivation, b.swing.activity, b.swing.reflection,
                             b.stance.motivation, b.stance.activity, b.stance.reflection, b.u)
        if b.leg == self.leg and b.posture:
            p = [b.posture.get(n) for n in POSTURE_NAMES]
            self.posture.add(b.stamp, *(x.activity if x else 0.0 for x in p), *(x.reflection if x else 0.0 for x in p))
        self.heights.setdefault(b.tick, [0.0] * R.LEG_COUNT)[b.leg] = b.height
        self.height_t[b.tick] = b.stamp

    def _pattern(self, _s: str, st: Any, _r: Any) -> None:
        self.pat_t.add(st.stamp)
        for name, tr in st.patterns.items():
            self.pat.setdefault(name, Columns(3)).add(tr.motivation, tr.activity, tr.reflection)

    def _joints(self, _s: str, j: Any, _r: Any) -> None:
        self.joints.add(j.stamp, *j.position[self.leg])

    def _command(self, _s: str, c: Any, _r: Any) -> None:
        self.commands.add(c.stamp, *c.q)

    def _spikes(self, _s: str, _msg: Any, record: Any) -> None:
        self.spikes_seen += 1
        if (self.spikes_seen - 1) % self.spike_every:
            return  # thinned: only every n-th is decoded
        sp = self.spike_decoder.decode(record.data)
        self.spikes_t.add(sp.stamp)
        for p in sp.populations:
            self.spikes.setdefault(p.name, Columns(1)).add(p.rate)

    def _brait(self, _s: str, n: Any, _r: Any) -> None:
        self.brait.add(n.stamp, *n.spikes, *n.rate, n.red_left, n.red_right, n.non_red)

    def _drive(self, _s: str, d: Any, _r: Any) -> None:
        if not self.drive or self.drive[-1][1:] != (d.direction, d.source):
            self.drive.append((d.stamp, d.direction, d.source))

    def _event(self, _s: str, e: Any, _r: Any) -> None:
        self.events.append({"t": e.stamp, "event": e.event, **e.detail})

    def build(self, series: Series) -> RunData:
        data = RunData(series=series, leg=self.leg)
        for i, r in self.legs.items():
            if len(r):
                a = r.numpy()
                a = a[np.argsort(a[:, 0], kind="stable")]
                data.legs[i] = LegTraces(a[:, 0], a[:, 1:4], a[:, 4:7], a[:, 7])
        if len(self.posture):
            pa = self.posture.numpy()
            pa = pa[np.argsort(pa[:, 0], kind="stable")]
            data.posture_t, data.posture = pa[:, 0], pa[:, 1:7]
        if self.heights:
            ticks = sorted(self.heights)
            data.heights_t = np.array([self.height_t[k] for k in ticks])
            data.heights = np.array([self.heights[k] for k in ticks])
        data.patterns_t = self.pat_t.numpy()[:, 0]
        data.patterns = {k: v.numpy() for k, v in self.pat.items()}
        j = self.joints.numpy()
        data.joints_t, data.joints = j[:, 0], j[:, 1:5]
        c = self.commands.numpy()
        data.commands_t, data.commands = c[:, 0], c[:, 1:5]
        data.spikes_t, data.spikes = self.spikes_t.numpy()[:, 0], {k: v.numpy()[:, 0] for k, v in self.spikes.items()}
        if len(self.brait):
            b = self.brait.numpy()
            data.brait_t, data.brait_spikes = b[:, 0], b[:, 1:9].astype(int)
            data.brait_rates, data.brait_red = b[:, 9:17], b[:, 17:20]
        data.drive_changes = self.drive
        data.events = self.events
        for e in self.events:
            if e["event"] == "start":
                data.criteria = e.get("criteria", {}) or {}
                data.experiment = e.get("experiment", "")
        return data


def spike_thinning(rec: Recording, leg: int) -> int:
    """Decode every n-th spike message of a leg: at most MAX_SPIKE_SAMPLES of them."""
    channel = f"legs/{leg}/spikes"
    n = rec.channels[channel].count if rec.has(channel) else 0
    return max(1, n // MAX_SPIKE_SAMPLES)


def load(rec: Recording, leg: int = 0) -> RunData:
    """The report's data for ``leg`` (joint and spike plots) and everything else, in one pass."""
    sb, rb = SeriesBuilder(), RunDataBuilder(leg, spike_thinning(rec, leg))
    rec.scan(sb.registrations() + rb.registrations())
    return rb.build(sb.build())
