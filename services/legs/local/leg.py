"""The leg-local behaviours of one leg (SPEC §3): swing and stance, complementary.

Plain functions of ticks, no networking. Per tick the leg gets the motivation for swing and
stance (from its per-pattern behaviour), its foot contact and foot position, and answers with
the three traces of both behaviours, the active phase and the primitive input u = 1 - r.

* Motivations follow their requested values with the time constant ``gait.activity_tau``, and
  activities follow activations: the hand-over from swing to stance is a smooth cross-fade,
  which the motor layer's goal-out turns into a smooth blend of the two primitives.
* The active behaviour's reflection runs 1 -> 0 with its progress (duration ``swing_time`` or
  ``stance_time`` at speed 1); u = 1 - r drives its primitive.
* Ground contact modulates the phases: a touch-down after ``touchdown_after`` of the swing ends
  it (early touch-down: r = 0 at once); a swing that reached its end without contact is
  extended (r held just above "done") for up to ``swing_extension`` of its time — the late
  touch-down — and ends anyway after that.
* Loss of contact in stance extends the stance: while the foot carries nothing its progress runs
  at ``stance_without_contact`` of the normal rate. (Cutting the stance short instead ended most
  front-leg stances half-way: on this robot a stance front foot carries little and is off the
  ground in ~60 % of its stance on flat ground, measured open loop and with the SNN.) This is
  also what lets CPG Local drift: each leg's stance now depends on its own contacts.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from phasmid.shared.behaviour import Behaviour, step_complementary
from phasmid.shared.config import GaitConfig

# Reflection of a swing whose end came without ground contact: just above "done", so the
# patterns keep waiting for the late touch-down, and low enough that the primitive (u = 0.97)
# keeps the foot below the standing height, searching for the ground.
WAITING_FOR_CONTACT = 0.03
# A leg that starts walking begins its first phase half-way: the feet stand at the middle of
# their stroke, and half-way is where both primitives put them (stroke 0).
FIRST_PHASE_START = 0.5


@dataclass
class LegOutput:
    phase: str
    u: float
    swing: Behaviour
    stance: Behaviour


@dataclass
class LegBehaviours:
    """Swing and stance behaviours of one leg."""

    index: int
    gait: GaitConfig
    dt: float
    swing: Behaviour = field(default_factory=lambda: Behaviour("swing"))
    stance: Behaviour = field(default_factory=lambda: Behaviour("stance"))
    phase: str = "stance"
    progress: float = 0.0  # of the active phase, 0 -> 1 (a swing may run on to 1 + extension)
    touched_down: bool = False
    was_walking: bool = False
    first_phase: bool = True

    @property
    def alpha(self) -> float:
        return min(1.0, self.dt / self.gait.activity_tau)

    def step(self, want_swing: float, want_stance: float, contact: bool, speed: float, walking: bool) -> LegOutput:
        """Advance one tick."""
        if walking and not self.was_walking:
            self.first_phase = True
            self.progress = FIRST_PHASE_START
        self.was_walking = walking
        a = self.alpha
        self.swing.motivation += a * (want_swing - self.swing.motivation)
        self.stance.motivation += a * (want_stance - self.stance.motivation)
        active = step_complementary((self.swing, self.stance), a)
        # standing (not walking, nothing active) counts as stance: the feet are on the ground
        new_phase = active.name if active is not None else ("stance" if not walking else self.phase)
        if new_phase != self.phase:
            self.phase = new_phase
            self.progress = FIRST_PHASE_START if self.first_phase else 0.0
            self.touched_down = False
        if active is not None and walking:
            self.first_phase = False
            if self.phase == "swing":
                self.progress += speed * self.dt / self.gait.swing_time
            else:
                rate = 1.0 if contact else self.gait.stance_without_contact
                self.progress += rate * speed * self.dt / self.gait.stance_time
        self._reflect(contact)
        current = self.swing if self.phase == "swing" else self.stance
        return LegOutput(self.phase, 1.0 - current.reflection, self.swing, self.stance)

    def _reflect(self, contact: bool) -> None:
        g = self.gait
        if self.phase == "swing":
            if contact and self.progress >= g.touchdown_after:
                self.touched_down = True
            if self.touched_down or self.progress >= 1.0 + g.swing_extension:
                self.swing.reflection = 0.0
            elif self.progress >= 1.0:
                self.swing.reflection = WAITING_FOR_CONTACT
            else:
                self.swing.reflection = 1.0 - self.progress
        else:
            self.stance.reflection = max(0.0, 1.0 - self.progress)

    def done(self, phase: str) -> bool:
        """This leg is in ``phase`` and has reached its goal."""
        b = self.swing if phase == "swing" else self.stance
        return self.phase == phase and b.reflection <= self.gait.done_below
