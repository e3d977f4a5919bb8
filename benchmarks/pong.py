"""Echo process for the latency benchmark: republishes every ping on the pong key."""

from __future__ import annotations

import sys

from phasmid.shared.runtime.process_args import parse_service_args
from phasmid.shared.runtime.service import Service


def main() -> int:
    cfg, args = parse_service_args("pong", sys.argv[1:])
    with Service(args.name, cfg) as svc:
        pub = svc.session.declare_publisher(svc.keys.key("bench/pong"))
        svc.raw_subscribe(svc.keys.key("bench/ping"), lambda s: pub.put(s.payload))
        svc.announce()
        svc.stop_event.wait()
        pub.undeclare()
    return 0


if __name__ == "__main__":
    sys.exit(main())
