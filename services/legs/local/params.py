"""The legs-local node's parameters, its posture behaviours: ``[posture]`` in a run's configuration."""

from __future__ import annotations

from typing import Annotated

from msgspec import Meta, Struct, field

from phasmid.shared.model.attitude import AttitudeFilterParams
from phasmid.shared.settings.config import NonNegFloat, PositiveFloat


class PostureParams(Struct, kw_only=True, forbid_unknown_fields=True):
    """The posture behaviours: body height, levelling and load (services/legs/local/body_posture.py,
    docs/behaviours.md). Corrections are in lift units (0.12 m at the foot)."""

    enabled: bool = True
    activity_tau: PositiveFloat = 0.05  # s: the behaviours wake when walking starts, a few ticks
    # s: the body height's integrator; half a step, so a step up or down is taken up within it
    height_tau: PositiveFloat = 0.5
    height_tolerance: PositiveFloat = 0.03  # m of height error the reflection rates as 1 (far from the goal)
    # s: the levelling's integrator. Slower than the body's sway in a step (~1°, 0.9 s cycle) by
    # half, so it follows the ground's slope and not each step
    level_tau: PositiveFloat = 0.4
    level_tolerance: PositiveFloat = 0.1  # rad of tilt (6°) the reflection rates as 1
    # of the ground's slope along the body the levelling pitches the body by (0: level to
    # gravity, 1: parallel to the ground under its feet). On a 15° ramp a level body needs its
    # front and hind legs 24 cm apart in length, beyond their range (±9.6 cm): they saturated
    # and the body tipped (ramp, Cruse, seed 21: 16.8° roll)
    follow_slope: Annotated[float, Meta(ge=0, le=1)] = 1.0
    # rad (5.7°) of slope the legs level by themselves, the body pitching only by the slope beyond:
    # half their range (±4.8 cm) over the 0.89 m between front and hind feet, the rest kept for
    # stepping; stairs (9.5° mean) and boxes keep the body nearly level, as their criteria ask
    level_reach: Annotated[float, Meta(ge=0, le=0.5)] = 0.1
    slope_tau: PositiveFloat = 0.5  # s: the slope followed is smoothed over about a step
    slope_base: PositiveFloat = 0.4  # m fore and aft the points must span for a slope (front to hind feet: 0.9)
    slope_ahead: NonNegFloat = 0.75  # m: the sensed ground ahead up to here joins the slope (0: the feet's alone)
    max_slope: Annotated[float, Meta(ge=0, le=0.6)] = 0.35  # rad (20°): the most the body pitches to follow
    lever: PositiveFloat = 0.45  # m: the feet's typical distance from the body's centre (rates the tilt)
    # lift units per s per unit of load error. 0: the load behaviour rates the load (its reflection,
    # recorded) but corrects nothing, because its corrections pushed five legs sideways: forward,
    # Cruse, seed 0, leg 5 lost: lateral drift 35 % at 0.3, 19 % at 0.05, 3 % at 0 (leg 3: 21 %, 19 %,
    # 12 %); stairs, step down and the 12 cm box passed at 0.3.
    load_rate: NonNegFloat = 0.0
    load_band: Annotated[float, Meta(ge=0, le=1)] = 0.5  # a foot within ±50 % of its share of the weight is fine
    # s a foot may be without ground contact, in stance or in the search before it (a missed step),
    # before it counts as standing in the air: for the Cruse lift-off's support check
    # (``patterns.cruse_support_needs_ground``) and the reach below. On flat ground a stance
    # foot's contact flickers for 1-5 ticks, a few times up to 0.2 s (the stiff servo): the wait
    # passes over most of it.
    ground_after: NonNegFloat = 0.1
    # lift units per s a leg whose stance foot stands in the air reaches down (the levelling not
    # shortening it meanwhile), given back over ``ground_release`` once the foot is down. 0 (off):
    # at 1.0 the 14 cm box passed on all of seeds 0-5 (5 without), but the 12 cm box stopped the
    # CPG on seeds 1 and 2, and five legs drifted sideways (11-16 % with a middle leg lost, 2-11 %
    # without): the lightly loaded feet beside the gap were extended, as the load's corrections did.
    ground_rate: NonNegFloat = 0.0
    ground_release: PositiveFloat = 1.0  # s: a foot back on the ground gives its reach back (time constant)
    load_tolerance: PositiveFloat = 1.0  # load error the reflection rates as 1
    # lift units the body rises on its supporting legs while a swing's elevator reflex is on
    # (scaled by its growing extra lift): the hip, and with it the foot, comes higher over what it hit
    rise: Annotated[float, Meta(ge=0, le=1)] = 0.5
    # lift units of a swing's search that its leg does not keep at the hand-over: the body height
    # takes up a touch-down this little lower (the decoding noise and the body's sway in a step)
    handover_band: Annotated[float, Meta(ge=0, le=0.8)] = 0.0
    # Where a leg would extend beyond ``max_extend``, every leg shortens by the excess (the body
    # lower, its attitude kept) instead of the leg being clipped alone. Off: it helped Cruse on
    # the 12 cm box and cost the CPG pitch there (tuned on seeds 0-3; docs/decisions.md).
    level_first: bool = False
    # Rule 4, as this body allows (services/legs/local/footing.py): a swing lands at the height a
    # leg in front of it found where it comes down (leg odometry and the touch-downs seen). On: the
    # 14 cm and 12 cm boxes and `make terrain` pass more often with it (tuned on seeds 0-11;
    # docs/decisions.md has the counts).
    footing: bool = True
    # of 1: a bin of the sensed ground profile counts for a front leg's landing from this
    # confidence on (ground/profile; below it, or at an edge, the reflexes climb)
    sensed_confidence: Annotated[float, Meta(ge=0, le=1)] = 0.6
    footing_window: PositiveFloat = 0.06  # m: a remembered touch-down counts this near a swing's landing (~half a step)
    # m: a smaller step is the odometry's and the ground's noise (the height odometry drifts up to
    # 1 cm per step on flat ground, the CPG at speed 1)
    footing_band: NonNegFloat = 0.03
    footing_ramp: Annotated[float, Meta(gt=0, le=1)] = 0.5  # of u: the swing takes its anticipation on over its first half
    # lift units a swing may anticipate up or down: the motor network's lift range (0.144 m)
    footing_max: Annotated[float, Meta(ge=0, le=1.2)] = 1.2
    max_extend: Annotated[float, Meta(ge=0, le=1)] = 0.8  # lift units a leg may extend (0.096 m)
    max_shorten: Annotated[float, Meta(ge=0, le=1)] = 0.8  # ...and shorten
    # roll and pitch from the IMU's gyro and accelerometer (shared/model/attitude.py), for the
    # levelling, the load's balance and the footing's odometry
    attitude: AttitudeFilterParams = field(default_factory=AttitudeFilterParams)
