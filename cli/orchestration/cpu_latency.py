"""Hold the CPUs' wake-up latency low while phasmid runs (Linux PM QoS, ``/dev/cpu_dma_latency``).

Why: a lockstep tick hands data from process to process about fifteen times, and each hand-over
wakes a waiting thread, often on the other core. Where an idle core halts (virtual machines with
the cpuidle ``haltpoll`` driver and polling off, like this project's 2-core VM), waking it costs
an interrupt through the hypervisor: a pipe round trip between two processes pinned to different
cores can take several times longer and more CPU without this request than with it, and the
walking loop with it; where idle cores do not halt, it changes little (``make bench`` measures
both on the machine at hand: ``wakeup`` and ``walking_loop_latency_hold`` in docs/performance.md).

The request is the kernel's standard interface for this (``cyclictest`` and tuned's
latency-performance profile use it): it lasts while the file stays open and ends with the
process that holds it, so nothing on the host is changed for good. The price is power: idle
cores poll instead of sleeping while phasmid runs. It needs write access to the device (root, or
a udev rule); without it phasmid runs as before and says so once.
"""

from __future__ import annotations

import os
import struct
from pathlib import Path

DEVICE = Path("/dev/cpu_dma_latency")


class CpuLatencyHold:
    """A held PM QoS request for at most ``latency_us`` µs of CPU wake-up latency (None: not held)."""

    def __init__(self, latency_us: int | None, device: Path = DEVICE) -> None:
        self.fd: int | None = None
        self.status = "not requested (run.cpu_latency_us < 0)"
        if latency_us is None or latency_us < 0:
            return
        try:
            fd = os.open(device, os.O_WRONLY)
        except OSError as e:
            self.status = f"not held: cannot open {device} ({e.strerror}); idle cores may wake slowly"
            return
        try:
            os.write(fd, struct.pack("i", latency_us))
        except OSError as e:
            os.close(fd)
            self.status = f"not held: writing {device} failed ({e.strerror})"
            return
        self.fd = fd
        self.status = f"held at {latency_us} µs ({device})"

    @property
    def held(self) -> bool:
        """Whether the request is in force."""
        return self.fd is not None

    def release(self) -> None:
        """Drop the request (closing the file ends it)."""
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None

    def __enter__(self) -> CpuLatencyHold:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()
