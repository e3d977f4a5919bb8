"""Who publishes and who consumes each topic, with its lag: the dataflow of a run, as data.

``NODES`` is the one declaration. The services build their lockstep inputs from it
(``inputs``), the launcher takes each service's module and stop order from it
(cli/services.py), the deployment's roles name its nodes, and docs/topics.md and ``phasmid
topics`` show its publishers and consumers. Topic patterns are those of ``shared/schema/topics.py``.

A consumed topic has a *lag*: at tick k the node needs that topic's message of tick k - lag
(docs/architecture.md, Time). ``lag=None`` marks a topic taken as it comes, never waited for.
Per-leg topics (``legs/*/…``) are consumed for ``all`` legs, for the legs the process runs
(``own``, with ``--legs``) or for the ``others``; ``control/cmd/*`` is expanded to the command
sources the configuration paces in lockstep (``control.lockstep_sources``), and an input marked
``unless_paced`` is used only when there is none.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Final, Literal

from phasmid.shared.schema.keys import Keys
from phasmid.shared.schema.topics import Topic, all_topics, introduce, topic_for
from phasmid.shared.world import robot as R

Legs = Literal["all", "own", "others"]


@dataclass(frozen=True)
class Consumes:
    """A topic a node reads."""

    topic: str
    lag: int | None  # None: taken as it comes (not a lockstep input)
    legs: Legs = "all"
    unless_paced: bool = False  # only without lockstep command sources (control's clock)
    conditional: bool = False  # waited for only on the ticks the node wants it (TickNode.wants)


@dataclass(frozen=True)
class Node:
    """A layer of a run: what it is (module), what it reads and writes, when it stops.

    Its module is the service package: ``<module>.node`` builds it (``build(ctx)``), and
    ``python -m <module>`` is a process that hosts it alone (shared/runtime/host.py)."""

    name: str
    module: str
    consumes: tuple[Consumes, ...]
    publishes: tuple[str, ...]  # topic patterns ("control/cmd/<name>" publishes that one source)
    stop_order: int  # launcher: lower stops first (the sim first, so every consumer sees its last tick)
    description: str
    per_leg: bool = False  # runs all six legs or a subset: instances legs-local, legs-local-3, legs-local-0-3-4
    own_loop: bool = False  # runs a loop of its own, not a step per tick: hosted alone in its process
    clock: bool = False  # owns simulated time: starts the run at tick 0, paced by the wall clock in realtime
    walking: bool = False  # part of every walking robot (phasmid up and phasmid run start it)
    topics: tuple[Topic, ...] = ()  # topics it brings with it (a new layer's own messages), beside the table's


NODES: Final = (
    Node("sim", "phasmid.services.sim",
         (Consumes("legs/*/command", 1), Consumes("experiment/end", None)),
         ("sim/clock", "sim/joints", "sim/contacts", "sim/pose", "sim/imu", "sim/camera", "sim/world"),
         10, "SAPIEN physics and camera", clock=True, walking=True),
    Node("legs-local", "phasmid.services.legs.local",
         (Consumes("sim/joints", 0), Consumes("sim/contacts", 0), Consumes("sim/imu", 0),
          Consumes("patterns/motivation", 1), Consumes("legs/*/behaviour", 1, legs="others")),
         ("legs/*/behaviour",), 20, "leg-local swing and stance behaviours, the posture behaviours, the Cruse rules",
         per_leg=True,
         walking=True),
    Node("legs-motor", "phasmid.services.legs.motor",
         (Consumes("legs/*/behaviour", 1, legs="own"),),
         ("legs/*/command", "legs/*/spikes"), 20, "the spiking swing and stance motor primitives", per_leg=True,
         walking=True),
    Node("patterns", "phasmid.services.patterns",
         (Consumes("legs/*/behaviour", 0), Consumes("control/drive", 1), Consumes("sim/imu", 0)),
         ("patterns/motivation", "patterns/state"), 20, "multi-leg coordination patterns", walking=True),
    Node("control", "phasmid.services.control",
         (Consumes("control/cmd/*", 1), Consumes("sim/clock", 0, unless_paced=True),
          Consumes("control/cmd/*", None)),
         ("control/drive",), 20, "the high-level control interface", walking=True),
    Node("braitenberg", "phasmid.services.braitenberg",
         (Consumes("sim/clock", 0), Consumes("sim/camera", 0, conditional=True)),
         ("braitenberg/neurons", "control/cmd/braitenberg"), 20, "the spiking Braitenberg vehicle"),
    Node("experiment", "phasmid.services.experiment",
         (Consumes("sim/pose", 0),),
         ("control/cmd/experiment", "experiment/events", "experiment/end"), 15, "an experiment's schedule and verdict"),
    Node("sweep", "phasmid.services.sweep",
         (Consumes("sim/joints", 1),),
         ("legs/*/command",), 20, "a test commander: stands, or sweeps each leg in turn"),
    Node("recorder", "phasmid.services.recorder",
         (Consumes("**", None),),
         ("viz/transforms", "viz/robot", "viz/world", "viz/joints", "viz/log", "recording/unlisted"), 90,
         "every topic into MCAP",
         own_loop=True),
    Node("view", "phasmid.services.view",
         (Consumes("**", None),),
         (), 80, "the live Foxglove view", own_loop=True),
)

# Publishers that are not nodes of a run
OTHER_PUBLISHERS: Final = {"control/cmd/*": "any command source (phasmid cmd, zenoh put)", "log/*": "every process",
                           "bundle/**": "every process with per-tick outputs (its nodes' per-tick topics)"}


for _n in NODES:
    for _t in _n.topics:
        introduce(_t)


def node(name: str) -> Node:
    """The node of that name; KeyError naming the known ones."""
    for n in NODES:
        if n.name == name:
            return n
    raise KeyError(f"no node {name!r}; known: {', '.join(n.name for n in NODES)}")


def _keys_of(c: Consumes, keys: Keys, legs: Iterable[int], sources: Iterable[str]) -> list[str]:
    if c.topic.startswith("legs/*/"):
        own = set(legs)
        chosen = {"all": range(R.LEG_COUNT), "own": sorted(own),
                  "others": [i for i in range(R.LEG_COUNT) if i not in own]}[c.legs]
        return [keys.key(c.topic.replace("*", str(i))) for i in chosen]
    if c.topic == "control/cmd/*":
        return [keys.control_cmd(s) for s in sorted(sources)]
    return [keys.key(c.topic)]


def inputs(name: str, keys: Keys, *, legs: Iterable[int] = range(R.LEG_COUNT), sources: Iterable[str] = ()
           ) -> list[tuple[str, type, int, str, bool]]:
    """A node's lockstep inputs as (key, message type, lag, publisher, conditional): its consumed
    topics with a lag, expanded for the legs it runs and the command sources paced in lockstep."""
    sources = list(sources)
    out = []
    for c in node(name).consumes:
        if c.lag is None or (c.unless_paced and sources):
            continue
        t = topic_for(c.topic)
        assert t is not None, c.topic
        for key in _keys_of(c, keys, legs, sources):
            publisher = key.rsplit("/", 1)[-1] if c.topic == "control/cmd/*" else ""
            out.append((key, t.type, c.lag, publisher, c.conditional))
    return out


def as_it_comes(name: str, keys: Keys) -> list[tuple[str, type]]:
    """A node's inputs taken as they come (lag None), as (key expression, message type)."""
    out = []
    for c in node(name).consumes:
        t = topic_for(c.topic)
        if c.lag is None and t is not None:
            out.append((keys.key(c.topic), t.type))
    return out


