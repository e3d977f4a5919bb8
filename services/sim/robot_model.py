"""The hexapod in SAPIEN: loaded from the URDF of shared/world/robot.py, position drives on all joints."""

from __future__ import annotations

import math
import os
import tempfile

import numpy as np
import sapien

from phasmid.shared.settings.config import SimConfig
from phasmid.shared.world import robot as R

ROBOT_COLLISION_ID = 0x5EED & 0xFFFF  # collision "id group" shared by the robot's shapes: no self-collision
_DECIMALS = 6  # joint values are published rounded to 1 µrad: compact JSON, still deterministic


class RobotModel:
    """The articulation, its drives and its state, indexed leg-major like the messages."""

    def __init__(self, scene: sapien.Scene, sim: SimConfig, render: bool, ground: float = 0.0) -> None:
        """``ground``: the height (m) the feet stand on at the start (a platform under the start)."""
        fd, path = tempfile.mkstemp(suffix=".urdf", prefix="phasmid-")
        try:
            with os.fdopen(fd, "w") as f:
                f.write(R.urdf() if render else R.physics_only(R.urdf()))
            loader = scene.create_urdf_loader()
            loader.set_material(1.0, 1.0, 0.0)  # feet: rubber-like (ground friction comes from the world)
            builder = loader.load_file_as_articulation_builder(path)
        finally:
            os.unlink(path)
        self.articulation: sapien.physx.PhysxArticulation = builder.build(fix_root_link=False)
        self.articulation.set_name("lauron")
        self.articulation.set_sleep_threshold(0.0)  # continuous dynamics, no sleeping robot
        self.articulation.set_solver_position_iterations(sim.solver_position_iterations)
        self.articulation.set_solver_velocity_iterations(sim.solver_velocity_iterations)
        for link in self.articulation.links:
            for shape in link.collision_shapes:
                shape.set_collision_groups([1, 1, 1, ROBOT_COLLISION_ID])
        self.joints = self.articulation.active_joints
        by_name = {j.name: i for i, j in enumerate(self.joints)}
        # SAPIEN orders joints breadth-first; map to leg-major (6 x 4) and the head by name.
        self.leg_index = np.array([[by_name[n] for n in leg.joint_names()] for leg in R.LEGS])
        self.head_index = np.array([by_name[n] for n in R.HEAD_JOINTS])
        self.drives = sim.drives
        for j in self.joints:
            j.set_drive_property(stiffness=sim.drives.stiffness, damping=sim.drives.damping,
                                 force_limit=sim.drives.force_limit, mode="force")
        self.links = {link.name: link for link in self.articulation.links}
        limits = np.array([R.LIMITS[n] for n in R.JOINT_NAMES])
        self._lower, self._upper = limits[:, 0], limits[:, 1]
        self.target = np.zeros(len(self.joints))
        self.start_pose = sapien.Pose()
        self.reset(sim.start_position, sim.start_yaw, ground)

    def reset(self, xy: list[float], yaw: float, ground: float = 0.0) -> None:
        """Put the robot in the standing pose at (x, y) with heading ``yaw``, at rest, its feet
        5 mm above ``ground`` (m: the height of what stands under them)."""
        q = np.zeros(len(self.joints))
        q[self.leg_index] = np.array(R.standing_targets())
        self.start_pose = sapien.Pose([xy[0], xy[1], ground + R.standing_height() + 0.005],
                                      [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
        self.articulation.set_root_pose(self.start_pose)
        self.articulation.set_qpos(q)
        self.articulation.set_qvel(np.zeros(len(self.joints)))
        self.articulation.set_root_linear_velocity(np.zeros(3))
        self.articulation.set_root_angular_velocity(np.zeros(3))
        self.set_targets(R.standing_targets(), [0.0, 0.0])

    def set_targets(self, legs: list[list[float]], head: list[float]) -> None:
        """Drive targets for the legs (6 x 4, clamped to the joint limits) and the head."""
        t = self.target
        t[self.leg_index] = np.clip(np.asarray(legs, dtype=np.float64), self._lower, self._upper)
        t[self.head_index] = head
        for j, v in zip(self.joints, t.tolist(), strict=True):
            j.set_drive_target(v)

    def state(self) -> dict[str, list]:
        """Measured position, velocity, drive effort and target, leg-major, rounded."""
        q = self.articulation.qpos.astype(np.float64)
        dq = self.articulation.qvel.astype(np.float64)
        effort = np.clip(self.drives.stiffness * (self.target - q) - self.drives.damping * dq,
                         -self.drives.force_limit, self.drives.force_limit)

        def legs(v: np.ndarray) -> list[list[float]]:
            return np.round(v[self.leg_index], _DECIMALS).tolist()

        return {
            "position": legs(q),
            "velocity": legs(dq),
            "effort": legs(effort),
            "target": legs(self.target),
            "head": np.round(q[self.head_index], _DECIMALS).tolist(),
        }

    def root_pose(self) -> sapien.Pose:
        return self.articulation.root_pose

    def root_twist(self) -> tuple[np.ndarray, np.ndarray]:
        return self.articulation.root_linear_velocity, self.articulation.root_angular_velocity
