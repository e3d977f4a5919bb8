"""The topics of phasmid: every key pattern below ``phasmid/<robot>/`` with its message type and rate.

``TOPICS`` is the one table of what flows (docs/topics.md is generated from it): the recorder
picks a channel's schema from it, bundles carry its per-tick topics, and the dataflow
(shared/schema/dataflow.py) says who publishes and consumes each.
"""

from __future__ import annotations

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


# Every message type that travels, derived from the table: each has a channel in a recording.
ALL_MESSAGES: Final = tuple(dict.fromkeys(t.type for t in TOPICS))


# Topics a node brings with it (``dataflow.Node.topics``): a new layer's own messages, declared
# beside the node rather than in the table above.
_introduced: list[Topic] = []


def introduce(topic: Topic) -> None:
    """Declare a topic a node brings with it (once; a pattern already declared is an error)."""
    if any(t.pattern == topic.pattern for t in all_topics()):
        if topic in all_topics():
            return
        raise ValueError(f"topic {topic.pattern} is declared twice")
    _introduced.append(topic)


def all_topics() -> tuple[Topic, ...]:
    """The table's topics and those the nodes brought."""
    return (*TOPICS, *_introduced)


def topic_for(suffix: str) -> Topic | None:
    """The topic a key suffix belongs to, or None for a key no one declared."""
    for t in all_topics():
        if t.matches(suffix):
            return t
    return None
