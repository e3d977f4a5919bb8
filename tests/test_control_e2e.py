"""The control interface through real processes: priorities, hand-back, garbage, deadman."""

from __future__ import annotations

import time

import msgspec
import pytest
from bus_client import BusClient

from phasmid.shared.schema import messages as m

pytestmark = pytest.mark.e2e


def _drives(bus: BusClient) -> list[m.Drive]:
    with bus.cond:
        return [msgspec.json.decode(b, type=m.Drive) for b in bus.samples.get("control/drive", [])]


def _wait_source(bus: BusClient, source: str, direction: str, timeout: float = 15.0) -> m.Drive:
    assert bus.wait_for(lambda: bool(_drives(bus)) and (_drives(bus)[-1].source, _drives(bus)[-1].direction)
                        == (source, direction), timeout), f"no {source}/{direction}; last {_drives(bus)[-1:]}"
    return _drives(bus)[-1]


def test_priority_override_hand_back_garbage_and_deadman(procs):
    over = ("time.mode=realtime", "sim.camera.enabled=false")
    procs.start("control", "phasmid.services", "--nodes", "control", overrides=over)
    procs.start("legs-motor", "phasmid.services", "--nodes", "sweep", "--hold", overrides=over)
    procs.start("sim", "phasmid.services", "--nodes", "sim", overrides=over)
    procs.wait_alive("control", "sim", "legs-motor")
    bus = BusClient(procs.config())
    try:
        assert _wait_source(bus, "none", "stop").direction == "stop"
        bus.put("control/cmd/braitenberg", m.ControlCommand(direction="left", hold=30.0))
        _wait_source(bus, "braitenberg", "left")
        bus.put("control/cmd/cli", m.ControlCommand(direction="forward", pattern="cruse", hold=1.5))
        d = _wait_source(bus, "cli", "forward")  # the person outranks the vehicle
        assert d.pattern == "cruse"
        # a source sending garbage is reported and ignored; the others are not affected
        for bad in (b'{"direction": "sideways"}', b'{"direction": "left", "turbo": 1}', b"not json", b'{"speed": "fast"}'):
            bus.put("control/cmd/gamepad", bad)
        assert bus.wait_for(lambda: sum(e.event == "rejected_input" for e in bus.logs("control")) >= 4)
        events = [e for e in bus.logs("control") if e.event == "rejected_input"]
        assert all("control/cmd/gamepad" in e.key for e in events)
        assert any(e.path == "$.direction" and "sideways" in e.value for e in events)
        assert _drives(bus)[-1].source == "cli"
        # cli silent for longer than its hold: control hands back to the vehicle
        d = _wait_source(bus, "braitenberg", "left", timeout=10)
        assert d.pattern == "cruse"  # the pattern chosen last sticks
        bus.put("control/cmd/braitenberg", m.ControlCommand(direction="left", hold=0.5))
        t0 = time.monotonic()
        _wait_source(bus, "none", "stop", timeout=10)  # every source silent: the deadman stops the robot
        assert time.monotonic() - t0 < 5
        # a day-long hold is cut to what the source may hold, and said
        bus.put("control/cmd/gamepad", m.ControlCommand(direction="forward", hold=86400.0))
        _wait_source(bus, "gamepad", "forward")
        assert bus.wait_for(lambda: any(e.event == "hold_cut" for e in bus.logs("control")))
        cut = next(e for e in bus.logs("control") if e.event == "hold_cut")
        assert "gamepad asked to hold its command 86400 s; cut to 60 s" in cut.message
        assert procs.procs["control"].poll() is None
    finally:
        bus.close()
