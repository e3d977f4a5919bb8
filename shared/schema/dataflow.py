"""Who publishes and who consumes each topic, with its lag: the dataflow of a run, read from a file.

phasmid's own dataflow is ``services/dataflow.toml`` (the paper's architecture). A user's file
extends it and adds nodes, replaces one by name or removes one (docs/dataflow.md)::

    extends = "phasmid"
    remove = ["braitenberg"]

    [nodes.body-load]
    module = "body_load"                 # importable from this file's folder or installed
    inputs = { "sim/contacts" = 0 }      # topic = lag in ticks, or "as-it-comes"
    outputs = ["body/load"]

Loading a dataflow (``load``) resolves the chain of files into one ``DataflowSpec``, which the
run's configuration carries to every process; ``Dataflow(spec)`` imports each node's module,
whose description (its topics' types, its parameters, ``build``: shared/runtime/node.py) the
node brings, and ``check`` says what is wrong before any process starts. The services build
their lockstep inputs from it (``inputs``), the launcher its processes and stop order, the
deployment's roles name its nodes, and docs/topics.md and ``phasmid topics`` show its publishers
and consumers.

A consumed topic has a *lag*: at tick k the node needs that topic's message of tick k - lag
(docs/architecture.md, Time); ``lag=None`` ("as-it-comes") marks a topic taken as it comes, never
waited for. Per-leg topics (``legs/*/…``) are consumed for ``all`` legs, for the legs the process
runs (``own``) or for the ``others``. A ``paced`` input on a wildcard (``control/cmd/*``) is
waited for from the command sources the run paces (``control.lockstep_sources``) and taken as it
comes from every other; an input marked ``unless_paced`` is used only when there is no paced one.
A node with no waited-for input steps once per tick of the run's clock (the clock node's topic).

One dataflow is in use in a process (``use``, ``active``): the one its run's configuration names.
"""

from __future__ import annotations

import importlib
import re
import sys
import tomllib
from collections.abc import Iterable
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import ModuleType
from typing import Any, Final, Literal

import msgspec

from phasmid.shared.schema import topics as T
from phasmid.shared.schema.keys import Keys
from phasmid.shared.schema.messages import Message
from phasmid.shared.schema.topics import Topic
from phasmid.shared.world import robot as R

Legs = Literal["all", "own", "others"]
AS_IT_COMES: Final = "as-it-comes"  # the lag of an input taken as it comes
SHIPPED: Final = "phasmid"  # the name a user's file extends: phasmid's own dataflow
NAME_PATTERN: Final = r"^[a-z][a-z0-9_]*(-[a-z0-9_]+)*$"
MAX_EXTENDS: Final = 8  # files in one chain of `extends` (a loop is refused long before)
REPLACEABLE: Final = ("module", "inputs", "outputs", "description", "start", "stop_order")


# --- the file, as data ---------------------------------------------------------------------------


