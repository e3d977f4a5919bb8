"""The robot in ROS 2, live: ``phasmid up --ros2`` seen from zenoh-ros2-sdk (tests/ros2_side.py) on
the same router, and nothing of ROS 2 on the bus without it (docs/ros2.md)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import msgspec
import pytest
import zenoh
from bus_client import BusClient
from conftest import free_port, phasmid_up, stop_up

from phasmid.shared.schema import messages as m
from phasmid.shared.settings.config import build_config

pytestmark = pytest.mark.e2e

SIDE = Path(__file__).with_name("ros2_side.py")


def ros2_on_bus(port: int) -> tuple[list[str], list[str]]:
    """The samples on domain 0's keys for 2 s and the rmw_zenoh liveliness tokens on the bus."""
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([f"tcp/127.0.0.1:{port}"]))
    with zenoh.open(conf) as session:
        keys: list[str] = []
        sub = session.declare_subscriber("0/**", lambda s: keys.append(str(s.key_expr)))
        time.sleep(2.0)
        tokens = [str(r.ok.key_expr) for r in session.liveliness().get("@ros2_lv/**", timeout=2.0) if r.ok]
        sub.undeclare()
    return keys, tokens


def _pose_x(bus: BusClient) -> float:
    return msgspec.json.decode(bus.samples["sim/pose"][-1], type=m.BodyPose).pose.position.x


def test_ros2_lists_the_topics_reads_joints_and_clock_and_drives_the_robot_through_cmd_vel(tmp_path):
    port = free_port()
    up, _banner = phasmid_up(tmp_path, port, "--ros2", "--no-record")
    bus = None
    try:
        bus = BusClient(build_config(overrides=[f'bus.connect=["tcp/127.0.0.1:{port}"]']))
        assert bus.wait_for(lambda: bus.count("sim/pose") > 0)
        keys, tokens = ros2_on_bus(port)
        assert any(k.startswith("0/joint_states/") for k in keys), keys[:5]
        assert any("/NN/%/%/phasmid" in t for t in tokens) and any("/MS/%/%/phasmid/%cmd_vel/" in t for t in tokens)
        # the SDK's own `ros2 topic list -t`
        listed = subprocess.run([str(Path(sys.executable).with_name("zenoh-ros2")), "--router", f"127.0.0.1:{port}",
                                 "--no-daemon", "--timeout", "2", "topic", "list", "-t"], capture_output=True, text=True,
                                timeout=60, env={**os.environ, "ZENOH_CONFIG_OVERRIDE": 'mode="client"'})
        for line in ("/clock [rosgraph_msgs/msg/Clock]", "/joint_states [sensor_msgs/msg/JointState]",
                     "/tf [tf2_msgs/msg/TFMessage]", "/imu [sensor_msgs/msg/Imu]", "/cmd_vel [geometry_msgs/msg/Twist]"):
            assert line in listed.stdout.splitlines(), listed.stdout + listed.stderr
        side = subprocess.Popen([sys.executable, str(SIDE), str(port), str(tmp_path / "msgs")], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        # where the robot stands when the twists begin (the side lists and listens 3 s first)
        positions: list[tuple[float, float]] = []
        while side.poll() is None:
            if bus.count("sim/pose"):
                positions.append((time.time(), _pose_x(bus)))
            time.sleep(0.1)
        out, err = side.communicate()
        assert side.returncode == 0, err[-3000:]
        seen = json.loads(out.strip().splitlines()[-1])
        topics = seen["topics"]
        for name, msgtype in {"/clock": "rosgraph_msgs/msg/Clock", "/joint_states": "sensor_msgs/msg/JointState",
                              "/tf": "tf2_msgs/msg/TFMessage", "/imu": "sensor_msgs/msg/Imu",
                              "/odom": "nav_msgs/msg/Odometry", "/robot_description": "std_msgs/msg/String",
                              "/cmd_vel": "geometry_msgs/msg/Twist"}.items():
            assert topics.get(name) == [msgtype], (name, topics)
        assert seen["names"] == [26] and seen["finite"] and seen["joint_rate"] >= 50, seen
        assert seen["clock_count"] > 100 and seen["clock"][1] - seen["clock"][0] > 2.0, seen  # sim time advances
        before = min((p for p in positions if p[0] <= seen["cmd_began"]), key=lambda p: abs(p[0] - seen["cmd_began"]))
        during = [x for t, x in positions if seen["cmd_began"] <= t <= seen["cmd_ended"]]
        assert during[-1] - before[1] >= 0.5, (before, during[-5:])  # 10 s of 0.2 m/s walked it forward
        drives = lambda: [msgspec.json.decode(d, type=m.Drive) for d in bus.samples["control/drive"][-5:]]  # noqa: E731
        assert any(d.source == "ros2" and d.direction == "forward" for d in
                   (msgspec.json.decode(d, type=m.Drive) for d in bus.samples["control/drive"])), "ros2 never won"
        # the twists stopped: within the deadman the robot stands
        assert bus.wait_for(lambda: all(d.direction == "stop" for d in drives()), timeout=10)
    finally:
        stop_up(up, bus)


def test_without_ros2_nothing_of_ros2_is_on_the_bus(tmp_path):
    port = free_port()
    up, _banner = phasmid_up(tmp_path, port, "--no-record")
    try:
        assert ros2_on_bus(port) == ([], [])  # the check that sees the node when it is there (above)
    finally:
        stop_up(up)
