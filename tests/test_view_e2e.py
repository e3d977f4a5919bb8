"""``phasmid view``: a real Foxglove WebSocket client (tests/foxglove_client.py) connects to the live
view of a running ``phasmid up`` (started with ``--view``, and once more on its own beside it),
subscribes to the transforms, pose and camera channels and decodes what comes against the
advertised schemas; bad input on the bus does not stop it."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import jsonschema
import pytest
from bus_client import BusClient
from conftest import free_port, phasmid_up, stop_up
from foxglove_client import watch
from foxglove_schemas import descriptor, problems

from phasmid.shared.settings.config import build_config

pytestmark = pytest.mark.e2e

P = "phasmid/lauron/"
WANTED = {P + "viz/transforms", P + "sim/pose", P + "sim/camera", P + "viz/robot"}
WITHIN = 10.0  # s for every subscribed channel to deliver (the acceptance)


def check_session(url: str, wanted: set[str] = WANTED) -> None:
    got = watch(url, wanted, per_topic=2, timeout=WITHIN)
    by_topic = {c["topic"]: c for c in got.channels.values()}
    assert by_topic[P + "viz/transforms"]["schemaName"] == "foxglove.FrameTransforms"
    assert by_topic[P + "sim/pose"]["schemaName"] == "foxglove.PoseInFrame"
    assert by_topic[P + "sim/camera"]["schemaName"] == "foxglove.RawImage"
    for topic in wanted:
        msgs = got.messages.get(topic, [])
        assert len(msgs) >= 2, f"{topic}: {len(msgs)} messages in {WITHIN} s"
        ch = by_topic[topic]
        assert ch["encoding"] == "json" and ch["schemaEncoding"] == "jsonschema"
        schema = json.loads(ch["schema"])
        for _log_time, payload in msgs:
            jsonschema.validate(json.loads(payload), schema)
    for _log_time, payload in got.messages[P + "viz/transforms"]:
        msg = json.loads(payload)
        assert problems(msg, descriptor("foxglove.FrameTransforms")) == []
        assert len(msg["transforms"]) >= 28  # world->base, 26 joints, the camera


def test_a_foxglove_client_gets_transforms_pose_and_camera_from_up_view_and_from_view_alone(tmp_path):
    port, view_port, alone_port = free_port(), free_port(), free_port()
    up, banner = phasmid_up(tmp_path, port, "--view", "--view-port", str(view_port), "--no-record",
                            "--set", "sim.camera.enabled=true")
    alone = None
    bus = None
    try:
        assert f"ws://127.0.0.1:{view_port}" in banner  # the URL is on up's own output
        check_session(f"ws://127.0.0.1:{view_port}")

        bus = BusClient(build_config(overrides=[f'bus.connect=["tcp/127.0.0.1:{port}"]']))
        bus.put("sim/joints", b'{"tick": "not a tick"')  # malformed: the views log it and go on

        alone = subprocess.Popen([sys.executable, "-m", "phasmid.cli.main", "view", "--port", str(alone_port),
                                  "--router", f"tcp/127.0.0.1:{port}"],
                                 stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        deadline = time.monotonic() + 30
        printed = []
        while time.monotonic() < deadline:
            line = alone.stdout.readline()
            printed.append(line)
            if f"Foxglove WebSocket on ws://127.0.0.1:{alone_port}" in line or not line:
                break
        assert f"ws://127.0.0.1:{alone_port}" in "".join(printed), "".join(printed)
        check_session(f"ws://127.0.0.1:{alone_port}")
        check_session(f"ws://127.0.0.1:{view_port}", {P + "viz/transforms"})  # still serving after the bad input
        assert bus.wait_for(lambda: any(e.event == "rejected_input" for e in bus.logs("view")), timeout=10)
        assert alone.poll() is None and up.poll() is None
    finally:
        if alone is not None:
            alone.send_signal(signal.SIGINT)
            try:
                alone.wait(timeout=20)
            except subprocess.TimeoutExpired:
                alone.kill()
        out = stop_up(up, bus)
    assert "Traceback" not in out
    assert "Traceback" not in (tmp_path / "run" / "logs" / "view.log").read_text()
