"""The topic table for people: ``phasmid topics`` and the generated ``docs/topics.md``.

Both read the topic table of the dataflow in use (phasmid's own: shared/schema/topics.py, and what
the nodes bring) and the message Structs, so the list a user sees and the documented table cannot
disagree with what the services and the recorder use.
"""

from __future__ import annotations

import argparse
import inspect
import json
import re
import sys
import types
import typing
from collections.abc import Iterable
from typing import Annotated, Any, Literal, Union, get_args, get_origin

import msgspec

from phasmid.shared.schema import dataflow
from phasmid.shared.schema import messages as m
from phasmid.shared.schema.dataflow import Node
from phasmid.shared.schema.keys import ROOT
from phasmid.shared.schema.topics import Topic, all_topics
from phasmid.shared.settings.config import Config

from ..options import command


def full_pattern(topic: Topic, robot: str) -> str:
    """The topic's key expression with its prefix, e.g. ``phasmid/lauron/legs/*/command``."""
    return f"{ROOT}/{robot}/{topic.pattern}"


def select(expr: str | None, robot: str) -> list[Topic]:
    """The topics whose keys a key expression can match (all of them for ``None``).

    ``expr`` is relative to ``phasmid/<robot>/`` unless it starts with ``phasmid/``, as in
    ``phasmid echo``; zenoh decides the intersection, so ``*``, ``**`` and ``$*`` mean what
    they mean on the bus. ValueError for a malformed key expression.
    """
    if expr is None:
        return list(all_topics())
    import zenoh  # here, not at the top: the doc generator does not need it

    try:
        wanted = zenoh.KeyExpr(expr if expr.startswith(ROOT + "/") else f"{ROOT}/{robot}/{expr}")
    except zenoh.ZError as e:
        raise ValueError(str(e).split(" at /")[0]) from e  # zenoh appends its Rust source location
    return [t for t in all_topics() if wanted.intersects(zenoh.KeyExpr(full_pattern(t, robot)))]


def table_rows(topics: Iterable[Topic], robot: str) -> list[tuple[str, str, str, str, str, str]]:
    """(key, message type, schema name, publisher, rate, per tick) for each topic."""
    return [(full_pattern(t, robot), t.type.__name__, m.schema_name(t.type), dataflow.active().publisher_text(t), t.rate_text,
             "yes" if t.per_tick else "no") for t in topics]


def schemas(topics: Iterable[Topic], robot: str) -> dict[str, Any]:
    """Key -> the JSON Schema the recorder writes for that topic's channel."""
    return {full_pattern(t, robot): m.json_schema(t.type) for t in topics}


def format_table(rows: list[tuple[str, ...]], header: tuple[str, ...]) -> str:
    """Plain aligned columns for a terminal."""
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in [header, *rows]]
    return "\n".join(lines)


TABLE_HEADER = ("key", "type", "schema", "publisher", "rate", "per tick")


def topics_command(expr: str | None, robot: str, with_schema: bool) -> int:
    """``phasmid topics [KEYEXPR] [--schema]``: 0, 1 when nothing matches, 2 for a bad expression."""
    try:
        chosen = select(expr, robot)
    except ValueError as e:
        print(f"phasmid topics: {e}", file=sys.stderr)
        return 2
    if not chosen:
        print(f"phasmid topics: no topic matches {expr!r}", file=sys.stderr)
        return 1
    if with_schema:
        print(json.dumps(schemas(chosen, robot), indent=2))
    else:
        print(format_table(table_rows(chosen, robot), TABLE_HEADER))
    return 0


# --- the Markdown document ----------------------------------------------------------------------


def _number(x: float) -> str:
    """1e+09 -> 1e9, 5.0 -> 5."""
    return f"{x:g}".replace("e+0", "e").replace("e+", "e")


def _constraints(base: Any, meta: msgspec.Meta) -> str:
    """A Meta's bounds as an interval (``in [0, 1]``) and its lengths in items or characters."""
    lo = "[" + _number(meta.ge) if meta.ge is not None else "(" + _number(meta.gt) if meta.gt is not None else None
    hi = _number(meta.le) + "]" if meta.le is not None else _number(meta.lt) + ")" if meta.lt is not None else None
    parts = []
    if lo and hi:
        parts.append(f"in {lo}, {hi}")
    elif lo:
        parts.append(("≥ " if lo[0] == "[" else "> ") + lo[1:])
    elif hi:
        parts.append(("≤ " if hi[-1] == "]" else "< ") + hi[:-1])
    unit = "chars" if base is str else "items"
    if meta.min_length is not None and meta.min_length == meta.max_length:
        parts.append(f"×{meta.min_length}")
    elif meta.min_length is not None and meta.max_length is not None:
        parts.append(f"{meta.min_length}-{meta.max_length} {unit}")
    elif meta.min_length is not None:
        parts.append(f"≥ {meta.min_length} {unit}")
    elif meta.max_length is not None:
        parts.append(f"≤ {meta.max_length} {unit}")
    if meta.pattern is not None:
        parts.append(f"matching `{meta.pattern}`")
    return " ".join(parts)


