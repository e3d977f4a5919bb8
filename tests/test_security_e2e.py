"""Security through zenoh's own configuration (``--zenoh-config FILE``): user and password
authentication with an access control list that keeps one identity from commanding the robot,
and (tests/test_two_hosts_e2e.py) the two-host walk over TLS."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import pytest
from bus_client import BusClient
from conftest import assert_nothing_left, free_port, phasmid_up, stop_up

from phasmid.shared.settings.config import build_config

pytestmark = pytest.mark.e2e

# docs/deployment.md (security) shows this file: everyone may do everything, except that the
# identity "viewer" may not put on any robot's command keys.
ROBOT = """{{
  transport: {{ auth: {{ usrpwd: {{ user: "robot", password: "robot-secret", dictionary_file: "{users}" }} }} }},
  access_control: {{
    enabled: true,
    default_permission: "allow",
    rules: [{{ id: "no-commands", permission: "deny", flows: ["ingress"], messages: ["put"],
               key_exprs: ["phasmid/*/control/cmd/**"] }}],
    subjects: [{{ id: "viewers", usernames: ["viewer"] }}],
    policies: [{{ rules: ["no-commands"], subjects: ["viewers"] }}],
  }},
}}
"""
USERS = "robot:robot-secret\noperator:operator-secret\nviewer:viewer-secret\n"
IDENTITY = '{{ transport: {{ auth: {{ usrpwd: {{ user: "{user}", password: "{user}-secret" }} }} }} }}\n'


def _x(bus: BusClient) -> float:
    from phasmid.shared.schema import messages as m

    return bus.last("sim/pose", m.BodyPose).pose.position.x


def _command(ep: str, identity, seconds: float) -> None:
    p = subprocess.Popen([sys.executable, "-m", "phasmid.cli.main", "cmd", "forward", "--router", ep,
                          "--zenoh-config", str(identity)], stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    time.sleep(seconds)
    p.send_signal(signal.SIGINT)
    p.wait(timeout=10)


def test_an_identity_the_access_list_denies_cannot_command_the_robot_and_an_allowed_one_can(tmp_path):
    (tmp_path / "users.txt").write_text(USERS)
    robot = tmp_path / "robot.json5"
    robot.write_text(ROBOT.format(users=tmp_path / "users.txt"))
    viewer, operator = tmp_path / "viewer.json5", tmp_path / "operator.json5"
    viewer.write_text(IDENTITY.format(user="viewer"))
    operator.write_text(IDENTITY.format(user="operator"))
    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    up, _ = phasmid_up(tmp_path, port, "--zenoh-config", str(robot))
    bus = None
    try:
        bus = BusClient(build_config(overrides=[f'bus.connect=["{ep}"]', f'bus.zenoh_config="{robot}"']))
        assert bus.wait_for(lambda: bus.count("sim/pose") > 20, timeout=30)
        x0 = _x(bus)
        _command(ep, viewer, 6.0)
        assert bus.count("control/cmd/cli") == 0, "the router passed the viewer's commands on"
        assert abs(_x(bus) - x0) < 0.02, "the robot moved on the viewer's command"
        x1 = _x(bus)
        _command(ep, operator, 8.0)
        assert bus.count("control/cmd/cli") > 0
        assert _x(bus) - x1 > 0.1, "the operator's command did not walk the robot"
    finally:
        stop_up(up, bus)
    assert_nothing_left(port)
