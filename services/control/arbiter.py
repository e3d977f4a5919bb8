"""Arbitration between command sources (docs/architecture.md, the control interface): priority,
deadman, sticky pattern.

Plain functions of simulated time, no networking."""

from __future__ import annotations

from dataclasses import dataclass, field

import msgspec

from phasmid.shared.schema import messages as m
from phasmid.shared.settings.config import ControlConfig


@dataclass
class _Held:
    command: m.ControlCommand
    received: float  # simulated time
    order: int  # arrival order, for ties between equal priorities

    def expires(self, default_hold: float) -> float:
        return self.received + (self.command.hold if self.command.hold is not None else default_hold)


@dataclass
class Arbiter:
    """Keeps the newest command per source and resolves the winner at each tick."""

    cfg: ControlConfig
    held: dict[str, _Held] = field(default_factory=dict)
    pattern: str = ""
    _arrivals: int = 0

    def __post_init__(self) -> None:
        self.pattern = self.pattern or self.cfg.default_pattern

    def priority(self, source: str) -> int:
        return self.cfg.priorities.get(source, self.cfg.default_priority)

    def max_hold(self, source: str) -> float:
        return self.cfg.max_holds.get(source, self.cfg.default_max_hold)

    def offer(self, source: str, command: m.ControlCommand, now: float) -> float | None:
        """A command arrived from ``source`` at simulated time ``now``; the hold it asked for
        when that was longer than the source may hold (and was cut), else None."""
        self._arrivals += 1
        asked = None
        if command.hold is not None and command.hold > self.max_hold(source):
            asked = command.hold
            command = msgspec.structs.replace(command, hold=self.max_hold(source))
        if command.release:
            self.held.pop(source, None)
            return None
        if source not in self.held and len(self.held) >= self.cfg.max_sources:
            # full: the new source takes the place of the one that would lose to every other
            # (lowest priority, oldest), or is ignored if it would lose to all of them itself
            loser = min(self.held, key=lambda s: (self.priority(s), self.held[s].order))
            if self.priority(source) < self.priority(loser):
                return asked
            del self.held[loser]
        self.held[source] = _Held(command, now, self._arrivals)
        return asked

    def live(self, now: float) -> list[str]:
        """Sources whose newest command is still valid, best first."""
        alive = [(s, h) for s, h in self.held.items() if h.expires(self.cfg.default_hold) >= now]
        alive.sort(key=lambda sh: (-self.priority(sh[0]), -sh[1].order))
        return [s for s, _ in alive]

    def resolve(self, tick: int, stamp: float) -> m.Drive:
        """The drive of this tick: the best live source's command, or stop."""
        for s in [s for s, h in self.held.items() if h.expires(self.cfg.default_hold) < stamp]:
            del self.held[s]  # the deadman: silent too long
        live = self.live(stamp)
        if not live:
            return m.Drive(tick=tick, stamp=stamp, direction="stop", pattern=self.pattern, source="none")  # type: ignore[arg-type]
        cmd = self.held[live[0]].command
        if cmd.pattern is not None:
            self.pattern = cmd.pattern
        return m.Drive(tick=tick, stamp=stamp, direction=cmd.direction, pattern=self.pattern,  # type: ignore[arg-type]
                       speed=cmd.speed, turn=cmd.turn, source=live[0])
