"""ros2: the robot as a ROS 2 citizen on the run's own bus, in rmw_zenoh's format (bridge.py,
docs/ros2.md): /clock, /joint_states, /tf, /imu, /odom, /robot_description, the head camera,
the contacts and the gait out; /cmd_vel in, as the command source ``ros2``. Off unless asked
(``phasmid up --ros2``, ``phasmid run … --ros2``)."""

from __future__ import annotations

import argparse
import importlib.util
from typing import Any

from .params import Ros2Params as Params

SECTION = "ros2"


def missing_package() -> str:
    """Why the node cannot run here ("" when it can): rosbags is the `ros2` extra."""
    if importlib.util.find_spec("rosbags") is None:
        return "the ros2 node needs the rosbags package: pip install 'phasmid[ros2]'"
    return ""


def own_loop(svc: Any, args: argparse.Namespace) -> int:
    """Bridge until stopped."""
    if why := missing_package():
        svc.log("error", "ros2_unavailable", why)
        return 2
    from phasmid.shared.settings.config import node_params

    from .bridge import run

    return run(svc, node_params(svc.config, SECTION, Params))
