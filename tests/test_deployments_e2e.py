"""A layer is a node, not necessarily a process: a packed deployment records what one process per
layer records, byte for byte, and walks, restarts and reports its nodes like it."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from bus_client import BusClient
from conftest import assert_nothing_left, body_x, command_forward, free_port, phasmid_up, pid_of, stop_up
from mcap.reader import make_reader

from phasmid.shared.recording.segments import segments_of
from phasmid.shared.schema.topics import topic_for
from phasmid.shared.settings.config import build_config

pytestmark = pytest.mark.e2e


def phasmid_run(run_dir: Path, *args: str) -> tuple[int, dict, str]:
    """``phasmid run`` on a bus of its own: (exit code, metrics.json, output)."""
    r = subprocess.run([sys.executable, "-m", "phasmid.cli.main", "run", *args, "--run-dir", str(run_dir)],
                       capture_output=True, text=True, timeout=900)
    metrics = run_dir / "metrics.json"
    return r.returncode, json.loads(metrics.read_text()) if metrics.exists() else {}, r.stdout + r.stderr


def per_tick_payloads(run_dir: Path) -> dict[str, list[bytes]]:
    """Every message of the per-tick channels (and the lockstep outputs of some ticks: camera
    frames, command sources) in the order recorded, read with the mcap library's own reader."""
    out: dict[str, list[bytes]] = {}
    for path in segments_of(run_dir / "run.mcap"):
        with open(path, "rb") as f:
            for _schema, channel, message in make_reader(f).iter_messages(log_time_order=False):
                t = topic_for(channel.topic.split("/", 2)[2])
                if t is not None and t.one_per_tick and not t.derived:
                    out.setdefault(channel.topic, []).append(message.data)
    return out


CASES = {
    "forward": ("forward", "--seed", "3", "--duration", "10", "--set", "sim.camera.enabled=false"),
    "cruse-split-legs": ("forward", "--seed", "3", "--pattern", "cruse", "--split-legs", "--duration", "8",
                         "--set", "sim.camera.enabled=false"),
    "braitenberg": ("braitenberg", "--duration", "8"),
}


@pytest.mark.parametrize("case", CASES)
def test_a_packed_run_records_the_same_verdict_and_payloads_as_one_process_per_layer(tmp_path, case):
    args = CASES[case]
    rc_layers, layers, out_layers = phasmid_run(tmp_path / "layers", *args)
    rc_packed, packed, out_packed = phasmid_run(tmp_path / "packed", *args, "--deployment", "packed")
    assert layers and packed, out_layers + out_packed
    assert (layers["deployment"], packed["deployment"]) == ("layers", "packed")
    assert (rc_layers, layers["pass"]) == (rc_packed, packed["pass"])
    assert [r["value"] for r in layers["criteria"]] == [r["value"] for r in packed["criteria"]]
    a, b = per_tick_payloads(tmp_path / "layers"), per_tick_payloads(tmp_path / "packed")
    assert sorted(a) == sorted(b)
    assert len(a["phasmid/lauron/sim/joints"]) > 700
    differ = [k for k in a if a[k] != b[k]]
    assert differ == [], f"channels that differ: {differ}"
    # the packed run had fewer processes: the brain in one
    logs = {p.stem for p in (tmp_path / "packed" / "logs").glob("*.log")}
    assert "brain" in logs and "legs-motor" not in logs and "patterns" not in logs


def test_up_packed_walks_lists_its_nodes_and_a_killed_brain_is_restarted(tmp_path):
    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    up, banner = phasmid_up(tmp_path, port, "--deployment", "packed")
    assert "ground, legs-local, legs-motor, patterns, control" in banner  # the launcher's table: the brain's nodes
    bus = BusClient(build_config(overrides=[f'bus.connect=["{ep}"]']))
    try:
        status = subprocess.run([sys.executable, "-m", "phasmid.cli.main", "status", "--router", ep],
                                capture_output=True, text=True, timeout=30).stdout
        brain = next(line for line in status.splitlines() if line.startswith("brain "))
        assert "nodes: ground, legs-local, legs-motor, patterns, control" in brain, status


        assert bus.wait_for(lambda: bus.count("sim/pose") > 10, timeout=30)
        x0 = body_x(bus)
        command_forward(ep, 10)
        time.sleep(4.0)
        assert body_x(bus) - x0 > 0.1, f"walked {body_x(bus) - x0:.3f} m"
        os.kill(pid_of("brain", ep), signal.SIGKILL)
        assert bus.wait_for(lambda: any(e.event == "restart" and e.value == "brain" for e in bus.logs("launcher")),
                            timeout=30)
        before = bus.count("legs/0/command")
        assert bus.wait_for(lambda: bus.count("legs/0/command") > before + 100, timeout=60)
        x1 = body_x(bus)
        command_forward(ep, 6)
        time.sleep(4.0)
        assert body_x(bus) - x1 > 0.1, f"walked {body_x(bus) - x1:.3f} m after the restart"
        assert up.poll() is None
    finally:
        stop_up(up, bus)
    assert_nothing_left(port)
