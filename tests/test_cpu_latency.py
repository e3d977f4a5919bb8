"""The launcher's CPU wake-up latency request (PM QoS through /dev/cpu_dma_latency)."""

from __future__ import annotations

import struct
from pathlib import Path

from phasmid.cli.orchestration.cpu_latency import CpuLatencyHold


def test_hold_writes_the_requested_latency_and_releases(tmp_path: Path) -> None:
    device = tmp_path / "cpu_dma_latency"
    device.write_bytes(b"")
    hold = CpuLatencyHold(0, device=device)
    assert hold.held and "held at 0" in hold.status
    assert struct.unpack("i", device.read_bytes()) == (0,)
    hold.release()
    assert not hold.held
    hold.release()  # twice is harmless


def test_missing_device_is_reported_not_raised(tmp_path: Path) -> None:
    with CpuLatencyHold(0, device=tmp_path / "absent") as hold:
        assert not hold.held
        assert "cannot open" in hold.status and "absent" in hold.status


def test_negative_latency_leaves_the_host_alone(tmp_path: Path) -> None:
    device = tmp_path / "cpu_dma_latency"
    device.write_bytes(b"")
    hold = CpuLatencyHold(-1, device=device)
    assert not hold.held and "not requested" in hold.status
    assert device.read_bytes() == b""
