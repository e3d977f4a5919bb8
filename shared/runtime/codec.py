"""Encoding and validating decoding of messages, with rejections that say what was wrong.

A rejection names the field path (``$.q[2]``) and the offending value, so the log event a service
publishes for bad input tells the user exactly which part of which message to fix.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

import msgspec

T = TypeVar("T")

_PATH = re.compile(r" - at `(\$[^`]*)`$")
_TOKEN = re.compile(r"\.([A-Za-z_][A-Za-z0-9_\-]*)|\[(\d+)\]")
_UNKNOWN_FIELD = re.compile(r"unknown field `([^`]*)`")
VALUE_PREVIEW = 160  # characters of an offending value kept in a log event

_encoder = msgspec.json.Encoder()


def encode(msg: Any) -> bytes:
    """JSON bytes of a message (the wire format and the recorded format)."""
    return _encoder.encode(msg)


@dataclass(frozen=True)
class Rejection:
    """Why a payload was not accepted."""

    reason: str  # one line, e.g. "Expected `float`, got `str`"
    path: str = ""  # JSON path of the offending field, e.g. "$.q[2]"
    value: str = ""  # preview of the offending value

    def describe(self) -> str:
        """One line for a log event."""
        where = f" at {self.path}" if self.path else ""
        what = f" (value {self.value})" if self.value else ""
        return f"{self.reason}{where}{what}"


def _preview(value: Any) -> str:
    text = msgspec.json.encode(value).decode() if not isinstance(value, bytes | bytearray) else repr(bytes(value))
    return text if len(text) <= VALUE_PREVIEW else text[: VALUE_PREVIEW - 3] + "..."


def _value_at(data: bytes, path: str) -> Any:
    node: Any = msgspec.json.decode(data)
    for name, index in _TOKEN.findall(path[1:]):
        node = node[name] if name else node[int(index)]
    return node


def explain(data: bytes, err: Exception) -> Rejection:
    """Turn a decoding error into a Rejection: for a msgspec validation error with the path and
    the offending value; never raises."""
    text = str(err)
    if isinstance(err, msgspec.ValidationError):
        m = _PATH.search(text)
        path = m.group(1) if m else "$"
        reason = text[: m.start()] if m else text
        unknown = _UNKNOWN_FIELD.search(reason)
        try:
            node = _value_at(data, path)
            value = _preview(node[unknown.group(1)] if unknown else node)
        except Exception:  # the preview is a courtesy: nesting elsewhere may defeat it
            value = ""
        return Rejection(reason, path, value)
    preview = repr(data[:VALUE_PREVIEW]) if data else "empty payload"
    if isinstance(err, msgspec.DecodeError):
        return Rejection(f"malformed JSON: {text}", "", preview)
    if isinstance(err, RecursionError):
        return Rejection(f"nested too deeply: {text}", "", preview)
    return Rejection(f"undecodable ({type(err).__name__}): {text}", "", preview)


def decode_untyped(data: bytes, max_payload: int) -> tuple[Any, Rejection | None]:
    """Any JSON value (for keys without a declared type), or None and why it was rejected;
    never raises, whatever the payload."""
    if len(data) > max_payload:
        return None, Rejection(f"payload of {len(data)} bytes exceeds the limit of {max_payload}")
    try:
        return msgspec.json.decode(data), None
    except Exception as e:  # deep nesting raises RecursionError, not a msgspec error
        return None, explain(data, e)


class Decoder(Generic[T]):
    """A validating decoder for one message type; never raises on bad input."""

    def __init__(self, t: type[T], max_payload: int) -> None:
        self.type = t
        self.max_payload = max_payload
        self._decoder = msgspec.json.Decoder(t)

    def decode(self, data: bytes) -> tuple[T | None, Rejection | None]:
        """The message, or None and why it was rejected."""
        if len(data) > self.max_payload:
            return None, Rejection(f"payload of {len(data)} bytes exceeds the limit of {self.max_payload}")
        try:
            return self._decoder.decode(data), None
        except Exception as e:  # besides msgspec's errors, deep nesting raises RecursionError
            return None, explain(data, e)
