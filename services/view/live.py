"""The view's own loop: a Foxglove WebSocket server showing one robot live, in 3D (docs/recording-and-evaluation.md).

Consumes ``phasmid/<robot>/**`` (never a lockstep participant: it cannot slow the loop down, and
misses nothing it is fast enough for); publishes nothing on the bus but its log events. Every
key becomes a Foxglove channel; ``viz/*`` (transforms, robot, world, joints, log) is derived as
in recordings (``bridge.py``). Prints the ``ws://`` address and the Foxglove app link.
"""

from __future__ import annotations

import sys
import threading
import time

import zenoh

from phasmid.shared.runtime.bundle import Unpacker
from phasmid.shared.runtime.run_identity import foreign_run
from phasmid.shared.runtime.service import Service
from phasmid.shared.runtime.tick_horizon import horizon_of
from phasmid.shared.world import robot as R

from .bridge import Bridge, ChannelLike

# Samples zenoh may queue for us (~1 s of a walking run at full speed). A ring, not a FIFO: a
# view that falls behind drops its oldest samples instead of blocking zenoh (and, with the
# publishers' blocking congestion control, the run).
RING_CAPACITY = 50_000
DRAIN_BATCH = 2_000
POLL_INTERVAL = 0.005  # s to sleep when the queue is empty
RESEND_EVERY = 2.0  # s between re-sends of the robot's and the world's scenes (for clients that join late)
URDF_QUERY_EVERY = 1.0  # s between attempts to fetch the sim's URDF (this installation's is used meanwhile)


def make_foxglove_channel(topic: str, schema_name: str, schema: bytes) -> ChannelLike:
    """A JSON channel on the Foxglove server with the recorder's schema for this topic."""
    import foxglove

    if not schema_name:
        return foxglove.Channel(topic, message_encoding="json")
    return foxglove.Channel(topic, message_encoding="json",
                            schema=foxglove.Schema(name=schema_name, encoding="jsonschema", data=schema))


def run(svc: Service, host: str, port: int) -> int:
    """Serve until stopped."""
    import foxglove

    try:
        server = foxglove.start_server(name=f"phasmid {svc.config.bus.robot}", host=host, port=port)
    except Exception as e:  # the SDK raises its own error types (port taken, bad address)
        svc.log("error", "view_port", f"cannot serve Foxglove on {host}:{port}: {e}")
        print(f"phasmid view: cannot serve on {host}:{port}: {e}", file=sys.stderr)
        return 2
    bridge = Bridge(svc.config.bus.robot, R.urdf(), make_foxglove_channel, svc.config.bus.max_payload,
                    on_reject=svc.reject, horizon=horizon_of(svc.config))  # logged, rate-limited per key
    sub = svc.raw_subscribe(svc.keys.all, zenoh.handlers.RingChannel(RING_CAPACITY))
    unpacker = Unpacker(svc.keys, svc.config.bus.max_payload)
    urdf: dict[str, bytes | None] = {}  # the sim's, once it answers (it may start after the view)
    threading.Thread(target=lambda: urdf.update(urdf=svc.first_answer(svc.keys.key("sim/urdf"), URDF_QUERY_EVERY)),
                     daemon=True).start()
    url = f"ws://{host}:{server.port}"
    print(f"view: Foxglove WebSocket on {url}; open {server.app_url() or url} (or Foxglove > Open connection > {url})",
          flush=True)
    svc.status.update(url=url, port=server.port)
    svc.announce()
    svc.log("info", "view", f"serving {svc.keys.all} on {url}")
    last_resend = 0.0
    urdf_used = False
    try:
        while not svc.stopping:
            svc.beat()
            got = 0
            while got < DRAIN_BATCH and (sample := sub.try_recv()) is not None:
                got += 1
                if (foreign := foreign_run(sample, svc.config.run.id)) is not None:
                    svc.reject(str(sample.key_expr), foreign)
                    continue
                now_ns = time.time_ns()
                for key, data in unpacker.expand(str(sample.key_expr), sample.payload.to_bytes(), svc.reject):
                    bridge.offer(key, data, now_ns)  # a bundle's items one by one
            if not urdf_used and urdf.get("urdf"):
                try:
                    bridge.set_urdf(urdf["urdf"].decode(), time.time_ns())  # type: ignore[union-attr]
                except (ValueError, UnicodeDecodeError) as e:
                    svc.log("warning", "urdf_unreadable", f"the sim's URDF cannot be drawn ({e}); using this installation's")
                urdf_used = True
            now = time.monotonic()
            if now - last_resend >= RESEND_EVERY:
                bridge.resend_static(time.time_ns())
                last_resend = now
                svc.status.update(forwarded=bridge.counts.forwarded, derived=bridge.counts.derived,
                                  channels=bridge.counts.channels)
            if not got:
                time.sleep(POLL_INTERVAL)
    finally:
        server.stop()
    return 0
