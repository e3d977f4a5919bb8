"""The SAPIEN scene: physics system, optional render system, ground, light and static objects."""

from __future__ import annotations

from collections.abc import Callable

import sapien

from phasmid.shared.schema.messages import WorldObject
from phasmid.shared.settings.config import TimeConfig
from phasmid.shared.world.geometry import rpy_quaternion

_UPRIGHT = [0.7071068, 0.0, -0.7071068, 0.0]  # rotates PhysX's +x (cylinder/plane axis) onto +z
_GROUND_COLOR = [0.45, 0.5, 0.42, 1.0]
LogFn = Callable[[str, str, str], None]


def probe_render_system() -> tuple[sapien.render.RenderSystem | None, str]:
    """A render system, or None and the reason (no Vulkan device: physics-only fallback)."""
    try:
        return sapien.render.RenderSystem(), ""
    except RuntimeError as e:
        return None, str(e)


def configure_renderer(shader: str) -> None:
    """Before any camera exists: uint8 colour pictures and the chosen shader."""
    sapien.render.set_picture_format("Color", "r8g8b8a8unorm")
    sapien.render.set_camera_shader_dir(shader)


class Scene:
    """The world the sim owns."""

    def __init__(self, ground_friction: float, time: TimeConfig, render: sapien.render.RenderSystem | None) -> None:
        systems: list = [sapien.physx.PhysxCpuSystem()]
        if render is not None:
            systems.append(render)
        self.render = render is not None
        self.scene = sapien.Scene(systems)
        self.scene.set_timestep(time.physics_dt)
        self.ground_friction = ground_friction
        self.material = sapien.physx.PhysxMaterial(ground_friction, ground_friction, 0.0)
        self._objects: dict[str, tuple[WorldObject, sapien.Entity]] = {}
        self._add_ground()
        if self.render:
            self.scene.set_ambient_light([0.45, 0.45, 0.45])
            self.scene.add_directional_light([0.3, 0.2, -1.0], [0.8, 0.8, 0.8])

    def _add_ground(self) -> None:
        b = self.scene.create_actor_builder()
        b.add_plane_collision(sapien.Pose(q=_UPRIGHT), material=self.material)
        if self.render:
            b.add_box_visual(sapien.Pose([0, 0, -0.005]), half_size=[200, 200, 0.005], material=_GROUND_COLOR)
        self.ground = b.build_static(name="ground")

    # --- objects ------------------------------------------------------------------------------

    @property
    def objects(self) -> list[WorldObject]:
        """The static objects now in the world, in the order they were added."""
        return [o for o, _ in self._objects.values()]

    def add(self, obj: WorldObject, max_objects: int | None = None) -> None:
        """Add a static object; raises ValueError if its name is taken or the world holds
        ``max_objects`` already."""
        if obj.name in self._objects or obj.name == "ground":
            raise ValueError(f"an object named {obj.name!r} exists already")
        if max_objects is not None and len(self._objects) >= max_objects:
            raise ValueError(f"the world holds {len(self._objects)} objects, the most it may (sim.max_objects)")
        b = self.scene.create_actor_builder()
        sx, sy, sz = obj.size
        mat = self.material
        if obj.shape == "box":
            half = [sx / 2, sy / 2, sz / 2]
            b.add_box_collision(half_size=half, material=mat)
            if self.render:
                b.add_box_visual(half_size=half, material=obj.color)
        elif obj.shape == "cylinder":
            up = sapien.Pose(q=[0.7071068, 0.0, 0.7071068, 0.0])
            b.add_cylinder_collision(up, radius=sx, half_length=sz / 2, material=mat)
            if self.render:
                b.add_cylinder_visual(up, radius=sx, half_length=sz / 2, material=obj.color)
        else:
            b.add_sphere_collision(radius=sx, material=mat)
            if self.render:
                b.add_sphere_visual(radius=sx, material=obj.color)
        entity = b.build_static(name=obj.name)
        entity.set_pose(sapien.Pose(obj.position, list(rpy_quaternion(obj.roll, obj.pitch, obj.yaw))))  # (w, x, y, z)
        self._objects[obj.name] = (obj, entity)

    def remove(self, name: str) -> None:
        """Remove a static object; raises KeyError if there is none of that name."""
        if name not in self._objects:
            raise KeyError(f"no object named {name!r}")
        _, entity = self._objects.pop(name)
        self.scene.remove_entity(entity)

    def clear(self) -> None:
        """Remove every static object (the ground stays)."""
        for name in list(self._objects):
            self.remove(name)

    def step(self, n: int) -> None:
        """Advance physics by ``n`` steps."""
        for _ in range(n):
            self.scene.step()
