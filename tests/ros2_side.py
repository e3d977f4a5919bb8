"""The ROS 2 side of tests/test_ros2_e2e.py, in a process of its own: zenoh-ros2-sdk (an independent
implementation of rmw_zenoh's format, with one session per process) on the test's router.

``python ros2_side.py PORT MSGS_DIR`` lists the topics with their types, counts /joint_states and
/clock for 3 s, then publishes a Twist of linear.x 0.2 on /cmd_vel at 10 Hz for 10 s, then stops;
it prints one JSON line with what it saw and when it published."""

from __future__ import annotations

import json
import math
import os
import sys
import time
from pathlib import Path

os.environ["ZENOH_CONFIG_OVERRIDE"] = 'mode="client"'  # discovery right after open, without the peer race


def write_definitions(folder: Path) -> None:
    """The ROS 2 message definitions as <pkg>/msg/<Name>.msg, from rosbags' Jazzy store: the SDK
    would clone them from GitHub, which tests never reach."""
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    for name in store.types:
        package, kind, short = name.split("/")
        if kind != "msg":
            continue
        path = folder / package / "msg" / f"{short}.msg"
        path.parent.mkdir(parents=True, exist_ok=True)
        text, _ = store.generate_msgdef(name, ros_version=2)
        path.write_text(text.split("\n" + "=" * 80 + "\n")[0])


def main() -> int:
    port, folder = int(sys.argv[1]), Path(sys.argv[2])
    write_definitions(folder)
    import zenoh_ros2_sdk as z

    z.get_registry(str(folder))
    where = {"router_ip": "127.0.0.1", "router_port": port, "domain_id": 0}
    topics: dict[str, list[str]] = {}
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline and not {"/clock", "/joint_states", "/tf", "/imu", "/cmd_vel"} <= set(topics):
        topics = dict(z.get_topic_names_and_types(timeout=1.0, **where))
    joints: list[tuple[float, int, bool]] = []
    clock: list[float] = []
    subs = [z.ROS2Subscriber("/joint_states", "sensor_msgs/msg/JointState",
                             lambda msg: joints.append((time.monotonic(), len(msg.name),
                                                        all(math.isfinite(float(p)) for p in msg.position))),
                             **where),
            z.ROS2Subscriber("/clock", "rosgraph_msgs/msg/Clock",
                             lambda msg: clock.append(msg.clock.sec + msg.clock.nanosec * 1e-9), **where)]
    time.sleep(3.0)
    for s in subs:
        s.close()
    pub = z.ROS2Publisher("/cmd_vel", "geometry_msgs/msg/Twist", node_name="teleop", **where)
    vector = z.get_message_class("geometry_msgs/msg/Vector3")
    began = time.time()
    while time.time() - began < 10.0:
        pub.publish(linear=vector(x=0.2, y=0.0, z=0.0), angular=vector(x=0.0, y=0.0, z=0.0))
        time.sleep(0.1)
    ended = time.time()
    pub.close()
    span = (joints[-1][0] - joints[0][0]) if len(joints) > 1 else 0.0
    print(json.dumps({"topics": topics, "joint_states": len(joints), "joint_rate": (len(joints) - 1) / span if span else 0,
                      "names": sorted({n for _t, n, _f in joints}), "finite": all(f for _t, _n, f in joints),
                      "clock": clock[:1] + clock[-1:], "clock_count": len(clock), "cmd_began": began,
                      "cmd_ended": ended}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
