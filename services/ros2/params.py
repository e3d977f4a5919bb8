"""The ros2 node's parameters: ``[ros2]`` in a configuration, ``--set ros2.domain=3``."""

from __future__ import annotations

from typing import Annotated

import msgspec
from msgspec import Meta


class Ros2Params(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """Where ROS 2 sees the robot, and how /cmd_vel maps onto the control interface."""

    domain: Annotated[int, Meta(ge=0, le=232)] = 0  # ROS_DOMAIN_ID (rmw_zenoh: 0 to 232)
    namespace: str = ""  # e.g. "/lauron": every topic under it
    node_name: str = "phasmid"
    camera: bool = True  # the head camera as sensor_msgs/Image (about 0.2 MB a frame)
    # /cmd_vel: the speeds that mean the control interface's full speed (1). The walk's own
    # forward speed at speed 1 is about 0.13 m/s (docs/experiments.md, forward), its turn about
    # 0.3 rad/s; a twist below `still` in both is a stop.
    full_linear: Annotated[float, Meta(gt=0)] = 0.13  # m/s
    full_angular: Annotated[float, Meta(gt=0)] = 0.3  # rad/s
    still: Annotated[float, Meta(ge=0)] = 0.01  # m/s or rad/s