def type_text(tp: Any) -> str:
    """A field's annotation in words: ``list[float ≥ 0] ×6``, ``swing | stance``, ``Vector3``."""
    origin = get_origin(tp)
    if origin is Annotated:
        base, *metas = get_args(tp)
        extra = [_constraints(base, meta) for meta in metas if isinstance(meta, msgspec.Meta)]
        return " ".join([type_text(base), *(e for e in extra if e)])
    if origin is Literal:
        return " \\| ".join(str(a) for a in get_args(tp))
    if origin in (Union, types.UnionType):
        return " \\| ".join("null" if a is type(None) else type_text(a) for a in get_args(tp))
    if origin is list:
        return f"list[{type_text(get_args(tp)[0])}]"
    if origin is dict:
        k, v = get_args(tp)
        return f"dict[{type_text(k)}, {type_text(v)}]"
    if tp is Any:
        return "any"
    return getattr(tp, "__name__", str(tp))


def _field_notes(struct: type) -> dict[str, str]:
    """Each field's description, its msgspec ``Meta(description=...)``: the units and meanings the
    schema states, which the JSON Schema of every recording's channel carries too."""
    notes: dict[str, str] = {}
    for name, tp in typing.get_type_hints(struct, include_extras=True).items():
        if get_origin(tp) is Annotated:
            found = [meta.description for meta in tp.__metadata__ if isinstance(meta, msgspec.Meta) and meta.description]
            if found:
                notes[name] = found[-1]
    return notes


def _default_text(f: msgspec.structs.FieldInfo) -> str:
    if f.required:
        return "required"
    value = f.default_factory() if f.default is msgspec.NODEFAULT else f.default
    return "`" + json.dumps(msgspec.to_builtins(value), ensure_ascii=False) + "`"


def _nested(tp: Any) -> list[type]:
    """Struct types used inside an annotation."""
    if isinstance(tp, type) and issubclass(tp, msgspec.Struct):
        return [tp]
    return [s for a in get_args(tp) for s in _nested(a)]


def _cell(text: str) -> str:
    """Text safe inside a Markdown table cell: every pipe escaped once."""
    return re.sub(r"(?<!\\)\|", r"\\|", text)


def struct_section(struct: type, level: str = "###") -> tuple[str, list[type]]:
    """A Markdown section with one row per field, and the Struct types its fields use."""
    doc = inspect.getdoc(struct) or ""
    summary = " ".join(doc.split("\n\n")[0].split()).replace("``", "`")  # reST literals -> Markdown
    notes = _field_notes(struct)
    lines = [f"{level} {struct.__name__}", "", summary, "", "| field | type | default | note |", "|---|---|---|---|"]
    used: list[type] = []
    for f in msgspec.structs.fields(struct):
        lines.append(f"| `{f.encode_name}` | {_cell(type_text(f.type))} | {_default_text(f)} | {_cell(notes.get(f.name, ''))} |")
        used += [s for s in _nested(f.type) if s not in used]
    return "\n".join(lines) + "\n", used


EXTRA_MESSAGES = (m.WorldRequest, m.WorldReply)  # queryable payloads, not topics


def consumers(topic: Topic) -> str:
    """The nodes that read a topic, with their lags, for the table."""
    lags: dict[str, list[str]] = {}
    for n, lag in dataflow.active().consumers_of(topic.pattern):  # control reads control/cmd/* both ways: paced sources, others
        lags.setdefault(n, []).append("as it comes" if lag is None else str(lag))
    return ", ".join(f"{n} ({' / '.join(v)})" for n, v in lags.items()) or "-"


