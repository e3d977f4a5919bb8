"""The launcher's supervision without a bus: which processes count as hung, and when a dead one
may start again (cli/orchestration/supervision.py)."""

from __future__ import annotations

from phasmid.cli.orchestration.supervision import RestartBudget, Watchdog
from phasmid.shared.schema.keys import Keys
from phasmid.shared.settings.config import SuperviseConfig

CFG = SuperviseConfig(hang_after=5.0, restart_delay=0.5, restart_delay_max=3.0, healthy_after=60.0)


def _watchdog() -> Watchdog:
    return Watchdog(session=None, keys=Keys("lauron"), cfg=CFG)  # type: ignore[arg-type]


def test_a_process_that_stops_answering_while_others_answer_is_hung():
    w = _watchdog()
    w.note(1, 0.01, at=100.0)
    w.note(2, 0.01, at=100.0)
    w.note(2, 0.01, at=110.0)
    assert w.hung({1: "sim", 2: "brain"}, now=110.5) == {"sim": "no status answer for 10.5 s (pid 1)"}


def test_when_nobody_answers_the_bus_is_suspected_not_each_process():
    w = _watchdog()
    w.note(1, 0.01, at=100.0)
    w.note(2, 0.01, at=100.0)
    assert w.hung({1: "sim", 2: "brain"}, now=120.0) == {}


def test_a_process_that_answers_but_whose_loop_stopped_passing_is_hung():
    w = _watchdog()
    w.note(1, 5.5, at=100.0)
    w.note(2, 0.1, at=100.0)
    assert list(w.hung({1: "sim", 2: "brain"}, now=100.2)) == ["sim"]


def test_a_process_outside_its_loop_or_never_heard_is_not_judged():
    w = _watchdog()
    w.note(1, None, at=100.0)  # starting up or finishing: no loop to watch
    w.note(3, 0.0, at=104.0)
    assert w.hung({1: "recorder", 2: "router", 3: "sim"}, now=104.5) == {}


def test_a_restarted_process_is_judged_afresh():
    w = _watchdog()
    w.note(1, 0.0, at=100.0)
    w.note(2, 0.0, at=120.0)
    w.forget(1)
    assert w.hung({1: "sim", 2: "brain"}, now=120.0) == {}


def test_restarts_back_off_and_stop_at_the_limit():
    b = RestartBudget(CFG, limit=3)
    delays = []
    now = 0.0
    while (plan := b.next("sim", now)) is not None:
        n, delay = plan
        delays.append(delay)
        b.restarted("sim", n, now)
        now += 1.0
    assert delays == [0.5, 1.0, 2.0]
    assert b.next("brain", now) == (1, 0.5)  # each process has a budget of its own


def test_the_restart_budget_is_whole_again_after_a_healthy_period():
    b = RestartBudget(CFG, limit=2)
    b.restarted("sim", 1, 0.0)
    b.restarted("sim", 2, 1.0)
    assert b.next("sim", 30.0) is None
    assert b.next("sim", 61.5) == (1, 0.5)


def test_the_delay_never_exceeds_its_cap():
    b = RestartBudget(CFG, limit=10)
    b.restarted("sim", 6, 0.0)
    assert b.next("sim", 1.0) == (7, 3.0)


def test_a_silent_process_is_named_for_its_silence_not_its_loop():
    w = _watchdog()
    w.note(1, 0.5, at=100.0)  # answered with a young loop, then nothing
    w.note(2, 0.0, at=105.0)
    assert w.hung({1: "sim", 2: "brain"}, now=104.9) == {}
    assert w.hung({1: "sim", 2: "brain"}, now=105.5) == {"sim": "no status answer for 5.5 s (pid 1)"}
