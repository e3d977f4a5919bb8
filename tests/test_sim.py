"""The sim's own rules that need no physics: what it does with stale commands."""

from __future__ import annotations

from phasmid.services.sim.simulation import standing_if_stale
from phasmid.shared.schema import messages as m
from phasmid.shared.world import robot as R


def _cmd(leg: int, tick: int) -> m.LegCommand:
    return m.LegCommand(tick=tick, stamp=tick * 0.01, leg=leg, q=[0.1, 0.2, 1.0, -1.0], walking=True,
                        primitive="swing")


def test_a_leg_whose_newest_command_is_too_old_is_driven_to_the_standing_pose():
    commands = [_cmd(0, 100), _cmd(1, 75), _cmd(2, 74), None, _cmd(4, 99), _cmd(5, 10)]
    out, stale = standing_if_stale(commands, tick=100, max_age=25)
    assert stale == [2, 5]
    for leg in stale:
        assert list(out[leg].q) == list(R.STANDING_POSE)
    assert out[0] is commands[0] and out[1] is commands[1] and out[4] is commands[4]
    assert out[3] is None  # never commanded: it keeps its target (the standing pose at start)


def test_fresh_commands_pass_unchanged():
    commands = [_cmd(i, 99) for i in range(6)]
    out, stale = standing_if_stale(commands, tick=100, max_age=25)
    assert stale == [] and out == commands
