"""The sim's world in SAPIEN, in-process and physics-only: tilted objects, terrain from the run's
seed, the start on a platform and the cap on objects added at runtime."""

from __future__ import annotations

import math
from types import SimpleNamespace

import msgspec
import numpy as np
import pytest

from phasmid.cli.commands.run import experiment_config, resolve_experiment
from phasmid.services.sim.node import WorldRequests, _Pending
from phasmid.services.sim.scene import Scene
from phasmid.services.sim.simulation import Simulation
from phasmid.shared.schema import messages as m
from phasmid.shared.schema.keys import Keys
from phasmid.shared.settings.config import Config
from phasmid.shared.world import robot as R
from phasmid.shared.world.world import load_world

SLOPE = math.radians(15)
DOWN = np.array([0.0, 0.0, -1.0], dtype=np.float32)


def _no_camera(cfg: Config) -> Config:
    r = msgspec.structs.replace
    return r(cfg, sim=r(cfg.sim, camera=r(cfg.sim.camera, enabled=False)))


def _sim(experiment: str, seed: int = 0, **sim: object) -> Simulation:
    cfg = _no_camera(experiment_config(Config(), resolve_experiment(experiment), None, seed))
    if sim:
        cfg = msgspec.structs.replace(cfg, sim=msgspec.structs.replace(cfg.sim, **sim))
    return Simulation(cfg, load_world(cfg.sim.world), lambda *_: None)


def _hit_height(scene: Scene, x: float, y: float) -> float:
    hit = scene.scene.physx_system.raycast(np.array([x, y, 2.0], dtype=np.float32), DOWN, 5.0)
    assert hit is not None
    return 2.0 - hit.distance


def test_a_pitched_box_is_tilted_in_the_physics():
    scene = Scene(1.0, Config().time, None)
    scene.add(m.WorldObject(name="ramp", shape="box", size=[2.0, 1.0, 0.1], position=[0.0, 0.0, 0.5], pitch=-SLOPE))
    thickness = 0.05 / math.cos(SLOPE)  # half of it, measured vertically
    for x in (-0.5, 0.0, 0.5):
        assert _hit_height(scene, x, 0.0) == pytest.approx(0.5 + x * math.tan(SLOPE) + thickness, abs=1e-4)


def test_a_rolled_and_yawed_box_is_posed_as_its_rpy_says():
    scene = Scene(1.0, Config().time, None)
    obj = m.WorldObject(name="tilted", shape="box", size=[1.0, 2.0, 0.1], position=[0.0, 0.0, 0.5], roll=SLOPE,
                        yaw=math.pi / 2)
    scene.add(obj)
    # yawed a quarter turn, the box's +y points along -x; rolled about its own x, that side rises
    assert _hit_height(scene, -0.5, 0.0) > _hit_height(scene, 0.5, 0.0)
    slope = (_hit_height(scene, -0.5, 0.0) - _hit_height(scene, 0.5, 0.0)) / 1.0
    assert slope == pytest.approx(math.tan(SLOPE), abs=1e-3)


def test_the_rough_experiment_builds_the_seeds_blocks_and_sends_them_on_sim_world():
    sim, again, other = _sim("rough", 2), _sim("rough", 2), _sim("rough", 3)
    world = sim.world("start")
    assert len(world.objects) == 58 and all(o.name.startswith("rough_") for o in world.objects)
    assert world.objects == again.world("start").objects
    assert world.objects != other.world("start").objects
    block = world.objects[0]
    assert _hit_height(sim.scene, block.position[0], block.position[1]) == pytest.approx(block.size[2], abs=1e-4)


def test_the_robot_starts_standing_on_the_platform_under_it():
    sim = _sim("step_down")
    assert sim.start_ground == pytest.approx(0.08)
    assert sim.pose().pose.position.z == pytest.approx(0.08 + R.standing_height() + 0.005, abs=1e-4)
    for _ in range(50):  # half a second: it settles on its feet, on the platform, the body free
        sim.step()
    assert sim.pose().pose.position.z == pytest.approx(0.08 + R.standing_height(), abs=0.01)
    assert not sim.foot_contacts().body_contact
    sim.reset()
    assert sim.pose().pose.position.z == pytest.approx(0.08 + R.standing_height() + 0.005, abs=1e-4)


def test_the_foot_sensors_weigh_a_standing_robot_at_its_mass_tick_after_tick():
    sim = _sim("forward")
    for _ in range(100):  # a second: settled on its six feet
        sim.step()
    totals = []
    for _ in range(10):
        sim.step()
        reading = sim.foot_contacts()
        assert all(reading.contact)
        totals.append(sum(reading.force))
    # the mean over the tick's physics steps: within 1 % (one step's read up to 2 % light)
    assert np.asarray(totals) == pytest.approx(R.total_mass() * 9.81, rel=0.01)
    assert sim.contacts._samples == 0  # read: the next tick starts afresh


def test_objects_added_at_runtime_are_capped_beyond_those_the_files_built():
    sim = _sim("rough", max_objects=2)
    cfg = sim.cfg
    requests = WorldRequests(SimpleNamespace(config=cfg, log=lambda *_a, **_k: None, keys=Keys("lauron")))
    replies = []
    for name in ("crate", "second", "third"):
        box = m.WorldObject(name=name, shape="box", size=[0.2, 0.2, 0.2], position=[-3.0, 0.0, 0.1])
        p = _Pending(m.WorldRequest(op="add", object=box))
        requests.pending.put(p)
        requests.process(sim)
        replies.append(p.reply)
    assert [r.ok for r in replies] == [True, True, False]  # 58 blocks from the file, then 2 more
    assert "sim.max_objects" in replies[-1].error
