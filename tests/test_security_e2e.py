"""Security through zenoh's own configuration (``--zenoh-config FILE``): user and password
authentication with an access control list that keeps one identity from commanding the robot;
access by role over mutual TLS (``phasmid secure init``, ``phasmid up --secure``); and
(tests/test_two_hosts_e2e.py) the two-host walk over TLS."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import msgspec
import pytest
import zenoh
from bus_client import BusClient
from conftest import assert_nothing_left, free_port, phasmid_up, stop_up

from phasmid.cli.orchestration.security import ROS2_CMD_VEL, SecureFolder, access_control, authority, certificate, client_config, init
from phasmid.shared.runtime.bus import zenoh_config
from phasmid.shared.schema import messages as m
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


def _client(ep: str, identity) -> BusClient:
    return BusClient(build_config(overrides=[f'bus.connect=["{ep}"]', f'bus.zenoh_config="{identity}"']))


def test_access_by_role_a_viewer_changes_nothing_a_foreign_certificate_is_refused_an_operator_walks(tmp_path):
    secure = tmp_path / "secure"
    made = subprocess.run([sys.executable, "-m", "phasmid.cli.main", "secure", "init", str(secure)],
                          capture_output=True, text=True, timeout=60)
    assert made.returncode == 0, made.stderr
    folder = SecureFolder(secure)
    port = free_port()
    ep = f"tls/127.0.0.1:{port}"
    up, banner = phasmid_up(tmp_path, port, "--secure", str(secure))  # its tcp/ endpoint becomes tls/
    assert f"on {ep}" in banner
    robot = viewer = None
    try:
        robot = _client(ep, folder.role("robot"))
        assert robot.wait_for(lambda: robot.count("sim/pose") > 20 and robot.count("legs/0/command") > 0, timeout=30)
        x0 = _x(robot)
        # the viewer sees the robot, and its status...
        viewer = _client(ep, folder.role("viewer"))
        assert viewer.wait_for(lambda: viewer.count("sim/pose") > 5, timeout=20)
        assert any(b'"process"' in r for r in viewer.query("status/sim", b""))
        # ...but a put on each key the robot consumes, and a world reset, change nothing
        tick = robot.last("sim/clock", m.SimClock).tick
        leg = robot.last("legs/0/command", m.LegCommand)
        for _ in range(20):
            viewer.put("control/cmd/cli", m.ControlCommand(direction="forward", hold=10.0))
            viewer.put("control/cmd/experiment", m.ControlCommand(direction="left", hold=10.0))
            for i in range(6):
                viewer.put(f"legs/{i}/command", msgspec.structs.replace(leg, leg=i, tick=tick + 50, q=[0.6, 0.6, 0.6]))
            viewer.put("bundle/brain/legs-motor", {"tick": tick + 50, "items": {"legs/0/command": msgspec.json.decode(
                msgspec.json.encode(msgspec.structs.replace(leg, tick=tick + 50, q=[0.6, 0.6, 0.6])))}})
            viewer.put("experiment/end", m.RunEnd(tick=tick, stamp=1.0, end_tick=tick + 1))
            time.sleep(0.1)
        assert viewer.query("sim/world", msgspec.json.encode(m.WorldRequest(op="reset")), timeout=3) == []
        time.sleep(1.0)
        assert robot.count("control/cmd/cli") == robot.count("control/cmd/experiment") == 0
        assert not robot.count("bundle/brain/legs-motor") and not robot.count("experiment/end")
        assert abs(_x(robot) - x0) < 0.02, "the robot moved on the viewer's messages"
        assert up.poll() is None
        # a client whose certificate another authority signed never gets on the bus
        other = tmp_path / "other"
        other.mkdir()
        authority(other, common_name="another CA")
        certificate(other, "operator", "operator")
        foreign = client_config(other, "operator")
        foreign["transport"]["link"]["tls"]["root_ca_certificate"] = str(secure / "ca.pem")
        (other / "operator.json5").write_text(json.dumps(foreign))
        refused = subprocess.Popen([sys.executable, "-m", "phasmid.cli.main", "cmd", "forward", "--hold", "10",
                                    "--router", ep, "--zenoh-config", str(other / "operator.json5")],
                                   stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        try:
            out, _ = refused.communicate(timeout=15)
        except subprocess.TimeoutExpired:
            refused.kill()
            out, _ = refused.communicate()
        assert "no router answered" in out, out
        assert robot.count("control/cmd/cli") == 0 and abs(_x(robot) - x0) < 0.02
        # the operator walks the robot
        subprocess.run([sys.executable, "-m", "phasmid.cli.main", "cmd", "forward", "--hold", "8", "--router", ep,
                        "--zenoh-config", str(folder.role("operator"))], check=True, timeout=30, capture_output=True)
        assert robot.wait_for(lambda: robot.count("control/cmd/cli") > 0, timeout=10)
        time.sleep(5.0)
        assert _x(robot) - x0 > 0.1, "the operator's command did not walk the robot"
    finally:
        if viewer is not None:
            viewer.close()
        stop_up(up, robot)
    assert_nothing_left(port)


def test_the_role_table_denies_by_default_and_binds_commands_to_the_operator():
    acl = access_control()
    assert acl["default_permission"] == "deny" and all(r["permission"] == "allow" for r in acl["rules"])
    grants = {(p["subjects"][0], k, m_, r["flows"][0]) for p in acl["policies"] for r in acl["rules"]
              if r["id"] in p["rules"] for k in r["key_exprs"] for m_ in r["messages"]}
    puts = {(who, k) for who, k, msg, flow in grants if msg == "put" and flow == "ingress"}
    assert ("viewer", "phasmid/**") not in puts and not [p for p in puts if p[0] == "viewer"]
    assert {k for who, k in puts if who == "operator"} == {"phasmid/*/control/cmd/cli", "phasmid/*/control/cmd/gamepad",
                                                          *ROS2_CMD_VEL}
    # /cmd_vel, as rmw_zenoh keys it, is the operator's alone: a ROS 2 viewer sees the graph, never drives
    cmd_vel = "0/cmd_vel/geometry_msgs::msg::dds_::Twist_/RIHS01_9c45"
    assert any(zenoh.KeyExpr(k).intersects(cmd_vel) for who, k in puts if who == "operator")
    assert not any(zenoh.KeyExpr(k).intersects(cmd_vel) for who, k in puts if who != "operator" and who != "robot")
    assert ("viewer", "@ros2_lv/**", "liveliness_query", "ingress") in grants
    queries = {k for who, k, msg, flow in grants if who == "viewer" and msg == "query"}
    assert "phasmid/*/sim/world" not in queries and "phasmid/*/status/**" in queries


def test_a_peer_on_a_tls_bus_never_listens_in_plaintext(tmp_path):
    secure = SecureFolder(tmp_path)
    init(tmp_path, ["127.0.0.1"])
    for identity, expected in ((secure.role("robot"), []), (secure.router, ["tls/0.0.0.0:0"])):
        bus = build_config(overrides=['bus.mode="peer"', 'bus.connect=["tls/10.0.0.1:7447"]',
                                      f'bus.zenoh_config="{identity}"']).bus
        assert json.loads(zenoh_config(bus).get_json("listen/endpoints")) == expected
