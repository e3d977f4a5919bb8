"""``phasmid router``: a zenoh session in router mode, the rendezvous of every phasmid process.

There is no zenohd binary on the package registries here (docs/deployment.md); a Python session in router mode
does the same job for phasmid (no storage or REST plugins). Listens on ``bus.connect`` (or
``--listen``) with the admin space readable, until SIGINT/SIGTERM.
"""

from __future__ import annotations

import signal
import sys
import threading

from phasmid.shared.runtime.bus import open_session
from phasmid.shared.runtime.process_args import parse_service_args

READY_LINE = "router listening on"  # printed once its listeners are bound (the launcher waits for it)


def main(argv: list[str] | None = None) -> int:
    def extra(p):
        p.add_argument("--listen", action="append", metavar="ENDPOINT", help="endpoint(s) to listen on")

    cfg, args = parse_service_args("router", argv, extra, join_run=False)  # the run meets here
    bus = cfg.bus
    if args.listen:
        import msgspec

        bus = msgspec.structs.replace(bus, connect=args.listen)
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    with open_session(bus, mode="router"):
        print(f"{READY_LINE} {', '.join(bus.connect)}", flush=True)
        stop.wait()
    return 0


if __name__ == "__main__":
    sys.exit(main())
