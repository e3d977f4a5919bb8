"""The posture behaviours: the body's height, its level and the legs' load (docs/behaviours.md).

Beside the leg behaviours, LAURON's behaviour-based control has behaviours for the body as a
whole. Here there are three, in the same formalism (motivation, activation, activity,
reflection), each giving every leg a height correction in lift units (+ the foot higher under
the body, the leg shorter; - the leg extended; 1 unit = 0.12 m at the foot, the swing's lift):

* **body height** keeps the body at its standing height above the feet on the ground: the mean
  height of the supporting feet under the body (forward kinematics of the measured joints)
  against the standing pose's, raised while a swing's elevator reflex tries to step onto an
  obstacle (``PostureConfig.rise``);
* **levelling** turns the body level across and, beyond what the legs level by themselves,
  parallel to the ground's slope along it (``PostureParams.follow_slope``): roll and pitch from
  the IMU's gyro and accelerometer (a complementary filter, shared/model/attitude.py), each leg
  extended or shortened by its distance along the tilt (the leg on the low side extends);
* **load** evens the load over the supporting legs: a foot bearing much less than its share of
  the weight (sensed contact force) extends its leg, one bearing much more shortens it. A foot's
  share is what the support polygon gives it (the feet's statics about the centre of mass), so
  the feet beside a lost leg are expected to carry more.
  A stance foot that has had no ground contact for a while (``PostureConfig.ground_after``)
  stands in the air and bears nothing (``airborne``); with ``ground_rate`` > 0 its leg reaches
  down until the foot finds ground, and the levelling does not shorten it meanwhile.

Each behaviour integrates its correction while its error persists (so the body stays where the
behaviour put it when the error is gone), at a rate scaled by its activity. Its reflection
rates the error (0: at the goal). The corrections add up to a leg's ``height``. Both of its
primitives take the height in their lift input, so the posture is decoded from spikes with the
step (services/legs/motor). The legs in the air keep their correction: their next touch-down is
then aimed at the ground the posture expects.

Every node of the legs-local layer computes the same from the same sensors (all six legs'
joints and contacts, and the IMU, are in every tick's messages), so one process and six agree.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from phasmid.shared.model.attitude import AttitudeFilter, levelled
from phasmid.shared.model.behaviour import Behaviour
from phasmid.shared.model.line_fit import fit_line
from phasmid.shared.schema import messages as m
from phasmid.shared.world import robot as R
from phasmid.shared.world.statics import centre_of_mass_xy, static_shares

from .footing import Footing
from .kinematics import feet_in_body_frame
from .params import PostureParams

NAMES = ("body_height", "levelling", "load")
LIFT_M = R.LIFT_UNIT_M  # m of foot height per lift unit
_STANDING_FEET = feet_in_body_frame([list(R.STANDING_POSE)] * R.LEG_COUNT)
STANDING_FOOT_Z = float(np.mean(_STANDING_FEET[:, 2]))  # m, body frame: the feet's height under the body standing


@dataclass
class PostureBehaviours:
    """The three posture behaviours and each leg's accumulated corrections (lift units)."""

    cfg: PostureParams
    dt: float
    search_depth: float = 0.0  # lift units of a swing's search at its end (GaitConfig.search_depth)
    # time the feet in the air (``airborne``): only where something asks (the Cruse support check,
    # the ground reach), so the default tick does not pay for it
    count_air: bool = True
    behaviours: dict[str, Behaviour] = field(default_factory=lambda: {n: Behaviour(n) for n in NAMES})
    corrections: dict[str, np.ndarray] = field(default_factory=lambda: {n: np.zeros(R.LEG_COUNT) for n in NAMES})
    # each leg's last behaviour message seen: (phase, elevate), for the search's hand-over
    _last: dict[int, tuple[str, float]] = field(default_factory=dict)
    # s each leg's foot has been without ground contact in stance or in its search (``airborne``)
    airborne_for: np.ndarray = field(default_factory=lambda: np.zeros(R.LEG_COUNT))
    reach: np.ndarray = field(default_factory=lambda: np.zeros(R.LEG_COUNT))  # lift units, the ground contact reach
    shift: float = 0.0  # lift units every leg is shortened by, for the legs beyond their range (height)
    # where the legs in front found footing (``cfg.footing``, rule 4): each swing's anticipated height
    footing: Footing | None = None
    attitude: AttitudeFilter | None = None  # made from ``cfg.attitude`` on the first reading
    slope: float = 0.0  # rad: the pitch the levelling turns the body to (``_follow_slope``)

    @property
    def height(self) -> np.ndarray:
        """Each leg's posture height (lift units), the sum of the three, within the leg's range.

        With ``cfg.level_first``, where a leg would extend beyond its range, every leg shortens
        by the excess instead (``shift``, followed at the levelling's pace): the body comes lower
        and keeps its attitude (the level before the height). Clipped alone, the legs at their
        limit stopped following the levelling and the body tipped towards them (the 12 cm box,
        Cruse, seed 2, reach on: pitch 19.8°, 8.4° with the shift). Taken at once, a search's
        hand-over jerked every leg by 3 cm."""
        c = self.cfg
        h = np.clip(sum(self.corrections.values()) + self.reach + self.shift, -c.max_extend, c.max_shorten)
        if self.footing is None:
            return h
        return np.clip(h + self.footing.anticipated, -c.footing_max, c.footing_max)

    def _follow_excess(self, disabled: frozenset[int]) -> None:
        """``shift`` towards how far the most extended leg is beyond its range."""
        c = self.cfg
        h = sum(self.corrections.values()) + self.reach
        used = [i for i in range(R.LEG_COUNT) if i not in disabled]
        excess = max(0.0, -float(np.min(h[used])) - c.max_extend) if used else 0.0
        self.shift += (excess - self.shift) * min(1.0, self.dt / c.level_tau)

    def step(self, joints: m.JointState, contacts: m.FootContacts, imu: m.ImuReading | None, walking: bool,
             disabled: frozenset[int] = frozenset(), rise: float = 0.0,
             previous: Mapping[int, m.LegBehaviour | None] | None = None, feet: np.ndarray | None = None,
             profile: m.GroundProfile | None = None) -> np.ndarray:
        """One tick: update the behaviours from the sensed feet, loads and attitude; the legs' heights.
        ``rise`` (0 … 1): a swing's elevator reflex asks the body to rise by that share of ``cfg.rise``.
        ``previous``: every leg's behaviour message of tick - 1, where a swing that found the ground
        lower than expected hands its search's reach on to the leg's height. ``feet``: the feet
        in the body frame from ``joints`` where the caller has them already. ``profile``: the
        sensed ground ahead (ground/profile of tick - 1), where the run senses it."""
        c = self.cfg
        self._take_over_searches(previous or {})
        alpha = min(1.0, self.dt / c.activity_tau)
        feet = feet_in_body_frame(joints.position) if feet is None else feet
        attitude = None
        if imu is not None:
            if self.attitude is None:
                self.attitude = AttitudeFilter(c.attitude, self.dt)
            attitude = self.attitude.update(imu)
        support = [i for i in range(R.LEG_COUNT) if contacts.contact[i] and i not in disabled]
        enough = len(support) >= 3  # fewer feet on the ground carry no posture worth correcting
        reaching = self._reaching(contacts, disabled, previous or {}, walking) if self.count_air else None
        if self.footing is not None:  # a swing that anticipated its footing keeps it in stance
            self.footing.profile = profile
            for j, kept in self.footing.step(feet, contacts, attitude, previous or {}, walking, disabled).items():
                self.corrections["body_height"][j] += kept
            rise = max(rise, self.footing.rise_ahead)  # a step sensed ahead raises the body as a reflex would
        errors = {
            "body_height": self._height_error(feet, support, rise * c.rise) if enough else np.zeros(R.LEG_COUNT),
            "levelling": (self._level_error(feet, attitude, self._follow_slope(feet, support, attitude))
                          if enough and attitude is not None else np.zeros(R.LEG_COUNT)),
            "load": self._load_error(contacts, support, feet, attitude) if enough else np.zeros(R.LEG_COUNT),
        }
        scale = {"body_height": c.height_tolerance / LIFT_M, "levelling": c.level_tolerance * c.lever / LIFT_M,
                 "load": c.load_tolerance}
        rate = {"body_height": 1.0 / c.height_tau, "levelling": 1.0 / c.level_tau, "load": c.load_rate}
        for name, b in self.behaviours.items():
            b.motivation = 1.0 if (walking and c.enabled) else 0.0
            b.follow(alpha)
            err = errors[name]
            if enough:  # with fewer feet down nothing is measured: the rating stands
                b.reflection = min(1.0, float(np.abs(err).max()) / scale[name])
            if name in ("body_height", "load"):  # the supporting legs carry the body: a swing keeps its height
                self.corrections[name][support] += b.activity * rate[name] * self.dt * err[support]
            else:
                step = b.activity * rate[name] * self.dt * err
                if reaching is not None:  # never lift a foot that seeks the ground
                    step[reaching] = np.minimum(step[reaching], 0.0)
                self.corrections[name] += step
            if name == "load" and reaching is not None:  # the ground reach: a foot in the air bears nothing
                self.reach[reaching] -= b.activity * c.ground_rate * self.dt
            self.corrections[name].clip(-c.max_extend, c.max_shorten, out=self.corrections[name])
        if reaching is not None:  # a foot on the ground gives its reach back: flicker's reaches do not add up
            self.reach[support] *= 1.0 - min(1.0, self.dt / c.ground_release)
            np.clip(self.reach, -c.max_extend, 0.0, out=self.reach)
        if c.level_first:
            self._follow_excess(disabled)
        return self.height

    def airborne(self) -> frozenset[int]:
        """The legs whose feet have had no ground contact for longer than ``cfg.ground_after``,
        in stance or in the search before it (the Cruse lift-off counts only stance legs)."""
        return frozenset(int(i) for i in np.flatnonzero(self.airborne_for > self.cfg.ground_after + 1e-9))

    def _reaching(self, contacts: m.FootContacts, disabled: frozenset[int],
                  previous: Mapping[int, m.LegBehaviour | None], walking: bool) -> np.ndarray | None:
        """Time the feet in the air; the legs whose stance foot has had no ground contact for
        longer than ``cfg.ground_after`` (a mask), None without the reach. Each leg's phase is
        its behaviour message of tick - 1."""
        c = self.cfg
        stance = np.zeros(R.LEG_COUNT, dtype=bool)
        for i in range(R.LEG_COUNT):
            b = previous.get(i)
            # a swing's search counts too: a missed step is a stance foot in the air from its start
            seeking = b is not None and (b.phase == "stance" or b.elevate < 0.0)
            in_air = walking and seeking and not contacts.contact[i] and i not in disabled
            self.airborne_for[i] = self.airborne_for[i] + self.dt if in_air else 0.0
            stance[i] = b is not None and b.phase == "stance"
        if c.ground_rate <= 0.0:
            return None
        return stance & (self.airborne_for > c.ground_after + 1e-9)

    def _take_over_searches(self, previous: Mapping[int, m.LegBehaviour | None]) -> None:
        """A swing that ended in its search stood on ground that much lower: its leg keeps the
        reach in stance (no jump back to the expected height at the hand-over), and the body
        height and levelling take it from there."""
        for j, b in previous.items():
            if b is None:  # not heard yet
                continue
            before = self._last.get(j)
            if before is not None and before[0] == "swing" and b.phase == "stance" and before[1] < 0.0:
                reach = before[1] * self.search_depth  # lift units, < 0: the leg extends
                self.corrections["body_height"][j] += min(0.0, reach + self.cfg.handover_band)
            self._last[j] = (b.phase, b.elevate)

    def _height_error(self, feet: np.ndarray, support: list[int], rise: float) -> np.ndarray:
        """How much higher (lift units) the body stands over its supporting feet than standing
        (raised by ``rise`` lift units), for every leg: + shortens the legs, lowering the body."""
        z = feet[:, 2].tolist()
        above = -sum(z[i] for i in support) / len(support)  # m: the body above its feet on the ground
        return np.full(R.LEG_COUNT, (above - (-STANDING_FOOT_Z + rise * LIFT_M)) / LIFT_M)

    def _follow_slope(self, feet: np.ndarray, support: list[int], attitude: tuple[float, float]) -> float:
        """The pitch (rad) the levelling turns the body to: ``cfg.follow_slope`` of the ground's
        slope along the body beyond ``cfg.level_reach`` (the slope the legs level by themselves),
        smoothed over ``cfg.slope_tau``. The slope is the line through the supporting feet's
        heights against how far ahead they stand (levelled), and, with a sensing node and the
        footing on (the profile comes through ``self.footing``), the confident ground ahead of
        the front legs (``ground/profile``) with them: the body pitches with a ramp or a step as
        its front legs come to it. 0 rad (gravity's level) with ``follow_slope`` 0."""
        c = self.cfg
        if c.follow_slope <= 0.0:
            return 0.0
        points = [(x, z) for x, _y, z in levelled([feet[i].tolist() for i in support], attitude)]
        p = self.footing.profile if self.footing is not None else None
        if p is not None and c.slope_ahead > 0.0:
            for heights, confidence in ((p.left, p.left_confidence), (p.right, p.right_confidence)):
                # the profile's ground is a radius below a foot's centre standing on it
                points += [(x, z + R.FOOT_RADIUS) for x, z, k in zip(p.x, heights, confidence, strict=True)
                           if k >= c.sensed_confidence and x <= c.slope_ahead]
        xs = [x for x, _ in points]
        spread = max(xs) - min(xs) if xs else 0.0
        if spread >= c.slope_base:  # feet far enough apart fore and aft for a slope
            _mx, _mz, rising = fit_line(xs, [z for _, z in points])  # m of height per m ahead
            # rising ahead: nose up, a negative pitch; the legs level up to ``level_reach`` by
            # themselves, the body pitches by what is beyond it
            slope = -math.atan(rising)
            goal = math.copysign(max(0.0, abs(slope) - c.level_reach), slope) * c.follow_slope
            goal = max(-c.max_slope, min(c.max_slope, goal))
            self.slope += (goal - self.slope) * min(1.0, self.dt / c.slope_tau)
        return self.slope

    def _level_error(self, feet: np.ndarray, attitude: tuple[float, float], pitch_goal: float = 0.0) -> np.ndarray:
        """Per leg, how far (lift units) its foot stands below where a body level across, and
        pitched by ``pitch_goal`` (rad, + nose down) along, would have it: pitch nose-down
        beyond the goal lowers the front feet relative to the body, roll left-up the right feet.
        + shortens the leg (its side comes down)."""
        roll, pitch = attitude
        x, y = feet[:, 0], feet[:, 1]
        # a level body has every foot at the same world height: the body frame's tilt makes a
        # foot at (x, y) stand x·sin(pitch) lower and y·sin(roll) higher than level
        return (y * math.sin(roll) - x * math.sin(pitch - pitch_goal)) / LIFT_M

    def _load_error(self, contacts: m.FootContacts, support: list[int], feet: np.ndarray,
                    attitude: tuple[float, float] | None) -> np.ndarray:
        """Per supporting leg, its sensed load against the share the support polygon gives it
        (``stability.static_shares``: the feet beside a gap carry more), outside a dead band, in
        units of an even share: + it bears too much (shorten it), - too little (extend it, press
        it down). Measured against even shares instead, the legs beside a lost one were always
        "overloaded" and shortened, and the body leant into the gap: five legs drifted sideways."""
        c = self.cfg
        out = np.zeros(R.LEG_COUNT)
        force = contacts.force
        total = float(sum(force[i] for i in support))
        if total <= 0.0:
            return out
        cx, cy = centre_of_mass_xy(feet).tolist()
        # the balance is about the horizontal plane: the feet and the centre of mass turned level at once
        # (plain floats: six points, where numpy's per-call cost was most of the posture's tick)
        rows = feet.tolist()
        *level, com = levelled([rows[i] for i in support] + [[cx, cy, R.BASE_COM[2]]], attitude)
        shares = static_shares(level, com)
        n, band = len(support), c.load_band
        for i, share in zip(support, shares, strict=True):
            err = (force[i] / total - share) * n  # in units of an even share
            out[i] = math.copysign(max(abs(err) - band, 0.0), err) if err != 0.0 else 0.0
        return out

    def traces(self) -> dict[str, m.BehaviourTrace]:
        """The posture behaviours' traces, as published in every leg's behaviour message."""
        return {name: b.trace() for name, b in self.behaviours.items()}
