"""What a node is: a layer of the dataflow that computes one step per tick, whatever process hosts it.

A node is *wired* by its entry in a dataflow file (services/dataflow.toml: its module, inputs with
lags, outputs), *described* by its module, *built* by the module's ``build(ctx)`` and *run* by
the process that hosts it (``shared/runtime/host.py``): alone, as the paper's architecture has
it, or beside other nodes in one process. The node's code is the same either way: it sees its
inputs of a tick, returns its outputs, and talks to the rest of the world through its
``NodeContext`` only. What its module may hold (phasmid's own layers and a user's alike):

* ``build(ctx)``: the node for this run, an object with ``step`` (a ``TickNode`` or any object
  with that method); heavy imports belong here, not at the top (the launcher imports every
  module of the dataflow to check it);
* ``TOPICS``: the topics the node brings, topic pattern -> message type (or ``topics.topic``);
* ``Params``: a msgspec Struct of its parameters, in the configuration's section of the node's
  name (``SECTION`` names another) and in ``ctx.params``;
* ``PER_LEG = True``: it runs all six legs or a subset (``ctx.legs``); ``CLOCK = True``: it owns
  simulated time (the sim);
* ``add_options(parser)``, ``options_settings(args)``: command-line options of its process and the
  configuration overrides they stand for;
* ``own_loop(svc, args)`` instead of ``build``: a loop of its own, alone in its process (the recorder).

    class Patterns(TickNode):
        def step(self, tick, stamp, inputs):
            legs = [inputs[f"legs/{i}/behaviour"] for i in range(6)]
            ...
            return [("patterns/motivation", motivation), ("patterns/state", state)]

A step may also be a generator; yielding ``SEND_NOW`` sends what it produced so far before it
goes on (the sim sends a tick's state before it renders the camera).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any, Final

from phasmid.shared.runtime.timing import Sections
from phasmid.shared.schema.keys import Keys
from phasmid.shared.settings.config import Config

Outputs = Iterable[Any]  # (topic, message) pairs, and SEND_NOW markers
SEND_NOW: Final = object()  # yielded by a step: send its outputs so far now


@dataclass
class NodeContext:
    """What a node gets from the process that hosts it."""

    name: str  # the instance: "legs-local", or "legs-local-3" for leg 3 alone
    node: str  # its entry in the dataflow: "legs-local"
    config: Config
    legs: tuple[int, ...]  # the legs it runs (leg nodes; all six otherwise)
    log_fn: Callable[..., None]
    reject_fn: Callable[[str, Any], None]
    sections: Sections
    queryable_fn: Callable[[str, Callable[[Any], None]], None]
    wait_alive_fn: Callable[[list[str], float], list[str]]
    stop_requested: Callable[[], bool]
    status: dict[str, Any] = field(default_factory=dict)
    # realtime clock facts the host measures for a node that paces the run (the sim)
    late_inputs: int = 0
    behind: float = 0.0
    stalls: int = 0  # the process's stall events so far (its host counts them)
    params: Any = None  # the node's own parameters: its module's Params, from the run's configuration

    @property
    def seed(self) -> int:
        """The run's seed: every random source of a node takes it (docs/dataflow.md)."""
        return self.config.run.seed

    @property
    def dt(self) -> float:
        """The length of one tick in simulated seconds (the run's control tick)."""
        return self.config.tick_dt

    @property
    def keys(self) -> Keys:
        """The key builders of the run's robot."""
        return Keys(self.config.bus.robot)

    def log(self, level: str, event: str, message: str, **fields: Any) -> None:
        """A log event of this node (stderr and ``log/<process>``, recorded)."""
        self.log_fn(level, event, message, node=self.name, **fields)

    def reject(self, key: str, rejection: Any) -> None:
        """A rejected input (a ``codec.Rejection``): logged, rate-limited, nothing else lost."""
        self.reject_fn(key, rejection)

    def queryable(self, key: str, handler: Callable[[Any], None]) -> None:
        """Answer queries on ``key`` (zenoh's thread calls ``handler``; errors become error replies)."""
        self.queryable_fn(key, handler)

    def wait_alive(self, names: list[str], timeout: float) -> list[str]:
        """Block until these processes are alive (or ``timeout`` s); the names still missing."""
        return self.wait_alive_fn(names, timeout)

    @property
    def stopping(self) -> bool:
        """True once the process was asked to stop."""
        return self.stop_requested()


class TickNode:
    """A node that computes one step per tick. Override ``step``; the rest is optional."""

    def start(self) -> Outputs:
        """Once, after the process announced itself and before the first tick: outputs to send
        first (the sim's world)."""
        return ()

    def resume(self, tick: int) -> None:
        """For a node that paces the run (the sim), restarted while the run goes on: its first
        tick is ``tick``, not 0 (the others have reached ``tick - 1``)."""

    def step(self, tick: int, stamp: float, inputs: dict[str, Any]) -> Outputs:
        """The outputs of ``tick`` as (topic, message) pairs, from its inputs (``inputs[topic]``: the
        message of tick - lag, None where that tick is negative or before the process joined the run)."""
        raise NotImplementedError

    def receive(self, topic: str, msg: Any) -> None:
        """A message on an input taken as it comes (lag None), handed over on the host's thread
        before the next step, with its topic (``control/cmd/cli``)."""

    def wants(self, topic: str, tick: int, inputs: dict[str, Any]) -> bool:
        """Whether this tick waits for a conditional input (``Consumes.conditional``), asked once
        the other inputs of the tick are there."""
        return True

    def done(self, tick: int) -> bool:
        """True once the node has no tick ``tick`` to compute: the run is over for it (the sim
        after its last tick)."""
        return False

    def finish(self) -> None:
        """Once, when the process stops (a summary log event)."""


class StepOnly(TickNode):
    """A node that ``build`` made as any object with a ``step`` method: the methods it has, the
    ``TickNode`` defaults for the others."""

    def __init__(self, node: Any) -> None:
        self.node = node
        self.step = node.step  # type: ignore[method-assign]
        for name in ("start", "resume", "receive", "wants", "done", "finish"):
            if callable(getattr(node, name, None)):
                setattr(self, name, getattr(node, name))


def as_tick_node(node: Any) -> TickNode:
    """What ``build`` returned, as a TickNode; NodeBuildError when it has no ``step``."""
    if isinstance(node, TickNode):
        return node
    if not callable(getattr(node, "step", None)):
        raise NodeBuildError(f"build(ctx) returned {type(node).__name__}, which has no step(tick, stamp, inputs)")
    return StepOnly(node)


class NodeBuildError(ValueError):
    """A node cannot be built from this run's configuration (the message says why)."""


def make_context(params: Any = None, *, name: str = "node", config: Config | None = None,
                 legs: Iterable[int] = range(6)) -> NodeContext:
    """A context for a node outside any process (a unit test of its step): the run's defaults (or
    ``config``), these parameters; its log events are kept in ``ctx.status["log"]``."""
    kept: list[tuple[Any, ...]] = []
    ctx = NodeContext(name=name, node=name, config=config or Config(), legs=tuple(legs),
                      log_fn=lambda *a, **k: kept.append((*a, k)), reject_fn=lambda key, r: kept.append(("reject", key, r)),
                      sections=Sections(), queryable_fn=lambda _key, _handler: None,
                      wait_alive_fn=lambda _names, _timeout: [], stop_requested=lambda: False, params=params)
    ctx.status["log"] = kept
    return ctx