class InputSpec(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """One consumed topic in full: its lag and how it is expanded."""

    lag: int | str  # ticks (>= 0) or "as-it-comes"
    legs: Legs = "all"  # a per-leg topic: all six, the legs the process runs, or the others
    paced: bool = False  # a wildcard of command sources: waited for from the paced ones only
    unless_paced: bool = False  # only when the run paces no command source
    when: Literal["always", "wanted"] = "always"  # "wanted": on the ticks the node asks (TickNode.wants)
    # waited for when a node that starts with every walking robot publishes it; without one the
    # node steps without it (None)
    optional: bool = False


class NodeSpec(msgspec.Struct, kw_only=True, forbid_unknown_fields=True, omit_defaults=True):
    """A node as a dataflow file declares it. In a file that replaces a node, every field left out
    is the replaced node's."""

    module: str | None = None
    inputs: dict[str, int | str | InputSpec] | None = None
    outputs: list[str] | None = None
    description: str | None = None
    start: Literal["always", "asked"] | None = None  # "always": every walking robot; "asked": when named
    stop_order: int | None = None  # the launcher stops lower first
    path: str = ""  # the folder its module is imported from (the declaring file's); "" = installed
    file: str = ""  # the file that declared it (messages name it)


class DataflowFile(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """One dataflow file."""

    description: str = ""
    extends: str | None = None  # "phasmid" or a path, relative to this file
    remove: list[str] = msgspec.field(default_factory=list)
    nodes: dict[str, NodeSpec] = msgspec.field(default_factory=dict)


class DataflowSpec(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """A dataflow resolved from its chain of files: what the run's configuration carries."""

    name: str  # "phasmid", or the user's file
    files: list[str]  # the chain, the shipped file first
    nodes: dict[str, NodeSpec]  # complete declarations, in order
    removed: list[str] = msgspec.field(default_factory=list)


class DataflowError(ValueError):
    """A dataflow that cannot be used: one line naming the file, the node and what is wrong."""


def shipped_path() -> Path:
    """phasmid's own dataflow file."""
    import importlib.resources

    return Path(str(importlib.resources.files("phasmid.services") / "dataflow.toml"))


def _read(path: Path) -> DataflowFile:
    try:
        raw = tomllib.loads(path.read_text())
    except OSError as e:
        raise DataflowError(f"{path}: cannot read it: {e.strerror or e}") from e
    except tomllib.TOMLDecodeError as e:
        raise DataflowError(f"{path}: not TOML: {e}") from e
    nodes = raw.pop("nodes", {}) if isinstance(raw.get("nodes"), dict) else {}
    try:
        f = msgspec.convert(raw, DataflowFile)
    except msgspec.ValidationError as e:
        raise DataflowError(f"{path}: {e}") from e
    for name, table in nodes.items():  # one by one, so that an error names its node
        try:
            f.nodes[name] = msgspec.convert(table, NodeSpec)
        except msgspec.ValidationError as e:
            raise DataflowError(f"{path}: node {name}: {e}") from e
    return f


def load(source: str | Path | None = None) -> DataflowSpec:
    """The dataflow of a file (or ``"phasmid"``, the default: phasmid's own), its ``extends``
    chain resolved: nodes added, replaced field by field, removed. DataflowError naming the file
    and the node for anything that cannot be resolved (the modules are checked by ``check``)."""
    text = str(source) if source is not None else SHIPPED
    chain: list[tuple[Path, DataflowFile]] = []
    here: Path | None = None if text == SHIPPED else Path(text)
    if here is not None and not here.exists():
        raise DataflowError(f"{here}: no such dataflow file")
    while True:
        path = (shipped_path() if here is None else here).resolve()
        if any(p == path for p, _ in chain):
            raise DataflowError(f"{path}: extends itself (through {', '.join(str(p) for p, _ in chain)})")
        f = _read(path)
        chain.append((path, f))
        if len(chain) > MAX_EXTENDS:
            raise DataflowError(f"{chain[0][0]}: more than {MAX_EXTENDS} files extend one another")
        if here is None:  # the shipped file extends nothing
            break
        if f.extends is None:
            break
        here = None if f.extends == SHIPPED else (path.parent / f.extends)
        if here is not None and not here.exists():
            raise DataflowError(f"{path}: extends {f.extends}, which does not exist")
    nodes: dict[str, NodeSpec] = {}
    removed: list[str] = []
    for path, f in reversed(chain):
        shipped = path == shipped_path().resolve()
        for name in f.remove:
            if name not in nodes:
                raise DataflowError(f"{path}: node {name}: removed, but no file before it declares it "
                                    f"(nodes: {', '.join(nodes)})")
            del nodes[name]
            removed.append(name)
        for name, spec in f.nodes.items():
            if not re.match(NAME_PATTERN, name):
                raise DataflowError(f"{path}: node {name}: a node's name is lowercase words joined by '-' "
                                    "(body-load)")
            declared = msgspec.structs.replace(spec, path="" if shipped else str(path.parent), file=str(path))
            if name in nodes:  # a replacement: what it leaves out is the replaced node's
                changes: dict[str, Any] = {k: v for k in REPLACEABLE if (v := getattr(declared, k)) is not None}
                if "module" in changes:  # a new module is found where its file is
                    changes["path"] = declared.path
                nodes[name] = msgspec.structs.replace(nodes[name], **changes, file=str(path))
            else:
                if declared.module is None:
                    raise DataflowError(f"{path}: node {name}: a new node needs its module (module = \"...\")")
                nodes[name] = declared
    name = SHIPPED if len(chain) == 1 and text == SHIPPED else str(chain[0][0])
    return DataflowSpec(name=name, files=[str(p) for p, _ in reversed(chain)], nodes=nodes, removed=removed)


# --- the resolved dataflow -----------------------------------------------------------------------


@dataclass(frozen=True)
class Consumes:
    """A topic a node reads."""

    topic: str
    lag: int | None  # None: taken as it comes (not a lockstep input)
    legs: Legs = "all"
    unless_paced: bool = False  # only without lockstep command sources (control's clock)
    conditional: bool = False  # waited for only on the ticks the node wants it (TickNode.wants)
    paced: bool = False  # a wildcard expanded to the paced command sources (control.lockstep_sources)
    implicit: bool = False  # the clock a node without waited-for inputs steps by (not its own input)
    optional: bool = False  # waited for only when a node of the run publishes it


@dataclass(frozen=True)
class Node:
    """A node of a run: what it is (its module), what it reads and writes, when it starts and stops."""

    name: str
    module: str
    consumes: tuple[Consumes, ...]
    publishes: tuple[str, ...]  # topic patterns
    stop_order: int  # launcher: lower stops first (the sim first, so every consumer sees its last tick)
    description: str
    start: str = "always"  # "always": every walking robot (phasmid up and run start it); "asked": when named
    per_leg: bool = False  # runs all six legs or a subset: instances legs-local, legs-local-3, legs-local-0-3-4
    own_loop: bool = False  # runs a loop of its own, not a step per tick: hosted alone in its process
    clock: bool = False  # owns simulated time: starts the run at tick 0, paced by the wall clock in realtime
    topics: tuple[Topic, ...] = ()  # topics it brings with it (its module's TOPICS)
    params: type | None = None  # its parameter Struct (its module's Params)
    section: str = ""  # where its parameters are in the configuration: [<section>]
    path: str = ""  # the folder its module is imported from ("" = installed)
    file: str = ""  # the dataflow file that declared it
    source: ModuleType | None = field(default=None, compare=False, repr=False)  # the imported module

    @property
    def walking(self) -> bool:
        """Part of the walking loop: started with every robot and stepping per tick."""
        return self.start == "always" and not self.own_loop


# Publishers that are not nodes of a run
OTHER_PUBLISHERS: Final = {"control/cmd/*": "any command source (phasmid cmd, zenoh put)", "log/*": "every process",
                           "bundle/**": "every process with per-tick outputs (its nodes' per-tick topics)"}
RESERVED_SECTIONS: Final = ("bus", "time", "sim", "gait", "patterns", "control", "run", "supervise", "render",
                            "experiment", "dataflow", "params")


def _clocked(consumes: tuple[Consumes, ...], own_loop: bool, clock: bool) -> tuple[Consumes, ...]:
    """A node's inputs, with the run's clock for one that steps per tick but waits for nothing:
    it steps once per tick of the clock (not an input of its own)."""
    if own_loop or clock or any(c.lag is not None for c in consumes):
        return consumes
    return (*consumes, Consumes(T.CLOCK_TOPIC, 0, implicit=True))


def _consumes(topic: str, value: int | str | InputSpec) -> list[Consumes] | str:
    """An input's declaration as Consumes entries, or what is wrong with it."""
    spec = value if isinstance(value, InputSpec) else InputSpec(lag=value)
    if isinstance(spec.lag, str):
        if spec.lag != AS_IT_COMES:
            return f"input {topic}: lag {spec.lag!r} is neither a number of ticks nor {AS_IT_COMES!r}"
        lag = None
    else:
        lag = spec.lag
        if lag < 0:
            return f"input {topic}: lag {lag} is negative (0 = this tick, 1 = the tick before)"
    if spec.paced and (lag is None or not topic.endswith("/*")):
        return f"input {topic}: paced needs a wildcard of sources (control/cmd/*) and a lag"
    if spec.legs != "all" and not topic.startswith("legs/*/"):
        return f"input {topic}: legs = {spec.legs!r} applies to per-leg topics (legs/*/...) only"
    if spec.optional and lag is None:
        return f"input {topic}: optional applies to an input with a lag (one taken as it comes is never waited for)"
    base = Consumes(topic, lag, spec.legs, spec.unless_paced, spec.when == "wanted", spec.paced, optional=spec.optional)
    if spec.paced:  # waited for from the paced sources, and as it comes from the others
        return [base, Consumes(topic, None)]
    return [base]


def _import(name: str, path: str) -> ModuleType:
    if path and path not in sys.path:
        sys.path.insert(0, path)  # the dataflow file's folder first: the user's module is meant
    return importlib.import_module(name)


def _topics_of(module: ModuleType) -> tuple[tuple[Topic, ...], str]:
    """The topics a node module brings (its ``TOPICS``), or what is wrong with them."""
    declared = getattr(module, "TOPICS", {})
    if not isinstance(declared, dict):
        return (), "TOPICS is not a dict of topic -> message type"
    out = []
    for pattern, value in declared.items():
        t = value if isinstance(value, Topic) else T.topic(value)
        if not isinstance(t.type, type) or not issubclass(t.type, Message):
            return (), f"TOPICS[{pattern!r}] is not a message type (a subclass of phasmid.api's Stamped or Message)"
        out.append(T.Topic(pattern, t.type, t.per_tick, t.derived, t.rate, t.resent) if t.pattern != pattern else t)
    return tuple(out), ""


class Dataflow:
    """A resolved dataflow: its nodes with their modules imported, and the topic table they make."""

    def __init__(self, spec: DataflowSpec) -> None:
        self.spec = spec
        self.problems: list[str] = []  # what cannot be used, found while importing (check() adds the rest)
        nodes = []
        for name, s in spec.nodes.items():
            nodes.append(self._node(name, s))
        self.nodes: tuple[Node, ...] = tuple(nodes)
        self._by_name = {n.name: n for n in self.nodes}
        table: list[Topic] = []
        for n in self.nodes:
            for t in n.topics:
                self._add_topic(table, t, n)
        self.topics: tuple[Topic, ...] = (*T.TOPICS, *table)
        self._exact = {}
        for t in self.topics:
            if "*" not in t.pattern:
                self._exact.setdefault(t.pattern, t)
        self._patterns = [t for t in self.topics if "*" in t.pattern]
        self._publishers: dict[str, list[str]] = {}
        if any(c.optional for n in self.nodes for c in n.consumes):
            self.nodes = tuple(self._without_absent(n) for n in self.nodes)
            self._by_name = {n.name: n for n in self.nodes}
            self._publishers = {}

    def _without_absent(self, n: Node) -> Node:
        """The node without its optional inputs that no node of this dataflow starts with every
        walking robot publishes (a node started when asked may be missing from a run, and a
        lockstep input that does not come stalls it)."""
        always = {m.name for m in self.nodes if m.start == "always"}
        kept = tuple(c for c in n.consumes if not c.optional
                     or any(p in always for p in self.publishers_of(c.topic)))
        if len(kept) == len(n.consumes):
            return n
        return replace(n, consumes=_clocked(kept, n.own_loop, n.clock))

    def _where(self, s: NodeSpec) -> str:
        return s.file or self.spec.name

    def _node(self, name: str, s: NodeSpec) -> Node:
        where = self._where(s)
        consumes: list[Consumes] = []
        for topic, value in (s.inputs or {}).items():
            c = _consumes(topic, value)
            if isinstance(c, str):
                self.problems.append(f"{where}: node {name}: {c}")
            else:
                consumes += c
        module: ModuleType | None = None
        try:
            module = _import(s.module or "", s.path)
        except Exception as e:  # any error of a user's module: named, never a traceback
            missing = isinstance(e, ModuleNotFoundError) and e.name == (s.module or "").split(".")[0]
            why = (f"module {s.module} not found (in {s.path or 'the installed packages'})" if missing
                   else f"module {s.module} fails to import: {type(e).__name__}: {e}")
            self.problems.append(f"{where}: node {name}: {why}")
        topics: tuple[Topic, ...] = ()
        params = None
        section = name
        if module is not None:
            topics, why = _topics_of(module)
            if why:
                self.problems.append(f"{where}: node {name}: {why}")
            params = getattr(module, "Params", None)
            if params is not None and not (isinstance(params, type) and issubclass(params, msgspec.Struct)):
                self.problems.append(f"{where}: node {name}: Params is not a msgspec Struct")
                params = None
            section = getattr(module, "SECTION", name)
            if params is not None and section in RESERVED_SECTIONS:
                self.problems.append(f"{where}: node {name}: its parameters would take the run's own section "
                                     f"[{section}]; give its module SECTION = \"<another name>\"")
            if not callable(getattr(module, "build", None)) and not callable(getattr(module, "own_loop", None)):
                self.problems.append(f"{where}: node {name}: module {s.module} has no build(ctx)")
        own_loop = module is not None and callable(getattr(module, "own_loop", None))
        clock = bool(module is not None and getattr(module, "CLOCK", False))
        return Node(name=name, module=s.module or "", consumes=_clocked(tuple(consumes), own_loop, clock), publishes=tuple(s.outputs or ()),
                    stop_order=20 if s.stop_order is None else s.stop_order, description=s.description or "",
                    start=s.start or "always", per_leg=bool(module is not None and getattr(module, "PER_LEG", False)),
                    own_loop=own_loop, clock=clock, topics=topics, params=params, section=section, path=s.path,
                    file=s.file, source=module)

    def _add_topic(self, table: list[Topic], t: Topic, n: Node) -> None:
        for old in (*T.TOPICS, *table):
            if old.pattern == t.pattern:
                if old.type is not t.type:
                    self.problems.append(f"{n.file or self.spec.name}: node {n.name}: topic {t.pattern} is declared "
                                         f"twice, as {old.type.__name__} and {t.type.__name__}")
                return
        table.append(t)

    # --- lookups ---------------------------------------------------------------------------------

    @property
    def name(self) -> str:
        """The dataflow's name: "phasmid" or its file."""
        return self.spec.name

    def node(self, name: str) -> Node:
        """The node of that name; KeyError naming the known ones."""
        try:
            return self._by_name[name]
        except KeyError:
            raise KeyError(f"no node {name!r}; known: {', '.join(n.name for n in self.nodes)}") from None

    def has(self, name: str) -> bool:
        """Whether the dataflow has a node of that name."""
        return name in self._by_name

    def topic_for(self, suffix: str) -> Topic | None:
        """The topic a key suffix (below ``phasmid/<robot>/``) belongs to, or None: exact names
        before wildcards (``control/cmd/experiment`` before ``control/cmd/*``)."""
        t = self._exact.get(suffix)
        if t is not None:
            return t
        for t in self._patterns:
            if t.matches(suffix):
                return t
        return None

    def instance(self, name: str, legs: Iterable[int] = range(R.LEG_COUNT)) -> str:
        """The name of a node running these legs: ``legs-local`` for all six, ``legs-local-3``,
        ``legs-local-0-3-4`` for a subset."""
        own = sorted(set(legs))
        return name if own == list(range(R.LEG_COUNT)) else "-".join([name, *map(str, own)])

    def parse_instance(self, text: str) -> tuple[Node, tuple[int, ...]]:
        """The node and legs an instance name stands for (``legs-motor-2-5``); KeyError for none."""
        if text in self._by_name:
            return self._by_name[text], tuple(range(R.LEG_COUNT))
        for n in sorted(self.nodes, key=lambda n: -len(n.name)):
            rest = text[len(n.name) + 1:] if text.startswith(n.name + "-") else ""
            if n.per_leg and rest:
                try:
                    legs = R.parse_leg_subset(rest.replace("-", ","))
                except ValueError:
                    continue
                if self.instance(n.name, legs) == text:
                    return n, legs
        raise KeyError(f"no node {text!r}; known: {', '.join(n.name for n in self.nodes)} (leg nodes also as "
                       "legs-local-3, legs-motor-0-3-4)")

    def _keys_of(self, c: Consumes, keys: Keys, legs: Iterable[int], sources: Iterable[str]) -> list[str]:
        if c.topic.startswith("legs/*/"):
            own = set(legs)
            chosen = {"all": range(R.LEG_COUNT), "own": sorted(own),
                      "others": [i for i in range(R.LEG_COUNT) if i not in own]}[c.legs]
            return [keys.key(c.topic.replace("*", str(i))) for i in chosen]
        if c.paced:
            return [keys.key(c.topic[:-1] + s) for s in sorted(sources)]
        return [keys.key(c.topic)]

    def inputs(self, name: str, keys: Keys, *, legs: Iterable[int] = range(R.LEG_COUNT), sources: Iterable[str] = ()
               ) -> list[tuple[str, type, int, str, bool]]:
        """A node's lockstep inputs as (key, message type, lag, publisher, conditional): its consumed
        topics with a lag, expanded for the legs it runs and the command sources paced in lockstep."""
        sources = list(sources)
        out = []
        for c in self.node(name).consumes:
            if c.lag is None or (c.unless_paced and sources):
                continue
            for key in self._keys_of(c, keys, legs, sources):
                t = self.topic_for(keys.suffix(key))
                if t is None:
                    continue  # check() names it
                publisher = key.rsplit("/", 1)[-1] if c.paced else ""
                out.append((key, t.type, c.lag, publisher, c.conditional))
        return out

    def as_it_comes(self, name: str, keys: Keys) -> list[tuple[str, type]]:
        """A node's inputs taken as they come (lag None), as (key expression, message type)."""
        out = []
        for c in self.node(name).consumes:
            t = self.topic_for(c.topic)
            if c.lag is None and t is not None:
                out.append((keys.key(c.topic), t.type))
        return out

    def outputs(self, name: str, keys: Keys, *, legs: Iterable[int] = range(R.LEG_COUNT)) -> list[str]:
        """The keys a node publishes: its topic patterns, per-leg ones for the legs it runs."""
        own = sorted(set(legs))
        out = []
        for p in self.node(name).publishes:
            t = self.topic_for(p)
            if t is None or t.derived:
                continue
            out += [keys.key(p.replace("*", str(i))) for i in own] if p.startswith("legs/*/") else [keys.key(p)]
        return out

    def publishers_of(self, pattern: str) -> list[str]:
        """The nodes (and other sources) that publish a topic pattern."""
        found = self._publishers.get(pattern)
        if found is None:
            found = [n.name for n in self.nodes for p in n.publishes if p == pattern or (
                pattern.endswith("/*") and "*" not in p and _reads(pattern, p))]
            if pattern in OTHER_PUBLISHERS:
                found.append(OTHER_PUBLISHERS[pattern])
            self._publishers[pattern] = found
        return found

    def publisher_text(self, t: Topic) -> str:
        """Who publishes a topic, for people (``phasmid topics``, the recorder's channel metadata)."""
        names = ", ".join(self.publishers_of(t.pattern)) or "unknown"
        return f"{names}, and phasmid view (derived)" if t.derived else names

    def waiting_consumers(self, suffix: str) -> list[str]:
        """The nodes that wait for the messages of a key (its suffix below ``phasmid/<robot>/``): its
        topic's lockstep consumers."""
        t = self.topic_for(suffix)
        if t is None:
            return []
        return sorted({n.name for n in self.nodes for c in n.consumes if c.lag is not None and _reads(c.topic, t.pattern)})

    def consumers_of(self, pattern: str) -> list[tuple[str, int | None]]:
        """(node, lag) of every node that reads a topic pattern (``**`` readers left out)."""
        return [(n.name, c.lag) for n in self.nodes for c in n.consumes if not c.implicit and _reads(c.topic, pattern)]

    def hops(self) -> list[tuple[str, str, str, int]]:
        """The hops of the walking loop as (name, upstream topic, downstream topic, tick offset): for
        each walking node, the first waited-for input another walking node publishes, and the node's
        first output of the tick that input's lag gives (one representative key per per-leg topic, leg
        0). The evaluation times each hop from a recording's receive times (evaluation/health.py)."""
        walking = [n for n in self.nodes if n.walking and n.publishes]
        names = {n.name for n in walking}
        out = []
        for consumer in walking:
            seen: set[str] = set()
            for c in consumer.consumes:
                if c.lag is None or c.legs == "others" or c.implicit:
                    continue
                for producer in self.publishers_of(c.topic):
                    if producer in names and producer != consumer.name and producer not in seen:
                        seen.add(producer)
                        out.append((f"{producer} -> {consumer.name}", c.topic.replace("*", "0"),
                                    consumer.publishes[0].replace("*", "0"), c.lag))
        return out

    def _lockstep_edges(self) -> dict[str, list[tuple[str, int]]]:
        """producer -> [(consumer, lag)] for every waited-for input between nodes of a run."""
        edges: dict[str, list[tuple[str, int]]] = {n.name: [] for n in self.nodes}
        for n in self.nodes:
            for c in n.consumes:
                if c.lag is None:
                    continue
                for p in self.publishers_of(c.topic):
                    if p in edges:
                        edges[p].append((n.name, c.lag))
        return edges

    def loop_lag(self) -> int:
        """The largest sum of lags around a loop of waited-for inputs (5 in phasmid's: sim ->
        braitenberg or experiment -> control -> patterns -> legs-local -> legs-motor -> sim).

        It bounds how far a lockstep publisher can run ahead of a consumer that is stuck: a
        consumer waiting for tick k of a topic lets its publisher get to tick k + loop_lag() - 1 at
        most, so a publisher that keeps its last loop_lag() ticks for re-sending still holds the
        message the consumer waits for."""
        edges = self._lockstep_edges()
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

    def _zero_lag_cycle(self) -> list[str]:
        """A loop of inputs waited for at lag 0 (each node waiting for the other's same tick: a run
        that cannot start), as the nodes around it; [] when there is none."""
        edges = {p: [c for c, lag in out if lag == 0] for p, out in self._lockstep_edges().items()}
        state: dict[str, int] = {}
        stack: list[str] = []

        def visit(n: str) -> list[str]:
            state[n] = 1
            stack.append(n)
            for m in edges[n]:
                if state.get(m) == 1:
                    return [*stack[stack.index(m):], m]
                if m not in state and (found := visit(m)):
                    return found
            stack.pop()
            state[n] = 2
            return []

        for n in edges:
            if n not in state and (found := visit(n)):
                return found
        return []

    def check(self) -> list[str]:
        """What is wrong with the dataflow, one line each naming the file and the node ([] when
        nothing): modules that are missing or fail to import, topics without a type, inputs nobody
        produces, outputs a replacement dropped that others wait for, loops of lag 0."""
        problems = list(self.problems)
        if problems:
            return problems  # the rest would only repeat what a missing module hides
        problems += self._replacements()
        for n in self.nodes:
            where = n.file or self.spec.name
            for c in n.consumes:
                if c.topic == "**" or c.implicit:
                    continue
                if self.topic_for(c.topic) is None:
                    problems.append(f"{where}: node {n.name}: input {c.topic} is a topic no module declares "
                                    "(add it to the TOPICS of the node that publishes it)")
                elif c.lag is not None and not c.paced and not self._produced(c.topic, n.name):
                    gone = [r for r in self.spec.removed if not self.has(r) and shipped_dataflow().has(r)
                            and any(_reads(c.topic, p) for p in shipped_dataflow().node(r).publishes)]
                    problems.append(f"{self.spec.name}: node {gone[0]}: removed, but {n.name} waits for its {c.topic}"
                                    if gone else f"{where}: node {n.name}: input {c.topic} (lag {c.lag}) is produced "
                                    "by no node")
            for p in n.publishes:
                if self.topic_for(p) is None:
                    problems.append(f"{where}: node {n.name}: output {p} has no message type: declare it in its "
                                    f"module's TOPICS (TOPICS = {{\"{p}\": MyMessage}})")
            for t in n.topics:
                if t.pattern not in n.publishes and not t.derived:
                    problems.append(f"{where}: node {n.name}: its module brings topic {t.pattern} (TOPICS), which its "
                                    f"outputs do not list: a node publishes only what its dataflow entry declares")
            if n.per_leg and any(not (p.startswith("legs/*/")) for p in n.publishes):
                problems.append(f"{where}: node {n.name}: a per-leg node (PER_LEG) publishes per-leg topics only")
        if not any(n.clock for n in self.nodes):
            problems.append(f"{self.spec.name}: no node owns the clock (the sim's module sets CLOCK)")
        if cycle := self._zero_lag_cycle():
            problems.append(f"{self._by_name[cycle[0]].file or self.spec.name}: node {cycle[0]}: inputs at lag 0 "
                            f"make a loop ({' -> '.join(cycle)}): no tick can start; give one of them lag 1")
        return problems

    def _produced(self, topic: str, consumer: str) -> bool:
        if topic.startswith("legs/*/"):
            return any(_reads(topic, p) for n in self.nodes for p in n.publishes)
        return bool([p for p in self.publishers_of(topic) if p in self._by_name])

    def _replacements(self) -> list[str]:
        """A replacement that no longer publishes what the replaced node did, while others wait for it."""
        if self.spec.name == SHIPPED:
            return []
        shipped = shipped_dataflow()
        out = []
        for n in self.nodes:
            if not shipped.has(n.name) or n.file == shipped.node(n.name).file:
                continue
            for p in shipped.node(n.name).publishes:
                if p in n.publishes or self._produced(p, n.name):
                    continue
                waiting = [c.name for c in self.nodes for x in c.consumes if x.lag is not None and not x.implicit
                           and _reads(x.topic, p) and c.name != n.name]
                if waiting:
                    out.append(f"{n.file}: node {n.name}: the replacement does not publish {p}, which "
                               f"{', '.join(sorted(set(waiting)))} wait for")
        return out

    def describe(self) -> str:
        """One line: the dataflow and where it comes from."""
        return self.spec.name if self.spec.name == SHIPPED else f"{self.spec.name} (extends {SHIPPED})"


def _reads(consumed: str, pattern: str) -> bool:
    """Whether a consumed topic pattern (``control/cmd/*``) covers a topic's pattern
    (``control/cmd/experiment``): chunk by chunk the same, or ``*``."""
    a, b = consumed.split("/"), pattern.split("/")
    return len(a) == len(b) and all(x == y or x == "*" for x, y in zip(a, b, strict=True))


# --- the dataflow in use -------------------------------------------------------------------------

_shipped: Dataflow | None = None
_active: Dataflow | None = None
_loaded: dict[bytes, Dataflow] = {}


def shipped_dataflow() -> Dataflow:
    """phasmid's own dataflow (loaded once per process)."""
    global _shipped
    if _shipped is None:
        _shipped = Dataflow(load(SHIPPED))
    return _shipped


def from_spec(spec: DataflowSpec | None) -> Dataflow:
    """The dataflow a configuration carries (None: phasmid's own), imported once per process."""
    if spec is None:
        return shipped_dataflow()
    digest = msgspec.json.encode(spec)
    if digest not in _loaded:
        _loaded[digest] = Dataflow(spec)
    return _loaded[digest]


def use(df: Dataflow) -> Dataflow:
    """Make ``df`` the dataflow of this process (its topic table included)."""
    global _active
    _active = df
    T.use_table(df.topic_for, df.topics)
    return df


def active() -> Dataflow:
    """The dataflow of this process: the one ``use`` set, else phasmid's own."""
    return _active if _active is not None else use(shipped_dataflow())
