"""The simulated world as plain functions of ticks: apply leg commands, step, read messages.

No networking here, so it can be tested in-process; ``__main__`` wires it to the bus.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from phasmid.shared.schema import messages as m
from phasmid.shared.settings.config import Config
from phasmid.shared.world import robot as R
from phasmid.shared.world.world import World, expand, ground_height, standing_feet

from .antennae import Antennae
from .imu import Imu
from .robot_model import RobotModel
from .scene import Scene, configure_renderer, probe_render_system
from .sensors import ContactSensor, HeadCamera

LogFn = Callable[[str, str, str], None]


def standing_if_stale(commands: list[m.LegCommand | None], tick: int, max_age: int
                      ) -> tuple[list[m.LegCommand | None], list[int]]:
    """Commands with those older than ``max_age`` ticks replaced by the standing pose, and the
    legs replaced. A leg that never had a command keeps its target (the standing pose at start)."""
    out: list[m.LegCommand | None] = []
    stale = []
    for leg, c in enumerate(commands):
        if c is not None and tick - c.tick > max_age:
            stale.append(leg)
            c = m.LegCommand(tick=tick, stamp=c.stamp, leg=leg, q=list(R.STANDING_POSE))
        out.append(c)
    return out, stale


def start_ground(objects: list[m.WorldObject], xy: list[float], yaw: float) -> float:
    """The height (m) of the highest thing under the robot's standing feet at its start pose: it
    starts standing on a platform there, not inside it. Feet over lower ground than that hang
    until the robot settles (a start half over a step's edge)."""
    return float(ground_height(objects, standing_feet(np.array(xy[:2]), np.array([yaw]))[0]).max())


class Simulation:
    """SAPIEN physics (and camera) of one robot in one world, advanced in control ticks."""

    def __init__(self, cfg: Config, world: World, log: LogFn) -> None:
        self.cfg = cfg
        render = None
        self.camera_problem = ""
        if cfg.sim.camera.enabled:
            configure_renderer(cfg.sim.camera.shader)
            render, self.camera_problem = probe_render_system()
            if render is None:
                log("warning", "camera_disabled",
                    f"no render device ({self.camera_problem}): running physics-only, the camera is disabled. "
                    "Install Mesa >= 24.3 Vulkan (lavapipe) to enable it.")
        # The world as the run builds it: the world file's objects and terrain, the configuration's
        # (an experiment's), the generators expanded with the run's seed (raises WorldError).
        self.world_file = expand(World(ground_friction=world.ground_friction, objects=[*world.objects, *cfg.sim.objects],
                                       stairs=[*world.stairs, *cfg.sim.stairs], rough=[*world.rough, *cfg.sim.rough]),
                                 cfg.run.seed)
        self.scene = Scene(world.ground_friction, cfg.time, render)
        for obj in self.world_file.objects:
            self.scene.add(obj)
        self.start_ground = start_ground(self.world_file.objects, cfg.sim.start_position, cfg.sim.start_yaw)
        self.robot = RobotModel(self.scene.scene, cfg.sim, self.scene.render, self.start_ground)
        self.contacts = ContactSensor(self.scene.scene, self.robot.links)
        self.camera = HeadCamera(cfg.sim.camera, self.robot.links["head_tilt"]) if self.scene.render else None
        if self.camera is not None:
            # The first picture compiles the render pipeline (~3.4 s on lavapipe): do it now,
            # before the sim announces itself, not inside the first tick.
            self.camera.capture(self.scene.scene)
        self.substeps = cfg.substeps
        self.control_dt = cfg.tick_dt
        self.imu = Imu(cfg.sim.imu, cfg.run.seed, self.control_dt)
        self.antennae = (Antennae(cfg.sim.antennae, self.scene.scene, set(self.robot.links.values()), cfg.run.seed)
                         if cfg.sim.antennae.enabled else None)
        self.tick = 0

    @property
    def stamp(self) -> float:
        return round(self.tick * self.control_dt, 9)

    def apply(self, commands: list[m.LegCommand | None], head: list[float] | None = None) -> None:
        """Set drive targets; a leg without a command keeps its previous target."""
        legs = [list(c.q) if c is not None else self.robot.target[self.robot.leg_index[i]].tolist()
                for i, c in enumerate(commands)]
        self.robot.set_targets(legs, head if head is not None else [0.0, 0.0])

    def step(self) -> None:
        """Advance one control tick; the foot sensors sample every physics step of it (a force
        sensor read at the control rate: the mean force over the tick)."""
        for _ in range(self.substeps):
            self.scene.step(1)
            self.contacts.sample()
        self.tick += 1

    def reset(self) -> None:
        """Robot back to its start pose, objects back to the world file's."""
        self.scene.clear()
        for obj in self.world_file.objects:
            self.scene.add(obj)
        self.robot.reset(self.cfg.sim.start_position, self.cfg.sim.start_yaw, self.start_ground)
        self.contacts.clear()

    # --- messages ------------------------------------------------------------------------------

    def clock(self, late_inputs: int = 0, behind: float = 0.0) -> m.SimClock:
        return m.SimClock(tick=self.tick, stamp=self.stamp, physics_dt=self.cfg.time.physics_dt,
                          control_dt=self.control_dt, mode=self.cfg.time.mode, late_inputs=late_inputs,
                          behind=round(behind, 6), camera=self.camera is not None)

    def joints(self) -> m.JointState:
        return m.JointState(tick=self.tick, stamp=self.stamp, **self.robot.state())

    def foot_contacts(self) -> m.FootContacts:
        r = self.contacts.read()
        return m.FootContacts(tick=self.tick, stamp=self.stamp, contact=r.contact, force=r.force,
                              body_contact=r.body_contact, touching=r.touching)

    def pose(self) -> m.BodyPose:
        p = self.robot.root_pose()
        v, w = self.robot.root_twist()
        px, py, pz = (round(float(x), 6) for x in p.p)
        qw, qx, qy, qz = (round(float(x), 7) for x in p.q)
        return m.BodyPose(
            tick=self.tick, stamp=self.stamp, timestamp=m.Time.from_seconds(self.stamp),
            pose=m.Pose(position=m.Vector3(x=px, y=py, z=pz), orientation=m.Quaternion(x=qx, y=qy, z=qz, w=qw)),
            linear_velocity=m.Vector3(*(round(float(x), 6) for x in v)),
            angular_velocity=m.Vector3(*(round(float(x), 6) for x in w)),
        )

    def imu_reading(self) -> m.ImuReading:
        p = self.robot.root_pose()
        v, w = self.robot.root_twist()
        return self.imu.read(self.tick, self.stamp, p.q, v, w)

    def antenna_ranges(self) -> m.AntennaRanges:
        """The antennae's ranges (none when ``sim.antennae.enabled`` is off)."""
        if self.antennae is None:
            return m.AntennaRanges(tick=self.tick, stamp=self.stamp, range=[])
        p = self.robot.root_pose()
        return self.antennae.read(self.tick, self.stamp, p.p, p.q)

    def image(self) -> m.CameraImage | None:
        if self.camera is None:
            return None
        data = self.camera.capture(self.scene.scene)
        return m.CameraImage(tick=self.tick, stamp=self.stamp, timestamp=m.Time.from_seconds(self.stamp),
                             width=self.camera.width, height=self.camera.height, step=3 * self.camera.width, data=data)

    def world(self, reason: str) -> m.WorldState:
        return m.WorldState(tick=self.tick, stamp=self.stamp, ground_friction=self.scene.ground_friction,
                            objects=self.scene.objects, reason=reason)


def urdf_text() -> str:
    """The URDF this sim builds its robot from (served on ``sim/urdf``)."""
    return R.urdf()
