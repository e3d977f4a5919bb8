"""The leg-local behaviours of one leg: swing and stance, complementary, rated from what the leg
senses (docs/behaviours.md).

Plain functions of ticks, no networking. Per tick the leg gets the motivation for swing and
stance (from its per-pattern behaviour), its foot contact and its *sensed* stroke position (the
foot's forward kinematics from the measured joint angles, ``kinematics.sensed_strokes``), and
answers with the three traces of both behaviours, the active phase and the primitive input
u = 1 - r.

* The reflection r of the active behaviour rates the sensed foot against the behaviour's goal:
  swing, the anterior extreme position (AEP, stroke +1 of the step width); stance, the posterior
  extreme (stroke -1). r = 1 - u, where u is the primitive input whose trajectory puts the foot
  where it is, anticipated by at most ``gait.sensed_lead`` (the servo's tracking lag): the
  primitive is commanded a little ahead of the foot, and a foot that does not move makes no
  progress. The anticipation advances at the nominal rate: a swing takes ``swing_time`` at every
  speed (u linear in time: the cosine trajectory lifts off and touches down gently); a stance
  moves the foot back at a constant speed along the stroke, covering it in ``stance_time /
  speed``, so it moves the foot back at the commanded body speed and the duty factor rises as the
  walk slows (in stance the anticipation is ``sensed_lead_stroke``, in stroke units).
* A phase starts where the foot is: u begins where the ending phase had commanded the foot (the
  sensed position when nothing was running), so a stance that ends early (a Cruse PEP ahead of
  the stroke end) lifts off from there, without a jump back.
* A swing ends with ground contact, never on the clock: a touch-down after ``touchdown_after``
  of the swing ends it (early touch-down: r = 0 at once). Until then its reflection stays above
  "done" (``WAITING_FOR_CONTACT``), even as u reaches 1. A swing at its end without contact
  waits ``search_delay`` (0 by default) for its foot to arrive, then searches: the foot reaches
  lower, by ``search_depth`` (lift units) over ``search_time`` (the late touch-down: the edge of
  a platform, a hole), through the motor network's lift input (a negative ``elevate``). A
  touch-down in the search takes the reach back by ``search_lag`` (the command leads the foot
  by the servo's lag: held there it would press the foot on and lift the body), so the leg keeps
  the reach where its foot touched. A
  search that reaches the leg's reach without contact ends the swing as a *missed step*:
  counted (``missed_steps``) and logged, and the leg stands on what it finds.
  Loss of contact in stance slows the stance (the foot carries nothing): its anticipation
  advances at ``stance_without_contact`` of the rate.
* Elevator reflex: a swinging foot that meets an obstacle — ground contact before
  ``touchdown_after``, or a foot stopped short of its commanded path for ``blocked_ticks`` —
  retracts (u back by ``elevator_retract``), lifts higher and tries again, at most
  ``elevator_tries`` times. The extra lift grows with each try (``elevate`` from
  ``elevator_first`` to 1, in units of ``elevator_lift``: the last try uses the leg's whole lift range), and while it lasts
  the posture behaviours raise the body on the other legs (``PostureConfig.rise``), so the foot
  can step onto what it hit. When the last try meets the obstacle again, the foot stands on
  what it touches (a touch-down), or, held back without contact, the swing ends as a missed step.
* Where the step width is too small for the stroke to say anything (turning on the spot with
  a narrow inner side), progress runs at the nominal rate alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from phasmid.shared.model.behaviour import Behaviour, step_complementary
from phasmid.shared.settings.config import GaitConfig

# Reflection of a swing without ground contact near and at its end: just above "done", so the
# patterns wait for the touch-down, and low enough that the primitive (u = 0.97) keeps the foot
# below the standing height while the search lowers it further.
WAITING_FOR_CONTACT = 0.03
# Below this |step width| (stroke units) the stroke is too short to sense progress along it.
MIN_SENSED_WIDTH = 0.15
# A swing starts at most half-way: past that its lift would start on the way down.
SWING_START_MAX = 0.5
# A lift-off's contact flickers for a tick or two: a foot counts as lifted after this many ticks
# without contact (one tick let the reflex fire ~50 times in 30 s on flat ground, speed 1).
LIFTED_TICKS = 3
ELEVATE_FADE = 0.25  # of u: the elevator reflex's extra lift fades out over the swing's last quarter


def stroke_of(phase: str, u: float) -> float:
    """Normalised stroke position (+1 front, -1 rear) where the phase's primitive puts the foot at u."""
    b = (1.0 - math.cos(math.pi * min(1.0, max(0.0, u)))) / 2.0
    return 2.0 * b - 1.0 if phase == "swing" else 1.0 - 2.0 * b


