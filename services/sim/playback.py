"""A recorded walk played back into a SAPIEN scene of the same world, for pictures (``phasmid render``).

Nothing is simulated: each frame puts the robot where the recording says it was (the measured
joint angles of ``sim/joints`` and the base pose of ``sim/pose``) and takes a picture offscreen,
on the CPU renderer. The scene is the sim's own (``Scene``, ``RobotModel``), so the robot and the
objects look as the sim's camera sees them; a grid drawn on the ground shows the motion. The
picture's alpha marks where nothing was drawn, for the film to put a sky there.

``camera_pose`` is plain geometry, testable without a renderer.
"""

from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import sapien

from phasmid.shared.schema.messages import WorldObject
from phasmid.shared.settings.config import Config, RenderConfig
from phasmid.shared.world import robot as R

from .robot_model import RobotModel
from .scene import Scene, configure_renderer, probe_render_system

CameraName = Literal["chase", "side", "top", "head"]
CAMERAS: tuple[CameraName, ...] = ("chase", "side", "top", "head")
_GRID_COLOR = [0.33, 0.37, 0.31, 1.0]  # a little darker than the ground (scene.py)
_GRID_LINE = 0.012  # m, width of a grid line: a pixel or two at the chase camera's distance


class RenderUnavailable(RuntimeError):
    """No render device (no Vulkan: Mesa >= 24.3 lavapipe is missing); the message says so."""


@dataclass(frozen=True)
class BodyFrame:
    """Where the robot was at one instant: base position (m), orientation (x, y, z, w), the
    leg joints (6 x 4, rad) and the head joints (2, rad)."""

    position: tuple[float, float, float]
    orientation: tuple[float, float, float, float]
    legs: list[list[float]]
    head: list[float]


def yaw_of(q: tuple[float, float, float, float]) -> float:
    """The heading (rad) of an (x, y, z, w) quaternion."""
    x, y, z, w = q
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def look_at(eye: np.ndarray, target: np.ndarray, up: tuple[float, float, float] = (0.0, 0.0, 1.0)) -> sapien.Pose:
    """A SAPIEN camera pose at ``eye`` looking at ``target`` (SAPIEN cameras look along +x, z up)."""
    forward = target - eye
    forward = forward / np.linalg.norm(forward)
    left = np.cross(np.asarray(up, dtype=float), forward)
    if np.linalg.norm(left) < 1e-9:  # looking straight along ``up``: any left will do
        left = np.cross([1.0, 0.0, 0.0], forward)
    left = left / np.linalg.norm(left)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = forward, left, np.cross(forward, left), eye
    return sapien.Pose(m)


def camera_pose(camera: CameraName, body: np.ndarray, heading: float, start_heading: float, cfg: RenderConfig) -> sapien.Pose:
    """Where the film camera stands for a body at ``body`` (m, world):

    - chase: behind the robot along its (smoothed) ``heading``, above it;
    - side: on the robot's left as it started (``start_heading``), so a straight walk crosses the picture;
    - top: straight above, the start heading pointing up in the picture.
    """
    target = body + np.array([0.0, 0.0, cfg.look_height])
    if camera == "chase":
        back = np.array([math.cos(heading), math.sin(heading), 0.0])
        return look_at(body - cfg.chase_distance * back + np.array([0.0, 0.0, cfg.chase_height]), target)
    if camera == "side":
        left = np.array([-math.sin(start_heading), math.cos(start_heading), 0.0])
        return look_at(body + cfg.side_distance * left + np.array([0.0, 0.0, cfg.side_height]), target)
    if camera == "top":
        ahead = (math.cos(start_heading), math.sin(start_heading), 0.0)
        return look_at(body + np.array([0.0, 0.0, cfg.top_height]), body, up=ahead)
    raise ValueError(f"camera {camera!r} has no film pose (the head camera rides on the robot)")


