"""What the robot senses: foot bumpers (from physics contacts) and the head camera."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import sapien

from phasmid.shared.settings.config import CameraConfig
from phasmid.shared.world import robot as R

# A foot is "in contact" above this normal force. Physics reports pairs that are merely within
# the contact offset with zero impulse (docs/robot.md, sensors); 1 N ignores those and a grazing touch.
CONTACT_THRESHOLD_N = 1.0


@dataclass
class ContactReading:
    contact: list[bool]
    force: list[float]
    body_contact: bool
    touching: list[str]


class ContactSensor:
    """Foot contacts per leg, body contact, and other robot-link contacts, from the last step."""

    def __init__(self, scene: sapien.Scene, links: dict[str, sapien.physx.PhysxArticulationLinkComponent]) -> None:
        self.scene = scene
        self._foot_of = {links[f"{leg.prefix}_shank"]: leg.index for leg in R.LEGS}
        self._robot = set(links.values())
        self._base = links["base"]

    def read(self) -> ContactReading:
        force = [0.0] * R.LEG_COUNT
        body = False
        touching: set[str] = set()
        dt = self.scene.timestep
        for c in self.scene.get_contacts():
            b0, b1 = c.bodies
            r0, r1 = b0 in self._robot, b1 in self._robot
            if r0 == r1:
                continue  # not robot-vs-world (self contacts are filtered by collision groups)
            mine, other = (b0, b1) if r0 else (b1, b0)
            impulse = 0.0
            for p in c.points:
                x, y, z = p.impulse.tolist()
                impulse += math.sqrt(x * x + y * y + z * z)
            if impulse <= 0.0:
                continue
            f = impulse / dt
            leg = self._foot_of.get(mine)
            if leg is not None:
                force[leg] += f
            elif f > CONTACT_THRESHOLD_N:
                if mine is self._base:
                    body = True
                touching.add(f"{mine.entity.name}:{other.entity.name}")
        return ContactReading(
            contact=[f > CONTACT_THRESHOLD_N for f in force],
            force=[round(f, 3) for f in force],
            body_contact=body,
            touching=sorted(touching),
        )


class HeadCamera:
    """A camera on the head's tilt link, looking along +x."""

    def __init__(self, cfg: CameraConfig, tilt_link: sapien.physx.PhysxArticulationLinkComponent) -> None:
        self.width, self.height = cfg.width, cfg.height
        self.camera = sapien.render.RenderCameraComponent(cfg.width, cfg.height)
        # The robot's camera is given by its horizontal field of view; SAPIEN takes the vertical one.
        fovy = 2 * math.atan(math.tan(cfg.hfov / 2) * cfg.height / cfg.width)
        self.camera.set_fovy(fovy)
        self.camera.near, self.camera.far = 0.02, 60.0
        self.camera.local_pose = sapien.Pose(list(R.CAMERA_OFFSET))
        tilt_link.entity.add_component(self.camera)

    def capture(self, scene: sapien.Scene) -> bytes:
        """One rgb8 frame, row-major, top row first."""
        scene.update_render()
        self.camera.take_picture()
        rgba = self.camera.get_picture("Color")
        return np.ascontiguousarray(rgba[:, :, :3]).tobytes()