def u_of(phase: str, stroke: float) -> float:
    """Inverse of ``stroke_of``: the primitive input that puts the foot at this stroke position."""
    x = min(1.0, max(-1.0, stroke))
    return math.acos(-x if phase == "swing" else x) / math.pi


def normalised(stroke: float, width: float) -> float | None:
    """The sensed stroke in units of the step width (+1 = the AEP end of this width), or None
    where the width is too small to tell."""
    if abs(width) < MIN_SENSED_WIDTH:
        return None
    return max(-1.5, min(1.5, stroke / width))


@dataclass
class LegSense:
    """What one leg senses in one tick."""

    stroke: float  # foot position along the stroke (sensed, stroke units: +1 front of a full stroke)
    contact: bool


@dataclass
class LegOutput:
    phase: str
    u: float
    swing: Behaviour
    stance: Behaviour
    position: float  # normalised sensed stroke (the commanded one where the width is too small)
    elevate: float


@dataclass
class LegBehaviours:
    """Swing and stance behaviours of one leg."""

    index: int
    gait: GaitConfig
    dt: float
    swing: Behaviour = field(default_factory=lambda: Behaviour("swing"))
    stance: Behaviour = field(default_factory=lambda: Behaviour("stance"))
    phase: str = "stance"
    u: float = 0.5  # input of the active primitive (its progress, anticipated)
    swing_ticks: int = 0  # ticks in the current swing
    touched_down: bool = False
    search: float = 0.0  # progress of the downward search for the ground at the swing's end (0 … 1)
    at_end: float = 0.0  # s this swing has stood at its end (u = 1) without contact
    missed: bool = False  # this swing's search ended without contact: a missed step
    missed_steps: int = 0  # missed steps since the start
    blocked: int = 0  # consecutive swing ticks with the foot held back from its command
    tries: int = 0  # elevator reflexes in this swing
    lifted: bool = False  # the swinging foot has left the ground (for LIFTED_TICKS in a row)
    airborne: int = 0  # consecutive swing ticks without contact
    elevate: float = 0.0
    stance_u0: float = 0.5  # stance input while not walking (the standing posture; random start)
    was_active: bool = False  # a phase was running last tick (its command is where the next begins)

    @property
    def alpha(self) -> float:
        return min(1.0, self.dt / self.gait.activity_tau)

    def step(self, want_swing: float, want_stance: float, sense: LegSense, width: float, speed: float,
             walking: bool, swing_pace: float = 1.0) -> LegOutput:
        """Advance one tick. ``swing_pace``: the swing runs this many times its nominal rate."""
        a = self.alpha
        self.swing.motivation += a * (want_swing - self.swing.motivation)
        self.stance.motivation += a * (want_stance - self.stance.motivation)
        active = step_complementary((self.swing, self.stance), a)
        position = normalised(sense.stroke, width)
        new_phase = active.name if active is not None else "stance"
        if new_phase != self.phase:
            self._begin(new_phase, position)
        if not walking:
            self.u = self.stance_u0 if self.phase == "stance" else self.u
        elif active is not None:
            self._advance(position, sense.contact, speed, swing_pace)
        # a tick with neither active (the hand-over's crossing) keeps the last command
        self.was_active = walking and (active is not None or self.was_active)
        current, other = (self.swing, self.stance) if self.phase == "swing" else (self.stance, self.swing)
        current.reflection = self._reflection()
        if position is not None:
            # the inactive behaviour rates the foot too: its primitive then waits where the foot
            # is, and takes over without first swinging the foot to where it ended last time
            other.reflection = 1.0 - u_of(other.name, position)
        shown = position if position is not None else stroke_of(self.phase, self.u)
        return LegOutput(self.phase, 1.0 - current.reflection, self.swing, self.stance, shown, round(self._lift_input(), 4))

    def _lift_input(self) -> float:
        """The swing's extra lift (units of ``elevator_lift``): the elevator reflex's, faded over the
        last quarter of the swing so the foot still comes down, or, negative, the search's reach
        below the swing's end (units of ``search_depth``)."""
        if self.phase != "swing":
            return 0.0
        if self.search > 0.0:
            return -min(1.0, self.search)
        return self.elevate * min(1.0, max(0.0, (1.0 - self.u) / ELEVATE_FADE))

    def _begin(self, phase: str, position: float | None) -> None:
        # Start where the ending phase had commanded the foot, not where it is sensed: during the
        # cross-fade both primitives are partly inhibited and the foot dips towards mid-stroke for
        # a few ticks (sensed 0.96 -> 0.13 after a touch-down): a stance begun there walked a
        # third as far with the CPG (forward, seed 0). The command is continuous this way.
        commanded = stroke_of(self.phase, self.u) if self.was_active else position
        self.phase = phase
        start = u_of(phase, commanded) if commanded is not None else 0.0
        self.u = min(start, SWING_START_MAX) if phase == "swing" else start
        self.touched_down = self.lifted = self.missed = False
        self.swing_ticks = self.blocked = self.tries = self.airborne = 0
        self.elevate = self.search = self.at_end = 0.0

    def _advance(self, position: float | None, contact: bool, speed: float, swing_pace: float) -> None:
        if self.phase == "swing":
            self._advance_swing(position, contact, swing_pace)
        else:
            self._advance_stance(position, contact, speed)

    def _advance_swing(self, position: float | None, contact: bool, pace: float) -> None:
        g = self.gait
        self.swing_ticks += 1
        if self.touched_down or self.missed:  # this swing has ended: it waits for the stance to take over
            return
        if contact and self.u >= g.touchdown_after:
            self.touched_down = True
            # found in the search: its command has run ahead of the foot by the servo's lag, and
            # held there it presses the foot on and lifts the body; it goes back to where the foot touched
            self.search = max(0.0, self.search - g.search_lag / g.search_time)
        if self.u >= 1.0 and not self.touched_down and not self.missed:
            # at the swing's end without the ground: wait for the foot to arrive, then reach lower
            # for it, up to the leg's reach
            self.at_end += self.dt
            if self.at_end < g.search_delay:
                return
            self.search += self.dt / g.search_time
            if self.search >= 1.0:
                self.missed = True
                self.missed_steps += 1
            return
        nominal = self.u + pace * self.dt / g.swing_time  # near-constant swing duration at every speed
        if position is None:
            self.u = min(1.0, nominal)
            return
        reach = u_of("swing", position) + g.sensed_lead
        if self._obstructed(contact, nominal > reach):
            return
        self.u = min(1.0, max(self.u, min(nominal, reach)))

    def _advance_stance(self, position: float | None, contact: bool, speed: float) -> None:
        """The stance foot moves back at a constant speed along its stroke (the body's speed, the
        same for every leg on the ground: feet moving back at different speeds would push against
        each other and slip); its command stays within ``sensed_lead_stroke`` of the sensed foot."""
        g = self.gait
        rate = 2.0 * speed / g.stance_time * (1.0 if contact else g.stance_without_contact)  # stroke units/s
        now = stroke_of("stance", self.u)
        nominal = now - rate * self.dt
        if position is not None:
            nominal = min(now, max(nominal, position - g.sensed_lead_stroke))
        self.u = max(self.u, u_of("stance", nominal))

    def _obstructed(self, contact: bool, held_back: bool) -> bool:
        """The elevator reflex: True (and u retracted) when the swinging foot met an obstacle."""
        g = self.gait
        self.airborne = 0 if contact else self.airborne + 1
        self.lifted = self.lifted or self.airborne >= LIFTED_TICKS
        self.blocked = self.blocked + 1 if held_back and self.u < g.touchdown_after else 0
        # a contact counts once the foot has left the ground: at lift-off it is still down
        early_contact = contact and self.lifted and g.elevator_from < self.u < g.touchdown_after
        if not (early_contact or self.blocked >= g.blocked_ticks):
            return False
        if self.tries >= g.elevator_tries:  # no try left: stand on what the foot found, or give the step up
            if contact:
                self.touched_down = True
            else:
                self.missed = True
                self.missed_steps += 1
            return True
        self.tries += 1
        self.blocked = 0
        # the first try lifts by elevator_first, the last by the whole elevator_lift
        growth = (self.tries - 1) / (g.elevator_tries - 1) if g.elevator_tries > 1 else 1.0
        self.elevate = g.elevator_first + (1.0 - g.elevator_first) * growth
        self.u = max(0.0, self.u - g.elevator_retract)
        return True

    def _reflection(self) -> float:
        if self.phase == "stance":
            return max(0.0, 1.0 - self.u)
        if self.touched_down or self.missed:
            return 0.0
        return max(WAITING_FOR_CONTACT, 1.0 - self.u)

    def done(self, phase: str) -> bool:
        """This leg is in ``phase`` and has reached its goal."""
        b = self.swing if phase == "swing" else self.stance
        return self.phase == phase and b.reflection <= self.gait.done_below