class Playback:
    """The sim's scene with a film camera: ``frame(body)`` poses the robot and returns an RGB picture."""

    def __init__(self, cfg: Config, objects: list[WorldObject], ground_friction: float, camera: CameraName,
                 size: tuple[int, int], extent: tuple[float, float, float, float]) -> None:
        """``extent`` (x0, y0, x1, y1, m): the ground the walk covers, where the grid is drawn."""
        self.cfg, self.camera_name = cfg.render, camera
        configure_renderer(cfg.render.shader)
        system, problem = probe_render_system()
        if system is None:
            raise RenderUnavailable(f"no render device ({problem}); install Mesa >= 24.3 Vulkan (lavapipe), "
                                    "e.g. scripts/setup.sh")
        self.scene = Scene(ground_friction, cfg.time, system)
        for obj in objects:
            self.scene.add(obj)
        self._grid(extent)
        self.robot = RobotModel(self.scene.scene, cfg.sim, render=True)
        width, height = size
        self.camera = sapien.render.RenderCameraComponent(width, height)
        self.camera.near, self.camera.far = 0.02, 100.0
        if camera == "head":  # the robot's own camera, as the sim mounts it (sensors.py)
            self.camera.set_fovy(2 * math.atan(math.tan(cfg.sim.camera.hfov / 2) * height / width))
            self.camera.local_pose = sapien.Pose(list(R.CAMERA_OFFSET))
            self.robot.links["head_tilt"].entity.add_component(self.camera)
        else:
            self.camera.set_fovy(math.radians(cfg.render.fovy_deg))
            self._rig = sapien.Entity()
            self._rig.add_component(self.camera)
            self.scene.scene.add_entity(self._rig)
        self._heading: float | None = None
        self._start_heading = 0.0

    def _grid(self, extent: tuple[float, float, float, float]) -> None:
        """Thin lines on the ground every ``render.grid_spacing`` m over the walk's extent, as one
        mesh: one draw instead of one per line (55 boxes cost lavapipe 6 ms a 640x360 frame)."""
        s, margin = self.cfg.grid_spacing, self.cfg.grid_margin
        x0, x1 = math.floor((extent[0] - margin) / s) * s, math.ceil((extent[2] + margin) / s) * s
        y0, y1 = math.floor((extent[1] - margin) / s) * s, math.ceil((extent[3] + margin) / s) * s
        h, z = _GRID_LINE / 2, 0.001
        quads = [((x - h, y0), (x + h, y0), (x + h, y1), (x - h, y1)) for x in np.arange(x0, x1 + s / 2, s)]
        quads += [((x0, y - h), (x1, y - h), (x1, y + h), (x0, y + h)) for y in np.arange(y0, y1 + s / 2, s)]
        lines = ["vn 0 0 1"]
        for k, quad in enumerate(quads):
            lines += [f"v {x:.4f} {y:.4f} {z}" for x, y in quad]
            a = 4 * k + 1
            lines += [f"f {a}//1 {a + 1}//1 {a + 2}//1", f"f {a}//1 {a + 2}//1 {a + 3}//1"]
        with tempfile.TemporaryDirectory(prefix="phasmid-grid-") as folder:
            mesh = Path(folder) / "grid.obj"
            mesh.write_text("\n".join(lines) + "\n")
            b = self.scene.scene.create_actor_builder()
            b.add_visual_from_file(str(mesh), material=_GRID_COLOR)
            b.build_static(name="grid")  # the mesh is read here

    def pose_robot(self, body: BodyFrame) -> None:
        """Put the robot where ``body`` says (joints first: setting the root pose then places every link)."""
        q = self.robot.articulation.qpos.astype(np.float64)
        q[self.robot.leg_index] = np.asarray(body.legs, dtype=np.float64)
        q[self.robot.head_index] = body.head
        self.robot.articulation.set_qpos(q)
        x, y, z, w = body.orientation
        self.robot.articulation.set_root_pose(sapien.Pose(list(body.position), [w, x, y, z]))

    def frame(self, body: BodyFrame, dt: float) -> np.ndarray:
        """The picture (height x width x 4, RGBA uint8; alpha 0 where nothing was drawn: the sky)
        of the robot posed as ``body``; ``dt`` (s) since the previous frame smooths the chase
        camera's heading (a gait sways the body)."""
        self.pose_robot(body)
        if self.camera_name != "head":
            yaw = yaw_of(body.orientation)
            if self._heading is None:
                self._heading = self._start_heading = yaw
            else:
                k = min(1.0, dt / self.cfg.chase_smoothing)
                self._heading += k * math.remainder(yaw - self._heading, math.tau)
            self._rig.set_pose(camera_pose(self.camera_name, np.asarray(body.position), self._heading,
                                           self._start_heading, self.cfg))
        self.scene.scene.update_render()
        self.camera.take_picture()
        return self.camera.get_picture("Color")
