"""A Foxglove WebSocket client for the tests, written against the published protocol with the
``websockets`` package: what the Foxglove app does on connect. It offers both names the protocol
has had (``foxglove.sdk.v1``, which foxglove-sdk 0.30 requires, and ``foxglove.websocket.v1``).

Text frames are JSON control messages (``serverInfo``, ``advertise``, ``unadvertise``, ...);
binary frames from the server start with an opcode byte, 0x01 being message data:
``u32 subscription id | u64 log time (ns) | payload`` (little endian).
"""

from __future__ import annotations

import asyncio
import json
import struct
import time
from dataclasses import dataclass, field
from typing import Any

import websockets

SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]
MESSAGE_DATA = 0x01


@dataclass
class Received:
    """What a session with the server saw."""

    server_info: dict[str, Any] = field(default_factory=dict)
    channels: dict[int, dict[str, Any]] = field(default_factory=dict)  # id -> advertised channel
    messages: dict[str, list[tuple[int, bytes]]] = field(default_factory=dict)  # topic -> (log time, payload)


async def _session(url: str, wanted: set[str], per_topic: int, timeout: float) -> Received:
    got = Received()
    subscribed: dict[int, str] = {}  # subscription id -> topic
    deadline = time.monotonic() + timeout
    async with websockets.connect(url, subprotocols=SUBPROTOCOLS, max_size=None, proxy=None, open_timeout=timeout) as ws:
        while time.monotonic() < deadline:
            if wanted and all(len(got.messages.get(t, [])) >= per_topic for t in wanted):
                break
            try:
                frame = await asyncio.wait_for(ws.recv(), timeout=max(0.05, deadline - time.monotonic()))
            except TimeoutError:
                break
            if isinstance(frame, str):
                msg = json.loads(frame)
                if msg.get("op") == "serverInfo":
                    got.server_info = msg
                elif msg.get("op") == "advertise":
                    subs = []
                    for ch in msg["channels"]:
                        got.channels[ch["id"]] = ch
                        if ch["topic"] in wanted and ch["topic"] not in subscribed.values():
                            sid = len(subscribed) + 1
                            subscribed[sid] = ch["topic"]
                            subs.append({"id": sid, "channelId": ch["id"]})
                    if subs:
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                elif msg.get("op") == "unadvertise":
                    for cid in msg.get("channelIds", []):
                        got.channels.pop(cid, None)
            elif frame and frame[0] == MESSAGE_DATA:
                sid, log_time = struct.unpack_from("<IQ", frame, 1)
                topic = subscribed.get(sid)
                if topic is not None:
                    got.messages.setdefault(topic, []).append((log_time, bytes(frame[13:])))
    return got


def watch(url: str, topics: set[str], per_topic: int = 3, timeout: float = 10.0) -> Received:
    """Connect, subscribe to ``topics`` as they are advertised, and collect until each has
    ``per_topic`` messages or ``timeout`` passes."""
    return asyncio.run(_session(url, topics, per_topic, timeout))
