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
    """Foot contacts per leg, body contact, and other robot-link contacts, over a control tick:
    the mean force over the physics steps sampled since the last read (``sample`` after each of
    the tick's steps), what a force sensor read at the control rate reports. A standing robot's
    forces then add up to its weight within 0.1 % (one step's: within 3 %). It was not what made
    the stance feet lose contact (the lift's spike noise was): averaging moved their contact
    fractions by 1-3 points."""

    def __init__(self, scene: sapien.Scene, links: dict[str, sapien.physx.PhysxArticulationLinkComponent]) -> None:
        self.scene = scene
        self._foot_of = {links[f"{leg.prefix}_shank"]: leg.index for leg in R.LEGS}
        self._robot = set(links.values())
        self._base = links["base"]
        self._force = np.zeros(R.LEG_COUNT)  # summed over this tick's physics steps, N
        self._others: dict[str, float] = {}  # "link:object" -> summed force
        self._body = 0.0  # summed force on the body box
        self._samples = 0

    def sample(self) -> None:
        """Add the contacts of the physics step just taken to this tick's."""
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
                self._force[leg] += f
            else:
                name = f"{mine.entity.name}:{other.entity.name}"
                self._others[name] = self._others.get(name, 0.0) + f
                if mine is self._base:
                    self._body += f
        self._samples += 1

    def read(self) -> ContactReading:
        """This tick's mean contact forces (the current physics step's where none was sampled), and
        start the next tick's."""
        if self._samples == 0:
            self.sample()
        n = self._samples
        force = self._force / n
        touching = sorted(name for name, f in self._others.items() if f / n > CONTACT_THRESHOLD_N)
        reading = ContactReading(
            contact=[bool(f > CONTACT_THRESHOLD_N) for f in force],
            force=[round(float(f), 3) for f in force],
            body_contact=self._body / n > CONTACT_THRESHOLD_N,
            touching=touching,
        )
        self.clear()
        return reading

    def clear(self) -> None:
        """Forget the contacts sampled so far (a reset: they were of the world before it)."""
        self._force = np.zeros(R.LEG_COUNT)
        self._others, self._body, self._samples = {}, 0.0, 0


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