def outputs(name: str, keys: Keys, *, legs: Iterable[int] = range(R.LEG_COUNT)) -> list[str]:
    """The keys a node publishes: its topic patterns, per-leg ones for the legs it runs."""
    own = sorted(set(legs))
    out = []
    for p in node(name).publishes:
        if topic_for(p) is None or topic_for(p).derived:  # type: ignore[union-attr]
            continue
        out += [keys.key(p.replace("*", str(i))) for i in own] if p.startswith("legs/*/") else [keys.key(p)]
    return out


def instance(name: str, legs: Iterable[int] = range(R.LEG_COUNT)) -> str:
    """The name of a node running these legs: ``legs-local`` for all six, ``legs-local-3``,
    ``legs-local-0-3-4`` for a subset."""
    own = sorted(set(legs))
    return name if own == list(range(R.LEG_COUNT)) else "-".join([name, *map(str, own)])


def parse_instance(text: str) -> tuple[Node, tuple[int, ...]]:
    """The node and legs an instance name stands for (``legs-motor-2-5``); KeyError for none."""
    for n in sorted(NODES, key=lambda n: -len(n.name)):
        if text == n.name:
            return n, tuple(range(R.LEG_COUNT))
        rest = text[len(n.name) + 1:] if text.startswith(n.name + "-") else ""
        if n.per_leg and rest:
            try:
                legs = R.parse_leg_subset(rest.replace("-", ","))
            except ValueError:
                continue
            if instance(n.name, legs) == text:
                return n, legs
    raise KeyError(f"no node {text!r}; known: {', '.join(n.name for n in NODES)} (leg nodes also as "
                   "legs-local-3, legs-motor-0-3-4)")


