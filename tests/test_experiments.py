"""Experiment files and the schedule, without a network: the early end of a run, every shipped
experiment loading with its criteria, the terrain experiments' ground."""

from __future__ import annotations

import msgspec
import numpy as np
import pytest

from phasmid.evaluation.metric_catalogue import describe
from phasmid.services.experiment.schedule import ScheduleRunner
from phasmid.services.sim.run_length import RunLength
from phasmid.shared.schema import messages as m
from phasmid.shared.settings.experiment import Experiment, Step, list_experiments, load_experiment
from phasmid.shared.world.world import World, expand, ground_height


def _end(end_tick: int, tick: int = 0) -> m.RunEnd:
    return m.RunEnd(tick=tick, stamp=tick * 0.01, end_tick=end_tick, reason="reached + 3 s")


class _Log:
    def __init__(self) -> None:
        self.events: list[tuple[str, str]] = []

    def __call__(self, level: str, event: str, _msg: str, **_kw) -> None:
        self.events.append((level, event))


def test_the_schedule_is_finished_once_its_last_step_fired():
    steps = [Step(at=0.0, command=m.ControlCommand(release=True)),
             Step(at=1.0, command=m.ControlCommand(direction="stop"))]
    runner = ScheduleRunner(steps)
    runner.update(0.0, None)
    assert not runner.finished
    runner.update(1.0, None)
    assert runner.finished
    assert not ScheduleRunner([]).finished


def test_an_end_brings_the_run_forward_and_never_back():
    now, log = [100], _Log()
    length = RunLength(6000, lambda: now[0], log)
    length.on_end("k", _end(400))
    assert length.last == 400 and log.events == [("info", "end")]
    length.on_end("k", _end(5000))  # a later end does not lengthen it again
    assert length.last == 400


def test_an_end_that_comes_too_late_stops_the_run_at_once_with_a_warning():
    log = _Log()
    length = RunLength(6000, lambda: 250, log)
    length.on_end("k", _end(200))
    assert length.last == 250 and log.events == [("warning", "end_late")]


def test_a_sim_without_a_tick_limit_ignores_an_end():
    log = _Log()
    length = RunLength(0, lambda: 10, log)
    length.on_end("k", _end(20))
    assert length.last is None and length.running(10**9) and log.events == [("warning", "end_ignored")]


def test_an_end_at_tick_0_stops_a_run_after_its_first_tick():
    length = RunLength(6000, lambda: 0, _Log())
    length.on_end("k", _end(0))
    assert length.last == 0 and not length.running(0)


def test_end_after_must_leave_the_end_time_to_reach_the_sim():
    tree = {"name": "x", "duration": 10.0, "schedule": [{"at": 0.0, "command": {"direction": "stop"}}]}
    assert msgspec.convert(tree, Experiment).end_after is None
    assert msgspec.convert({**tree, "end_after": 2.0}, Experiment).end_after == 2.0
    with pytest.raises(msgspec.ValidationError, match="end_after"):
        msgspec.convert({**tree, "end_after": 0.0}, Experiment)


def test_the_braitenberg_experiment_ends_3_s_after_it_reached_the_target():
    exp = load_experiment("braitenberg", "far")
    assert exp.end_after == 3.0 and exp.duration == 120.0
    assert exp.schedule[-1].within == 1.0 and exp.schedule[-1].command.direction == "stop"


def test_every_shipped_experiment_loads_with_criteria_on_metrics_the_evaluation_describes():
    names = list_experiments()
    assert {"stairs", "step_down", "ramp", "rough"} <= set(names)
    for name in names:
        exp = load_experiment(name)
        assert exp.description and exp.schedule and exp.criteria, name
        for metric in exp.criteria:
            assert describe(metric) is not None, f"{name}: criterion on {metric!r}, which no metric is"
        for variant in exp.variants:
            load_experiment(name, variant)


def test_the_terrain_experiments_build_their_terrain_and_judge_attitude_and_where_the_body_ended():
    def ground(name: str, xs: list[float]) -> list[float]:
        exp = load_experiment(name)
        objects = expand(World(objects=exp.objects, stairs=exp.stairs, rough=exp.rough), 0).objects
        return ground_height(objects, [[x, 0.0] for x in xs]).round(4).tolist()

    assert ground("stairs", [0.5, 1.1, 1.4, 2.0, 3.0]) == [0.0, 0.05, 0.1, 0.15, 0.15]
    assert ground("step_down", [-0.5, 0.0, 0.5, 0.7]) == [0.08, 0.08, 0.08, 0.0]
    assert ground("ramp", [0.9, 1.5, 2.5, 3.7, 4.3]) == pytest.approx([0.0, 0.134, 0.2679, 0.134, 0.0], abs=2e-4)
    rough = load_experiment("rough").rough[0]
    assert (rough.min_height, rough.max_height) == (0.03, 0.08) and rough.area[2] - rough.area[0] == pytest.approx(3.0)
    for name in ("stairs", "step_down", "ramp", "rough"):
        exp = load_experiment(name)
        assert exp.criteria["roll_abs_max"].max == 15.0, name
        pitch = "pitch_rel_ground_abs_max" if name == "ramp" else "pitch_abs_max"
        assert exp.criteria[pitch].max == 15.0, name
        assert exp.criteria["body_contact_ticks"].max == 0, name
        assert exp.criteria["lateral_abs_max"].max == 0.5, name  # on the 2 m wide terrain, not round it
    assert load_experiment("rough").criteria["heading_change"].min == -20.0


def test_the_ramps_surface_runs_on_without_a_step_at_its_joints():
    exp = load_experiment("ramp")
    objects = expand(World(objects=exp.objects), 0).objects
    xs = np.linspace(0.5, 4.7, 4201)  # 1 mm apart
    profile = ground_height(objects, np.c_[xs, np.zeros_like(xs)])
    assert np.abs(np.diff(profile)).max() < 1e-3  # a 15 degree slope rises 0.27 mm per mm
