"""Does every process hear every other? A router and N processes started side by side, as a run
starts its services, each publishing to every other for a few seconds.

    .venv/bin/python benchmarks/bus_pairs.py --mode peer --processes 7 --rounds 60

The exchange starts when every process has subscribed; a pair counts as deaf when a process
heard nothing from another in the last second of it. It prints each round with a deaf pair and
the count at the end: not a timing, a count. docs/deployment.md (Bus modes) says what it found
and why a run's own bus is in client mode.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import random
import time

from phasmid.cli.orchestration.launcher import free_port
from phasmid.shared.runtime.bus import open_session
from phasmid.shared.settings.config import BusConfig

EXCHANGE_S = 6.0  # how long every process publishes to every other
RECENT_S = 1.0  # ...and the window at its end in which each must have heard each
SEND_EVERY_S = 0.05


def member(index: int, count: int, bus: BusConfig, results: mp.Queue, ready: mp.Barrier, done: mp.Event,
           seed: int) -> None:
    """One process: open a session at a random moment, subscribe to its own key at another,
    then (once every member has subscribed) publish to every other's key and report whom it
    heard lately."""
    rng = random.Random(seed)
    time.sleep(rng.random() * 0.5)  # the launcher's processes come up over about a second
    session = open_session(bus)
    time.sleep(rng.random() * 0.5)
    heard: dict[int, float] = {}
    session.declare_subscriber(f"pairs/{index}", lambda s: heard.__setitem__(int(s.payload.to_bytes()), time.time()))
    publishers = {j: session.declare_publisher(f"pairs/{j}") for j in range(count) if j != index}
    ready.wait(60)  # all exchange over the same seconds, however unevenly they started
    start = time.time()
    while time.time() - start < EXCHANGE_S:
        for p in publishers.values():
            p.put(str(index))
        time.sleep(SEND_EVERY_S)
    now = time.time()
    results.put((index, sorted(j for j, t in heard.items() if now - t < RECENT_S)))
    done.wait(30)  # keep the session until every member has reported
    session.close()


def one_round(count: int, mode: str, seed: int) -> list[tuple[int, int]]:
    """The deaf pairs (listener, sender) of one start of a router and ``count`` processes."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = open_session(BusConfig(connect=[endpoint]), mode="router")
    bus = BusConfig(connect=[endpoint], mode=mode)  # type: ignore[arg-type]
    results: mp.Queue = mp.Queue()
    ready = mp.Barrier(count)
    done = mp.Event()
    procs = [mp.Process(target=member, args=(i, count, bus, results, ready, done, seed * 1000 + i))
             for i in range(count)]
    for p in procs:
        p.start()
    reports = [results.get(timeout=60) for _ in procs]
    done.set()
    for p in procs:
        p.join()
    router.close()
    return [(i, j) for i, got in reports for j in range(count) if j != i and j not in got]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--mode", choices=("peer", "client"), default="peer")
    ap.add_argument("--processes", type=int, default=7)
    ap.add_argument("--rounds", type=int, default=30)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    mp.set_start_method("spawn")  # a forked zenoh runtime does not work
    bad = 0
    for r in range(args.rounds):
        deaf = one_round(args.processes, args.mode, args.seed + r)
        if deaf:
            bad += 1
            print(f"round {r}: deaf (listener, sender): {deaf}", flush=True)
    print(f"{args.mode}: {bad} of {args.rounds} starts of {args.processes} processes had a deaf pair")


if __name__ == "__main__":
    main()
