"""phasmid's public API: what a node of your own imports (docs/dataflow.md, docs/tutorials/).

A node is a module of your own folder that a dataflow file names::

    import msgspec
    from phasmid.api import Stamped

    class BodyLoad(Stamped, kw_only=True):      # a message: its schema, wire format and recording
        mean: float
        loaded: int

    TOPICS = {"body/load": BodyLoad}             # the types of the topics this node brings

    class Params(msgspec.Struct):                # --set body-load.scale=2 reaches ctx.params.scale
        scale: float = 1.0

    def build(ctx):                              # an object with step(tick, stamp, inputs)
        ...

What a step gets and gives: ``inputs`` keyed by the topic as the dataflow names it
(``inputs["sim/contacts"]``; a leg's topic by its instance, ``inputs["legs/3/behaviour"]``),
each the message of tick ``tick - lag`` (None before the run's first ticks); it returns
``(topic, message)`` pairs, the robot's namespace added by the host. The messages of phasmid's
own topics are importable from here, as are ``TickNode`` (the optional base class: ``start``,
``receive``, ``wants``, ``finish``), ``NodeContext`` (``ctx``) and ``topic`` (a topic that comes on
some ticks only) and ``make_context`` (a context for a unit test of a step). This module
is the contract: it stays stable; phasmid's internals may change.
"""

from phasmid.shared.runtime.node import SEND_NOW, NodeBuildError, NodeContext, TickNode, make_context
from phasmid.shared.schema.messages import (
    BehaviourTrace,
    BodyPose,
    BraitenbergNeurons,
    CameraImage,
    ControlCommand,
    Drive,
    FootContacts,
    ImuReading,
    JointState,
    LegBehaviour,
    LegCommand,
    LegMotivation,
    LegSpikes,
    Message,
    PatternMotivation,
    PatternState,
    SimClock,
    Stamped,
)
from phasmid.shared.schema.topics import topic

Node = TickNode  # the node base class, by its plain name

__all__ = [
    "SEND_NOW",
    "BehaviourTrace",
    "BodyPose",
    "BraitenbergNeurons",
    "CameraImage",
    "ControlCommand",
    "Drive",
    "FootContacts",
    "ImuReading",
    "JointState",
    "LegBehaviour",
    "LegCommand",
    "LegMotivation",
    "LegSpikes",
    "Message",
    "Node",
    "NodeBuildError",
    "NodeContext",
    "PatternMotivation",
    "PatternState",
    "SimClock",
    "Stamped",
    "TickNode",
    "make_context",
    "topic",
]