def publishers_of(pattern: str) -> list[str]:
    """The nodes (and other sources) that publish a topic pattern."""
    names = [n.name for n in NODES for p in n.publishes if p == pattern or (
        pattern == "control/cmd/*" and p.startswith("control/cmd/"))]
    if pattern in OTHER_PUBLISHERS:
        names.append(OTHER_PUBLISHERS[pattern])
    return names


def publisher_text(t: Topic) -> str:
    """Who publishes a topic, for people (``phasmid topics``, the recorder's channel metadata)."""
    names = ", ".join(publishers_of(t.pattern)) or "unknown"
    return f"{names}, and phasmid view (derived)" if t.derived else names


def _reads(consumed: str, pattern: str) -> bool:
    """Whether a consumed topic pattern (``control/cmd/*``) covers a topic's pattern
    (``control/cmd/experiment``): chunk by chunk the same, or ``*``."""
    a, b = consumed.split("/"), pattern.split("/")
    return len(a) == len(b) and all(x == y or x == "*" for x, y in zip(a, b, strict=True))


def waiting_consumers(suffix: str) -> list[str]:
    """The nodes that wait for the messages of a key (its suffix below ``phasmid/<robot>/``): its
    topic's lockstep consumers."""
    t = topic_for(suffix)
    if t is None:
        return []
    return sorted({n.name for n in NODES for c in n.consumes if c.lag is not None and _reads(c.topic, t.pattern)})


def consumers_of(pattern: str) -> list[tuple[str, int | None]]:
    """(node, lag) of every node that reads a topic pattern (``**`` readers left out)."""
    return [(n.name, c.lag) for n in NODES for c in n.consumes if _reads(c.topic, pattern)]


def hops() -> list[tuple[str, str, str, int]]:
    """The hops of the walking loop as (name, upstream topic, downstream topic, tick offset): for
    each walking node, the first waited-for input another walking node publishes, and the node's
    first output of the tick that input's lag gives (one representative key per per-leg topic, leg
    0). The evaluation times each hop from a recording's receive times (evaluation/health.py)."""
    walking = [n for n in NODES if n.walking]
    names = {n.name for n in walking}
    out = []
    for consumer in walking:
        seen: set[str] = set()
        for c in consumer.consumes:
            if c.lag is None or c.legs == "others":
                continue
            for producer in publishers_of(c.topic):
                if producer in names and producer != consumer.name and producer not in seen:
                    seen.add(producer)
                    out.append((f"{producer} -> {consumer.name}", c.topic.replace("*", "0"),
                                consumer.publishes[0].replace("*", "0"), c.lag))
    return out


def check() -> list[str]:
    """What is inconsistent between the dataflow and the topic table ([] when nothing)."""
    problems = []
    patterns = {t.pattern for t in all_topics()}
    for n in NODES:
        for c in n.consumes:
            if c.topic != "**" and c.topic not in patterns:
                problems.append(f"{n.name} consumes {c.topic}, which no topic declares")
        for p in n.publishes:
            if topic_for(p) is None:
                problems.append(f"{n.name} publishes {p}, which no topic declares")
    for t in all_topics():
        if not publishers_of(t.pattern):
            problems.append(f"nobody publishes {t.pattern}")
    return problems


def _lockstep_edges() -> dict[str, list[tuple[str, int]]]:
    """producer -> [(consumer, lag)] for every waited-for input between nodes of a run."""
    names = {n.name for n in NODES}
    edges: dict[str, list[tuple[str, int]]] = {n: [] for n in names}
    for n in NODES:
        for c in n.consumes:
            if c.lag is None:
                continue
            for p in publishers_of(c.topic):
                if p in names:
                    edges[p].append((n.name, c.lag))
    return edges


def loop_lag() -> int:
    """The largest sum of lags around a loop of waited-for inputs (5: sim -> braitenberg or
    experiment -> control -> patterns -> legs-local -> legs-motor -> sim).

    It bounds how far a lockstep publisher can run ahead of a consumer that is stuck: a
    consumer waiting for tick k of a topic lets its publisher get to tick k + loop_lag() - 1 at
    most, so a publisher that keeps its last loop_lag() ticks for re-sending still holds the
    message the consumer waits for."""
    edges = _lockstep_edges()
    best = 0

    def walk(start: str, at: str, total: int, seen: set[str]) -> None:
        nonlocal best
        for nxt, lag in edges[at]:
            if nxt == start:
                best = max(best, total + lag)
            elif nxt not in seen:
                walk(start, nxt, total + lag, seen | {nxt})

    for start in edges:
        walk(start, start, 0, {start})
    return best
