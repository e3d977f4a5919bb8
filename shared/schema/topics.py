"""The topics of phasmid: every key pattern below ``phasmid/<robot>/`` with its message type and rate.

``TOPICS`` is the table of the topics phasmid's layers exchange (its interface, as a ROS 2
interface package is: any node may publish or read them); a node brings topics of its own in its
module's ``TOPICS`` (shared/runtime/node.py), and a run's dataflow (shared/schema/dataflow.py)
adds them to this table: the one table of what flows in that run (docs/topics.md is generated
from phasmid's). The recorder picks a channel's schema from it, bundles carry its per-tick
topics, and the dataflow says who publishes and consumes each.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Final

from phasmid.shared.schema import messages as m


@dataclass(frozen=True)
class Topic:
    """A topic pattern below ``phasmid/<robot>/`` (``*`` = exactly one chunk)."""

    pattern: str
    type: type[m.Message]
    per_tick: bool  # exactly one message per control tick (lockstep)
    derived: bool = False  # computed from other topics by the recorder and the view, never on the bus
    rate: str = ""  # how often it comes, for people (``phasmid topics``); "" for per-tick topics: every tick
    # a lockstep output on some ticks only: at most one message per (key, tick), which its
    # publisher re-sends while it waits (receivers keep the first copy)
    resent: bool = False

    @property
    def one_per_tick(self) -> bool:
        """At most one message per (key, tick): a second one is a re-send, dropped by receivers."""
        return self.per_tick or self.resent

    @property
    def rate_text(self) -> str:
        """How often a message comes on this topic."""
        return self.rate or "every tick (100 Hz)"

    def matches(self, suffix: str) -> bool:
        """True when the key suffix (after ``phasmid/<robot>/``) is an instance of this pattern
        (``*``: one chunk; a final ``**``: one chunk or more)."""
        a, b = self.pattern.split("/"), suffix.split("/")
        if a[-1] == "**":
            a, b = a[:-1], b[:len(a) - 1] if len(b) >= len(a) else []
        return len(a) == len(b) and all(x == "*" or x == y for x, y in zip(a, b, strict=True))


TOPICS: Final = (
    Topic("sim/clock", m.SimClock, True),
    Topic("sim/joints", m.JointState, True),
    Topic("sim/contacts", m.FootContacts, True),
    Topic("sim/pose", m.BodyPose, True),
    Topic("sim/imu", m.ImuReading, True),
    Topic("sim/antennae", m.AntennaRanges, True),
    Topic("ground/profile", m.GroundProfile, True),
    Topic("sim/camera", m.CameraImage, False, rate="every sim.camera.every ticks (10 Hz)", resent=True),
    Topic("sim/world", m.WorldState, False, rate="at tick 0 and when it changes"),
    Topic("legs/*/command", m.LegCommand, True),
    Topic("legs/*/spikes", m.LegSpikes, True),
    Topic("legs/*/behaviour", m.LegBehaviour, True),
    Topic("patterns/motivation", m.PatternMotivation, True),
    Topic("patterns/state", m.PatternState, True),
    Topic("control/drive", m.Drive, True),
    # the two machine sources send one command every tick, so they travel in their process's bundle
    Topic("control/cmd/experiment", m.ControlCommand, True),
    Topic("control/cmd/braitenberg", m.ControlCommand, True),
    Topic("control/cmd/*", m.ControlCommand, False, rate="as sent (phasmid cmd: 10 Hz)", resent=True),
    Topic("braitenberg/neurons", m.BraitenbergNeurons, True),
    Topic("experiment/events", m.ExperimentEvent, False, rate="per schedule step, and the verdict"),
    Topic("experiment/end", m.RunEnd, False, rate="once, when the schedule's last step fires (end_after)"),
    Topic("log/*", m.LogEvent, False, rate="as things happen"),
    # a process's per-tick messages, sent together in one sample; receivers and the recorder unpack it
    Topic("bundle/**", m.Bundle, False, rate="every tick, one or two per process with per-tick outputs (bus.bundle)"),
    # Foxglove's 3D panel and log panel (shared/recording/visualization.py): in recordings and in `phasmid view`
    Topic("viz/transforms", m.FrameTransforms, False, True, "every tick (recordings: every recorder.viz_every ticks)"),
    Topic("viz/robot", m.SceneUpdate, False, True, "at start (view: every 2 s)"),
    Topic("viz/world", m.SceneUpdate, False, True, "with sim/world"),
    Topic("viz/log", m.Log, False, True, "with log/*"),
    Topic("viz/joints", m.JointAngles, False, True, "every tick (recordings: every recorder.viz_every ticks)"),
    # what the recorder keeps of keys no topic declares (or too many keys of one topic): one channel
    Topic("recording/unlisted", m.UnlistedSample, False, True, "as such keys come"),
)


# Every message type of phasmid's own topics: each has a channel in a recording.
ALL_MESSAGES: Final = tuple(dict.fromkeys(t.type for t in TOPICS))

CLOCK_TOPIC: Final = "sim/clock"  # the run's clock: a node with no waited-for input steps once per tick of it


def topic(type: type[m.Message], *, per_tick: bool = True, rate: str = "", resent: bool = False) -> Topic:
    """A topic a node brings, for its module's ``TOPICS`` (``{"body/load": topic(BodyLoad)}``; a bare
    message type means the same): one message per tick by default; ``per_tick=False`` for one that
    comes on some ticks only, with ``rate`` saying how often, for people."""
    return Topic("", type, per_tick, rate=rate, resent=resent)


# The table of the dataflow in use (shared/schema/dataflow.py ``use``); phasmid's own until then.
_lookup: Callable[[str], Topic | None] | None = None
_table: tuple[Topic, ...] = TOPICS


def use_table(lookup: Callable[[str], Topic | None], table: tuple[Topic, ...]) -> None:
    """The topic table of this process's dataflow: its lookup and its topics."""
    global _lookup, _table
    _lookup, _table = lookup, table


def all_topics() -> tuple[Topic, ...]:
    """The topics of this process's dataflow: phasmid's and those its nodes brought."""
    if _lookup is None:
        _activate()
    return _table


def topic_for(suffix: str) -> Topic | None:
    """The topic a key suffix belongs to, or None for a key no one declared."""
    if _lookup is None:
        _activate()
    return _lookup(suffix)  # type: ignore[misc]


def _activate() -> None:
    from phasmid.shared.schema import dataflow  # the dataflow imports this module

    dataflow.active()