def render_markdown(robot: str = "lauron") -> str:
    """The whole of ``docs/topics.md``."""
    table = all_topics()
    rows = table_rows(table, robot)
    out = [
        "# Topics",
        "",
        "<!-- Generated by scripts/gen_topics_doc.py from shared/schema/topics.py, shared/schema/messages.py and"
        " services/dataflow.toml."
        " Do not edit by hand: change the code and run the script (tests/test_docs.py checks it). -->",
        "",
        f"Every key lies below `{ROOT}/<robot>/` (robot `{robot}` by default). `*` stands for exactly one chunk:",
        "a leg index 0-5 in `legs/*/…`, a command source in `control/cmd/*`, a process name in `log/*`.",
        "*Per tick*: in lockstep, exactly one message per control tick (receivers wait for it).",
        "`phasmid topics` prints the same table, `phasmid topics KEYEXPR --schema` the JSON Schemas.",
        "",
        "| key | message | schema name | publisher | consumers (lag) | rate | per tick |",
        "|---|---|---|---|---|---|---|",
        *(f"| `{k}` | [{t}](#{t.lower()}) | `{s}` | {p} | {consumers(topic)} | {r} | {tick} |"
          for topic, (k, t, s, p, r, tick) in zip(table, rows, strict=True)),
        "",
        "*Consumers*: the nodes of the dataflow (services/dataflow.toml) that read the topic and the lag in ticks they read it",
        "with (at tick k the message of tick k - lag); *as it comes*: not waited for (control waits for",
        "the command sources the run paces in lockstep and takes the others as they come). The recorder",
        "and `phasmid view` read every topic.",
        "",
        "Besides the topics: the queryables `sim/world` (payload [WorldRequest](#worldrequest), answer",
        "[WorldReply](#worldreply)), `sim/urdf` (the robot's URDF text) and `status/<process>` (a JSON",
        "status object), and one liveliness token `alive/<process>` per running process.",
        "",
        "All messages are JSON (msgspec). Decoding validates every field: types, the ranges and lengths",
        "below, the enumerations, and unknown fields are errors. `tick` and `stamp` (simulated seconds)",
        "say which control tick a message belongs to.",
        "",
        "## Messages",
        "",
    ]
    queue: list[type] = [*dict.fromkeys(t.type for t in table), *EXTRA_MESSAGES]
    done: list[type] = []
    nested: list[type] = []
    for struct in queue:
        text, used = struct_section(struct)
        out.append(text)
        done.append(struct)
        nested += [s for s in used if s not in nested]
    out += ["## Types used inside messages", ""]
    while nested:
        struct = nested.pop(0)
        if struct in done:
            continue
        text, used = struct_section(struct)
        out.append(text)
        done.append(struct)
        nested += [s for s in used if s not in done and s not in nested]
    return "\n".join(out).rstrip("\n") + "\n"


NODES_BEGIN = "<!-- nodes: generated by scripts/gen_topics_doc.py from services/dataflow.toml; do not edit -->"
NODES_END = "<!-- end of nodes -->"


def _reads(n: Node) -> str:
    parts = []
    paced = {c.topic for c in n.consumes if c.paced}
    for c in n.consumes:
        if c.implicit or (c.lag is None and c.topic in paced):
            continue  # the run's clock a node without inputs steps by; a paced input's other sources
        lag = "as it comes" if c.lag is None else f"lag {c.lag}"
        extra = [x for x in ("others' legs" if c.legs == "others" else "", "if unpaced" if c.unless_paced else "",
                             "on some ticks" if c.conditional else "",
                             "from the paced sources, the others as they come" if c.paced else "") if x]
        parts.append(f"`{c.topic}` ({', '.join([lag, *extra])})")
    return ", ".join(parts) or "— (a step per tick of the run's clock)"


def render_nodes_table() -> str:
    """The nodes table of docs/architecture.md, markers included: one row per node of the dataflow."""
    rows = [NODES_BEGIN, "", "| node | module | what it is | reads | publishes | runs |", "|---|---|---|---|---|---|"]
    for n in dataflow.active().nodes:
        runs = ", ".join(x for x in ("its own loop, alone in a process" if n.own_loop else "a step per tick",
                                     "owns simulated time" if n.clock else "", "per leg or all six" if n.per_leg else "",
                                     "walking robot" if n.walking else "") if x)
        module = n.module.removeprefix("phasmid.").replace(".", "/")
        publishes = ", ".join(f"`{p}`" for p in n.publishes) or "—"
        rows.append(f"| {n.name} | `{module}` | {n.description} | {_reads(n)} | {publishes} | {runs} |")
    return "\n".join([*rows, "", NODES_END])


def with_nodes_table(doc: str) -> str:
    """``doc`` with its nodes table (between the markers) replaced by the current one."""
    start, end = doc.index(NODES_BEGIN), doc.index(NODES_END) + len(NODES_END)
    return doc[:start] + render_nodes_table() + doc[end:]


def register(sub: Any) -> None:
    """The ``topics`` command and its options."""
    tp = command(sub, "topics", cmd_topics, "list the topics: key, message type, schema, publisher")
    tp.add_argument("keyexpr", nargs="?", help="only the topics this key expression matches, e.g. 'sim/*' or "
                    "phasmid/lauron/sim/pose (relative to phasmid/<robot>/ unless it starts with phasmid/)")
    tp.add_argument("--schema", action="store_true", help="print the JSON Schemas instead (one object, key -> schema)")


def cmd_topics(cfg: Config, a: argparse.Namespace) -> int:
    """The topic table (or schemas) of the run's dataflow for the configured robot."""
    return topics_command(a.keyexpr, cfg.bus.robot, a.schema)
