"""Key expressions of phasmid: ``phasmid/<robot>/<topic>``, and which type and process own each.

The table ``TOPICS`` is the one place that says what flows where (docs/topics.md is generated from it): the recorder uses it
to pick a channel's schema, lockstep stall events use it to name the missing publisher, and the
services use the key builders instead of spelling keys by hand.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

from . import messages as m

ROOT: Final = "phasmid"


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
    def publisher(self) -> str:
        """Who publishes it, from the dataflow (shared/dataflow.py)."""
        from .dataflow import publishers_of  # the dataflow is declared over these topics

        names = ", ".join(publishers_of(self.pattern)) or "unknown"
        return f"{names}, and phasmid view (derived)" if self.derived else names

    @property
    def rate_text(self) -> str:
        """How often a message comes on this topic."""
        return self.rate or "every tick (100 Hz)"

    def matches(self, suffix: str) -> bool:
        """True when the key suffix (after ``phasmid/<robot>/``) is an instance of this pattern."""
        a, b = self.pattern.split("/"), suffix.split("/")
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
    Topic("control/cmd/*", m.ControlCommand, False, rate="as sent (phasmid cmd: 10 Hz)", resent=True),
    Topic("braitenberg/neurons", m.BraitenbergNeurons, False, rate="every tick, not waited for", resent=True),
    Topic("experiment/events", m.ExperimentEvent, False, rate="per schedule step, and the verdict"),
    Topic("experiment/end", m.RunEnd, False, rate="once, when the schedule's last step fires (end_after)"),
    Topic("log/*", m.LogEvent, False, rate="as things happen"),
    # a participant's messages of one tick in one sample; receivers and the recorder unpack it
    Topic("bundle/*/*", m.Bundle, False, rate="every tick, one per participant with per-tick outputs (bus.bundle)"),
    # Foxglove's 3D panel and log panel (shared/visualization.py): in recordings and in `phasmid view`
    Topic("viz/transforms", m.FrameTransforms, False, True, "every tick (recordings: every recorder.viz_every ticks)"),
    Topic("viz/robot", m.SceneUpdate, False, True, "at start (view: every 2 s)"),
    Topic("viz/world", m.SceneUpdate, False, True, "with sim/world"),
    Topic("viz/log", m.Log, False, True, "with log/*"),
    Topic("viz/joints", m.JointAngles, False, True, "every tick (recordings: every recorder.viz_every ticks)"),
)


def topic_for(suffix: str) -> Topic | None:
    """The topic a key suffix belongs to, or None for a key no one declared."""
    for t in TOPICS:
        if t.matches(suffix):
            return t
    return None


def keys_of(key: str) -> Keys | None:
    """The key builders of the robot a full key belongs to (None for a key outside phasmid's or a
    robot wildcard)."""
    parts = key.split("/", 2)
    if len(parts) < 3 or parts[0] != ROOT or "*" in parts[1]:
        return None
    return Keys(parts[1])


class Keys:
    """Key builders for one robot."""

    def __init__(self, robot: str) -> None:
        self.robot = robot
        self.prefix = f"{ROOT}/{robot}"

    def key(self, suffix: str) -> str:
        """Full key of a topic suffix, e.g. ``sim/clock`` -> ``phasmid/lauron/sim/clock``."""
        return f"{self.prefix}/{suffix}"

    def suffix(self, key: str) -> str:
        """Inverse of ``key``; raises ValueError for a key of another robot."""
        head = self.prefix + "/"
        if not key.startswith(head):
            raise ValueError(f"{key} is not below {self.prefix}")
        return key[len(head):]

    # sim
    @property
    def sim_clock(self) -> str:
        return self.key("sim/clock")

    @property
    def sim_joints(self) -> str:
        return self.key("sim/joints")

    @property
    def sim_contacts(self) -> str:
        return self.key("sim/contacts")

    @property
    def sim_pose(self) -> str:
        return self.key("sim/pose")

    @property
    def sim_imu(self) -> str:
        return self.key("sim/imu")

    @property
    def sim_camera(self) -> str:
        return self.key("sim/camera")

    @property
    def sim_world(self) -> str:
        return self.key("sim/world")

    @property
    def sim_urdf(self) -> str:
        """Queryable: the robot's URDF."""
        return self.key("sim/urdf")

    # legs
    def leg_command(self, leg: int) -> str:
        return self.key(f"legs/{leg}/command")

    def leg_spikes(self, leg: int) -> str:
        return self.key(f"legs/{leg}/spikes")

    def leg_behaviour(self, leg: int) -> str:
        return self.key(f"legs/{leg}/behaviour")

    # patterns, control
    @property
    def pattern_motivation(self) -> str:
        return self.key("patterns/motivation")

    @property
    def pattern_state(self) -> str:
        return self.key("patterns/state")

    @property
    def control_drive(self) -> str:
        return self.key("control/drive")

    def control_cmd(self, source: str) -> str:
        return self.key(f"control/cmd/{source}")

    @property
    def braitenberg_neurons(self) -> str:
        return self.key("braitenberg/neurons")

    @property
    def experiment_events(self) -> str:
        return self.key("experiment/events")

    @property
    def experiment_end(self) -> str:
        return self.key("experiment/end")

    def bundle(self, node: str, process: str) -> str:
        """Where ``process`` (a node of the dataflow) sends its messages of a tick as one bundle."""
        return self.key(f"bundle/{node}/{process}")

    # process infrastructure
    def log(self, process: str) -> str:
        return self.key(f"log/{process}")

    def alive(self, process: str) -> str:
        return self.key(f"alive/{process}")

    @property
    def run_config(self) -> str:
        """Queryable: the run's configuration, served by the launcher that owns the run."""
        return self.key("run/config")

    @property
    def run_owner(self) -> str:
        """Liveliness token of the launcher that owns the run (joined launchers stop when it goes)."""
        return self.key("run/owner")

    @property
    def alive_all(self) -> str:
        return self.key("alive/*")

    def status(self, process: str) -> str:
        """Queryable: a process's status (JSON)."""
        return self.key(f"status/{process}")

    def viz(self, name: str) -> str:
        """A derived Foxglove channel (``transforms``, ``robot``, ``world``, ``log``): recordings and the view only."""
        return self.key(f"viz/{name}")

    @property
    def all(self) -> str:
        return self.key("**")
