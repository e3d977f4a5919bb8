"""What a node is: a layer of the dataflow that computes one step per tick, whatever process hosts it.

A node is *described* by its entry in ``shared/schema/dataflow.py`` (inputs with lags, outputs),
*built* by its service's ``node.py`` (``build(ctx)`` returns a ``TickNode``) and *run* by the
process that hosts it (``shared/runtime/host.py``): alone, as the paper's architecture has it,
or beside other nodes in one process. The node's code is the same either way: it sees its
inputs of a tick, returns its outputs, and talks to the rest of the world through its
``NodeContext`` only.

    class Patterns(TickNode):
        def step(self, tick, stamp, inputs):
            ...
            return [(keys.pattern_motivation, motivation), (keys.pattern_state, state)]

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

Outputs = Iterable[Any]  # (key, message) pairs, and SEND_NOW markers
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
        """The outputs of ``tick`` from its inputs (``inputs[key]``: the message of tick - lag, None
        where that tick is negative or before the process joined the run)."""
        raise NotImplementedError

    def receive(self, key: str, msg: Any) -> None:
        """A message on an input taken as it comes (lag None), handed over on the host's thread
        before the next step."""

    def wants(self, key: str, tick: int, inputs: dict[str, Any]) -> bool:
        """Whether this tick waits for a conditional input (``Consumes.conditional``), asked once
        the other inputs of the tick are there."""
        return True

    def done(self, tick: int) -> bool:
        """True once the node has no tick ``tick`` to compute: the run is over for it (the sim
        after its last tick)."""
        return False

    def finish(self) -> None:
        """Once, when the process stops (a summary log event)."""


class NodeBuildError(ValueError):
    """A node cannot be built from this run's configuration (the message says why)."""
