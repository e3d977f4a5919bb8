"""Two network namespaces joined by one veth pair: two "hosts" on one machine for real
multi-host tests. Its own addresses only (10.231.<n>.1 and .2/24, nothing routed beyond);
everything it creates is removed again, and processes left inside are killed."""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import time
from collections.abc import Iterator
from dataclasses import dataclass


@dataclass(frozen=True)
class Host:
    """One namespace: its name and its address on the link."""

    netns: str
    address: str
    device: str  # its end of the veth pair

    def command(self, *argv: str) -> list[str]:
        """``argv`` run inside this namespace."""
        return ["ip", "netns", "exec", self.netns, *argv]

    def link(self, up: bool) -> None:
        """Take this host's end of the link down or up again (a network partition)."""
        _ip("-n", self.netns, "link", "set", self.device, "up" if up else "down")


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True)


def can_make_namespaces() -> str | None:
    """None when this machine lets the tests create namespaces, else why not."""
    if shutil.which("ip") is None:
        return "no `ip` command (iproute2)"
    if os.geteuid() != 0:
        return "creating network namespaces needs root"
    name = f"phasmid-probe-{os.getpid()}"
    try:
        _ip("netns", "add", name)
    except subprocess.CalledProcessError as e:
        return f"ip netns add failed: {e.stderr.strip()}"
    _ip("netns", "del", name)
    return None


def kill_inside(netns: str) -> None:
    """SIGKILL every process still running in the namespace."""
    out = subprocess.run(["ip", "netns", "pids", netns], capture_output=True, text=True).stdout
    for pid in out.split():
        with contextlib.suppress(ProcessLookupError, ValueError):
            os.kill(int(pid), signal.SIGKILL)


@contextlib.contextmanager
def two_hosts() -> Iterator[tuple[Host, Host]]:
    """Namespaces A and B with a veth link between them (and loopback up in each)."""
    n = 1 + os.getpid() % 250  # a subnet of its own per test process
    tag = f"{os.getpid()}"
    veth_a, veth_b = f"pha{tag}"[:15], f"phb{tag}"[:15]
    a, b = Host(f"phasmid-a-{tag}", f"10.231.{n}.1", veth_a), Host(f"phasmid-b-{tag}", f"10.231.{n}.2", veth_b)
    made: list[str] = []
    try:
        for h in (a, b):
            _ip("netns", "add", h.netns)
            made.append(h.netns)
            _ip("-n", h.netns, "link", "set", "lo", "up")
        _ip("link", "add", veth_a, "netns", a.netns, "type", "veth", "peer", "name", veth_b, "netns", b.netns)
        for h, dev in ((a, veth_a), (b, veth_b)):
            _ip("-n", h.netns, "addr", "add", f"{h.address}/24", "dev", dev)
            _ip("-n", h.netns, "link", "set", dev, "up")
        yield a, b
    finally:
        for ns in made:
            kill_inside(ns)
        time.sleep(0.2)
        for ns in made:  # deleting a namespace removes its end of the veth, and so the pair
            with contextlib.suppress(subprocess.CalledProcessError):
                _ip("netns", "del", ns)


def namespaces_left() -> list[str]:
    """This test process's namespaces that still exist (should be none after ``two_hosts``)."""
    out = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
    return [line.split()[0] for line in out.splitlines() if line and line.split()[0].endswith(f"-{os.getpid()}")]
