"""Experiment files and the schedule, without a network: the early end of a run."""

from __future__ import annotations

import msgspec
import pytest

from phasmid.services.experiment.schedule import ScheduleRunner
from phasmid.services.sim.run_length import RunLength
from phasmid.shared.schema import messages as m
from phasmid.shared.settings.experiment import Experiment, Step, load_experiment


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
