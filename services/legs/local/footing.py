"""Where the legs in front found footing: leg odometry and a memory of touch-downs, so that a
swing of a leg behind lands on the ground its front neighbours stood on (Cruse's rule 4, in the
form this body allows; docs/behaviours.md).

Walknet's rule 4 aims a swing at where the leg in front stands: the stick insect's ranges touch,
so the hind foot can be put down just behind the middle one. LAURON's do not: at full stroke the
front feet stand 0.41-0.51 m ahead of the body's centre, the middle 0.00-0.11, the hind -0.48 to
-0.38 m, so a foot can never reach where its anterior neighbour stands (30-38 cm further on). What
the rule carries here is the footing itself: where on its path and at what height a front leg
touched down, so that the legs behind, arriving there a few steps later, expect that ground —
higher on a box or a step, lower past its edge — instead of meeting it with the elevator reflex
or searching for it.

Everything is sensed like a robot senses it: the feet from the joints (forward kinematics), the
contacts, the IMU's roll and pitch. The odometry is the legs': the body's travel is how far the
feet on the ground have moved back (levelled), its height over the start's ground the mean of
the stance feet's ground less their height under the body. Every node of the legs-local layer
computes the same from the same messages.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from phasmid.shared.model.attitude import levelled
from phasmid.shared.model.line_fit import fit_line
from phasmid.shared.schema import messages as m
from phasmid.shared.world import robot as R

from .cruse import ANTERIOR
from .kinematics import feet_in_body_frame
from .params import PostureParams

LIFT_M = R.LIFT_UNIT_M  # m of foot height per lift unit
MEMORY = 12  # touch-downs remembered per leg: the ~4 s its neighbour behind takes to arrive there
SPEED_TAU = 0.5  # s: the odometry's speed is smoothed over about a step


@dataclass
class Footing:
    """Leg odometry, the touch-downs seen, and the height each swing anticipates."""

    cfg: PostureParams
    mid_x: list[float]  # m: each leg's foot ahead of the body's centre at mid-stroke (standing)
    per_stroke_x: list[float]  # m the foot moves forward per stroke unit
    swing_time: float = 0.5  # s of a swing at its nominal pace (GaitConfig.swing_time)
    dt: float = 0.01
    travel: float = 0.0  # m the body has walked forward, from the stance feet
    speed: float = 0.0  # m/s forward, the travel's rate (smoothed over ``SPEED_TAU``)
    body_z: float = 0.0  # m the body stands over the start's ground, from the stance feet
    ground: dict[int, float] = field(default_factory=dict)  # m: the ground each stance foot stands on
    # each leg's touch-downs: (m along the path walked, m of ground height), the latest last
    found: dict[int, deque[tuple[float, float]]] = field(
        default_factory=lambda: {i: deque(maxlen=MEMORY) for i in range(R.LEG_COUNT)})
    anticipated: np.ndarray = field(default_factory=lambda: np.zeros(R.LEG_COUNT))  # lift units, per swing
    _feet: list[tuple[float, float, float]] | None = None
    _phase: dict[int, str] = field(default_factory=dict)
    _contact: list[bool] = field(default_factory=lambda: [False] * R.LEG_COUNT)
    _seeking: set[int] = field(default_factory=set)  # legs whose foot has not found ground since their swing
    # the ground ahead as the run's sensing node reports it (ground/profile of tick - 1), None
    # without one: the legs with nobody in front of them anticipate from it
    profile: m.GroundProfile | None = None
    # 0 … 1: how far a front leg's swing is about to step up onto sensed ground (of a lift unit):
    # the body rises for it as for an elevator reflex, before the foot gets there
    rise_ahead: float = 0.0

    def step(self, feet: np.ndarray, contacts: m.FootContacts, attitude: tuple[float, float] | None,
             previous: Mapping[int, m.LegBehaviour | None], walking: bool, disabled: frozenset[int]) -> dict[int, float]:
        """One tick: the odometry, the touch-downs of tick - 1 (``previous``: every leg's behaviour
        message), and each swinging leg's anticipated height (``anticipated``, lift units: + the
        foot lands higher than it stood). Returns the legs that touched down and the anticipation
        their swing had reached: their stance keeps it (the caller adds it to the leg's height)."""
        now = levelled(feet.tolist(), attitude)
        before, self._feet = self._feet, now
        # the feet that stood on the ground last tick too: their move since then is the body's
        # (one touching down now moved with its swing, one without contact may slide)
        stance = [i for i in range(R.LEG_COUNT) if i not in disabled and contacts.contact[i] and self._contact[i]
                  and (b := previous.get(i)) is not None and b.phase == "stance" and self._phase.get(i) == "stance"]
        self._contact = list(contacts.contact)
        if walking and before is not None and stance:  # they moved back by what the body walked
            moved = sum(before[i][0] - now[i][0] for i in stance) / len(stance)
            self.travel += moved
            self.speed += (moved / self.dt - self.speed) * min(1.0, self.dt / SPEED_TAU)
        known = [i for i in stance if i in self.ground and i not in self._seeking]
        if known:
            self.body_z = sum(self.ground[i] - now[i][2] for i in known) / len(known)
        landed: dict[int, float] = {}
        self.rise_ahead = 0.0
        for i in range(R.LEG_COUNT):
            b = previous.get(i)
            if b is None or i in disabled:
                continue
            was = self._phase.get(i)
            self._phase[i] = b.phase
            if b.phase == "swing":
                self._seeking.add(i)  # the ground its foot finds next is a footing
                self.anticipated[i] = self._anticipate(i, b, disabled) if walking else 0.0
                continue
            if was == "swing" and self.anticipated[i] != 0.0:  # the touch-down: its stance keeps the anticipation
                landed[i] = float(self.anticipated[i])
            self.anticipated[i] = 0.0
            if contacts.contact[i] and (i in self._seeking or i not in self.ground):
                # the foot's first ground contact since its swing, at the touch-down or later (a
                # missed step, a stance a pattern switch began in the air): the ground under it.
                # Taken at the phase's change alone, a switch's stance begun 10 cm up was
                # remembered as a footing 10 cm high (switching, seed 0: an 11 cm step down
                # anticipated on flat ground)
                z = self.body_z + now[i][2]
                if i in self._seeking and walking:
                    self.found[i].append((self.travel + now[i][0], z))
                self._seeking.discard(i)
                self.ground[i] = z
        return landed

    def _anticipate(self, leg: int, b: m.LegBehaviour, disabled: frozenset[int]) -> float:
        """Lift units this swing (its message ``b`` of tick - 1) lands higher (+) or lower (-)
        than its foot stood: how much higher the leg in front of it (on its side, a lost one
        bridged) found the ground where this foot will come down than where this foot stood,
        taken on over the swing's first part (``footing_ramp``) so the foot does not jump at
        lift-off. Both heights are that one leg's touch-downs, a step or two apart: the
        odometry's height drifts (~2 cm in the 4 s between a front foot's touch-down and the
        middle one's there, on flat ground), a step's does not."""
        c = self.cfg
        front = ANTERIOR.get(leg)
        while front is not None and front in disabled:
            front = ANTERIOR.get(front)
        # the swing's end: the stroke's front (+ the step width) about the leg's centre, where the
        # body will have walked on to by then
        ahead = self.speed * max(0.0, 1.0 - b.u) * self.swing_time
        lands = ahead + self.mid_x[leg] + (b.centre + b.step_width) * self.per_stroke_x[leg]  # m ahead of the body now
        if front is None:  # nobody in front: what the sensing node felt there, if it is sure
            sensed, here = self._sensed_near(leg, lands), self.ground.get(leg)
            if sensed is None or here is None:
                return 0.0
            step = self.body_z + sensed + R.FOOT_RADIUS - here  # the foot's centre stands a radius above the ground
            if step >= c.footing_band:
                self.rise_ahead = max(self.rise_ahead, min(1.0, step / LIFT_M))
        else:
            last = self.found[leg]
            if not last:
                return 0.0
            there, here = self._ground_near(front, self.travel + lands), self._ground_near(front, last[-1][0])
            if there is None or here is None:
                return 0.0
            step = there - here
        if abs(step) < c.footing_band:  # the ground's and the odometry's noise: no step there
            return 0.0
        share = min(1.0, max(0.0, b.u) / c.footing_ramp)
        return share * max(-c.footing_max, min(c.footing_max, step / LIFT_M))

    def _sensed_near(self, leg: int, ahead: float) -> float | None:
        """The sensed ground's height (m, levelled, from the body's centre) at ``ahead`` (m ahead
        of the body) on the leg's side: the line through the profile's bins within
        ``footing_window`` of it (three at least), or None: no profile, a bin there not confident
        (``sensed_confidence``), or an edge (a bin further than half ``footing_band`` off that
        line: a ramp's bins lie on it, a step's do not): there the reflexes meet what comes."""
        p, c = self.profile, self.cfg
        if p is None:
            return None
        heights, confidence = (p.left, p.left_confidence) if R.LEGS[leg].is_left else (p.right, p.right_confidence)
        half_bin = (p.x[1] - p.x[0]) / 2 if len(p.x) > 1 else 0.0
        # the bins that reach into the window: at least three, so a step shows off their line
        near = [i for i, x in enumerate(p.x) if abs(x - ahead) <= c.footing_window + half_bin]
        if len(near) < 3 or any(confidence[i] < c.sensed_confidence for i in near):
            return None
        xs, zs = [p.x[i] for i in near], [heights[i] for i in near]
        mx, mz, rising = fit_line(xs, zs)
        if max(abs(mz + rising * (x - mx) - z) for x, z in zip(xs, zs, strict=True)) > c.footing_band / 2:
            return None
        return mz + rising * (ahead - mx)

    def _ground_near(self, leg: int, along: float) -> float | None:
        """The ground ``leg`` found within ``footing_window`` of ``along``, or None: nothing
        there, or an edge (ground of two heights within the window). At an edge the swing meets
        what is there as before (the elevator reflex, the search): taking the nearest instead put
        feet down before a box with its top's height anticipated, where the search could not
        reach the ground (a missed step)."""
        c = self.cfg
        near = [z for x, z in self.found[leg] if abs(x - along) <= c.footing_window]
        if not near or max(near) - min(near) > c.footing_band:
            return None
        return sum(near) / len(near)


def stroke_line(protraction: float, straight: float) -> tuple[list[float], list[float]]:
    """Each leg's foot x (body frame, m) standing at mid-stroke, and how far it moves forward
    per stroke unit (forward kinematics of the standing pose and one stroke unit ahead)."""
    q0 = np.asarray(R.STANDING_POSE, dtype=float)
    ahead = np.array([q0 + R.fore_aft_joints(leg, protraction, straight) for leg in R.LEGS])
    mid = feet_in_body_frame(np.array([q0] * R.LEG_COUNT))[:, 0]
    return mid.tolist(), (feet_in_body_frame(ahead)[:, 0] - mid).tolist()
