"""Checks against Foxglove's own definitions: its schemas as the foxglove-sdk package ships them
(protobuf descriptors), and its message-path syntax for the layout's plot paths.

Foxglove's JSON encoding of a well-known schema uses the protobuf field names, with ``{sec, nsec}``
for times and durations and numbers for enums; ``problems`` checks a decoded JSON message
against that, field by field (unknown fields, wrong types, enum values out of range).
"""

from __future__ import annotations

import re
from functools import cache
from typing import Any

from google.protobuf import descriptor_pb2, descriptor_pool
from google.protobuf.descriptor import Descriptor, FieldDescriptor

_NUMBER = (FieldDescriptor.TYPE_DOUBLE, FieldDescriptor.TYPE_FLOAT)
_INTEGER = (FieldDescriptor.TYPE_INT32, FieldDescriptor.TYPE_INT64, FieldDescriptor.TYPE_UINT32,
            FieldDescriptor.TYPE_UINT64, FieldDescriptor.TYPE_FIXED32, FieldDescriptor.TYPE_FIXED64,
            FieldDescriptor.TYPE_SINT32, FieldDescriptor.TYPE_SINT64, FieldDescriptor.TYPE_SFIXED32,
            FieldDescriptor.TYPE_SFIXED64)
_TIME_TYPES = ("google.protobuf.Timestamp", "google.protobuf.Duration")


@cache
def descriptor(schema_name: str) -> Descriptor:
    """Foxglove's definition of a well-known schema (e.g. ``foxglove.FrameTransforms``), from the SDK."""
    import foxglove.messages as fm

    cls = getattr(fm, schema_name.removeprefix("foxglove."))
    fds = descriptor_pb2.FileDescriptorSet.FromString(cls.get_schema().data)
    pool = descriptor_pool.DescriptorPool()
    for f in fds.file:
        pool.Add(f)
    return pool.FindMessageTypeByName(schema_name)


def _value_problems(value: Any, f: FieldDescriptor, path: str) -> list[str]:
    if f.type == FieldDescriptor.TYPE_MESSAGE:
        if f.message_type.full_name in _TIME_TYPES:
            ok = isinstance(value, dict) and set(value) <= {"sec", "nsec"} and all(
                isinstance(v, int) and not isinstance(v, bool) for v in value.values())
            return [] if ok else [f"{path}: not a {{sec, nsec}} time: {value!r}"]
        if not isinstance(value, dict):
            return [f"{path}: expected an object ({f.message_type.full_name}), got {value!r}"]
        return problems(value, f.message_type, path)
    if f.type == FieldDescriptor.TYPE_ENUM:
        numbers = {v.number for v in f.enum_type.values}
        return [] if isinstance(value, int) and value in numbers else [f"{path}: {value!r} is not one of {sorted(numbers)}"]
    if f.type in _NUMBER:
        return [] if isinstance(value, int | float) and not isinstance(value, bool) else [f"{path}: not a number: {value!r}"]
    if f.type in _INTEGER:
        return [] if isinstance(value, int) and not isinstance(value, bool) else [f"{path}: not an integer: {value!r}"]
    if f.type == FieldDescriptor.TYPE_BOOL:
        return [] if isinstance(value, bool) else [f"{path}: not a boolean: {value!r}"]
    if f.type in (FieldDescriptor.TYPE_STRING, FieldDescriptor.TYPE_BYTES):  # bytes: base64 in JSON
        return [] if isinstance(value, str) else [f"{path}: not a string: {value!r}"]
    return [f"{path}: field type {f.type} not checked"]


def problems(msg: dict[str, Any], desc: Descriptor, path: str = "$") -> list[str]:
    """What in a JSON message does not match a Foxglove schema ([] when it matches)."""
    out = []
    for name, value in msg.items():
        f = desc.fields_by_name.get(name)
        if f is None:
            out.append(f"{path}.{name}: not a field of {desc.full_name}")
            continue
        repeated = f.is_repeated if hasattr(f, "is_repeated") else f.label == FieldDescriptor.LABEL_REPEATED
        if repeated:
            if not isinstance(value, list):
                out.append(f"{path}.{name}: expected a list, got {value!r}")
                continue
            for i, v in enumerate(value):
                out += _value_problems(v, f, f"{path}.{name}[{i}]")
        else:
            out += _value_problems(value, f, f"{path}.{name}")
    return out


# --- message paths -----------------------------------------------------------------------------

# Foxglove's message-path syntax: a topic (``/a/b`` or a quoted name), then ``.field`` parts,
# each followed by at most one ``[index]`` or ``[start:end]``/``[:]`` slice, then at most one
# ``{field==value}`` filter.
_TOPIC = r'(?:"(?P<quoted>[^"]+)"|(?P<plain>(?:/[A-Za-z0-9_\-]+)+))'
_PART = (r'\.(?P<field>[A-Za-z_][A-Za-z0-9_]*)(?P<sel>\[-?\d+\]|\[-?\d*:-?\d*\])?'
         r'(?P<filter>\{[A-Za-z_][A-Za-z0-9_.]*==(?:"[^"]*"|-?[\d.]+|true|false)\})?')


def parse_path(p: str) -> tuple[str, list[tuple[str, str]]]:
    """(topic, [(field, selector)]) of a message path; ValueError when it breaks the syntax."""
    m = re.match(_TOPIC, p)
    if not m:
        raise ValueError(f"{p!r}: no topic name (a /name or a quoted one)")
    topic = m.group("quoted") or m.group("plain")
    rest, parts = p[m.end():], []
    while rest:
        pm = re.match(_PART, rest)
        if not pm:
            raise ValueError(f"{p!r}: cannot read {rest!r} (one index or filter per field)")
        parts.append((pm.group("field"), (pm.group("sel") or "") + (pm.group("filter") or "")))
        rest = rest[pm.end():]
    if not parts:
        raise ValueError(f"{p!r}: no field")
    return topic, parts


def resolves(schema: dict[str, Any], parts: list[tuple[str, str]]) -> bool:
    """True when the fields exist in the JSON Schema and every selector is on an array, ending at a number."""
    node = schema
    for name, sel in parts:
        node = node.get("properties", {}).get(name)
        if node is None:
            return False
        if sel:
            if node.get("type") != "array":
                return False
            node = node.get("items", {})
            if "{" in sel and not node.get("properties", {}).get(sel.split("{")[1].split("==")[0]):
                return False
    types = node.get("type")
    types = types if isinstance(types, list) else [types]
    return bool({"number", "integer"} & set(types)) or any(
        {"number", "integer"} & {a.get("type")} for a in node.get("anyOf", []))
