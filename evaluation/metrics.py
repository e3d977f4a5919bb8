"""Metrics of a run, computed from its recording (docs/experiments.md): distance, speed, heading, curvature,
zig-zag, obstacle, gait (duty factor, step frequency, inter-leg phases, tripod synchrony) and
body attitude. ``phasmid run`` and ``phasmid eval`` both call ``compute``, so they agree.

Everything is read from the recording in one pass: sim/pose, sim/contacts, legs/<i>/behaviour,
sim/world, patterns/state, braitenberg/neurons; other topics are skipped undecoded.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Any

import msgspec
import numpy as np

from phasmid.shared.schema.messages import WorldObject
from phasmid.shared.settings.config import AntennaConfig
from phasmid.shared.world import robot as R
from phasmid.shared.world.world import ground_height, standing_feet

from .columns import Columns
from .reader import Recording

SETTLE = 1.0  # s at the start excluded from attitude and height statistics (the robot settles)
SYNC_WINDOW = 10.0  # s per tripod-synchrony window
# s averaged at the start (after SETTLE) and at the end of a run for its height and final place:
# about one step cycle (0.9 s), so a step's bob averages out
FINAL_WINDOW = 1.0
PROFILE_EVERY = 5  # ground/profile messages kept: every 5th (20 Hz), plenty to compare with the ground
ANTENNA_SIDE = AntennaConfig().side  # m: where the profile's bins lie to each side (the shipped antennae's)
PROFILE_CONFIDENT = 0.6  # a profile bin counts as sensed from this confidence (the front legs' own bound)
FRONT_LEGS, HIND_LEGS = (0, 1), (4, 5)  # R.LEG_NAMES: front left, front right, middle ..., hind left, hind right


def quat_rpy(x: float, y: float, z: float, w: float) -> tuple[float, float, float]:
    """Roll, pitch, yaw (rad) of a quaternion."""
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


@dataclass
class Series:
    """What the metrics need, as arrays."""

    t: np.ndarray
    xyz: np.ndarray
    rpy: np.ndarray  # yaw unwrapped
    body_contact: np.ndarray
    touching: list[list[str]]
    phase_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    swing: np.ndarray = field(default_factory=lambda: np.zeros((0, 6), dtype=bool))  # True = swing
    walking: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    objects: list[dict[str, Any]] = field(default_factory=list)
    pattern_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    pattern: list[str] = field(default_factory=list)
    first_red: float | None = None  # braitenberg: when red first came into view
    disabled: list[int] = field(default_factory=list)  # legs held up out of the gait
    # ground/profile, every PROFILE_EVERY-th message: ticks, the bins ahead, heights and
    # confidences as (n, 2 sides, bins), left first
    profile_tick: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    profile_x: np.ndarray = field(default_factory=lambda: np.zeros(0))
    profile_z: np.ndarray = field(default_factory=lambda: np.zeros((0, 2, 0)))
    profile_confidence: np.ndarray = field(default_factory=lambda: np.zeros((0, 2, 0)))
    ticks: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))  # the pose's ticks


class SeriesBuilder:
    """Collects a ``Series`` during one ``Recording.scan``."""

    def __init__(self) -> None:
        self.pose = Columns(8)  # tick, stamp, x, y, z, roll, pitch, yaw
        self.body = Columns(2)  # tick, body contact
        self.touching: dict[int, list[str]] = {}  # only the ticks with a non-foot contact
        self.phases = [Columns(5) for _ in range(R.LEG_COUNT)]  # tick, stamp, swing, walking, disabled
        self.objects: list[dict[str, Any]] = []
        self.pattern_t: list[float] = []
        self.pattern: list[str] = []
        self.first_red: float | None = None
        self.profiles: list[Any] = []
        self.profiles_seen = 0

    def registrations(self) -> list[tuple[str, Any, bool]]:
        return [("sim/pose", self._pose, False), ("sim/contacts", self._contacts, False),
                ("legs/*/behaviour", self._behaviour, False), ("sim/world", self._world, False),
                ("patterns/state", self._pattern, False), ("braitenberg/neurons", self._red, False),
                ("ground/profile", self._profile, False)]

    def _profile(self, _s: str, msg: Any, _r: Any) -> None:
        self.profiles_seen += 1
        if (self.profiles_seen - 1) % PROFILE_EVERY == 0:
            self.profiles.append(msg)

    def _pose(self, _s: str, msg: Any, _r: Any) -> None:
        p, q = msg.pose.position, msg.pose.orientation
        self.pose.add(msg.tick, msg.stamp, p.x, p.y, p.z, *quat_rpy(q.x, q.y, q.z, q.w))

    def _contacts(self, _s: str, msg: Any, _r: Any) -> None:
        self.body.add(msg.tick, msg.body_contact)
        if msg.touching:
            self.touching[msg.tick] = msg.touching

    def _behaviour(self, _s: str, msg: Any, _r: Any) -> None:
        self.phases[msg.leg].add(msg.tick, msg.stamp, msg.phase == "swing", msg.walking, msg.disabled)

    def _world(self, _s: str, msg: Any, _r: Any) -> None:
        self.objects = [{"name": o.name, "shape": o.shape, "size": list(o.size), "position": list(o.position),
                         "yaw": o.yaw, "roll": o.roll, "pitch": o.pitch, "color": list(o.color)} for o in msg.objects]

    def _pattern(self, _s: str, msg: Any, _r: Any) -> None:
        if not self.pattern or self.pattern[-1] != (msg.active or "none"):  # the changes are enough
            self.pattern_t.append(msg.stamp)
            self.pattern.append(msg.active or "none")

    def _red(self, _s: str, msg: Any, _r: Any) -> None:
        if self.first_red is None and msg.red_left + msg.red_right > 0.0:
            self.first_red = msg.stamp

    def build(self) -> Series:
        a = self.pose.numpy()
        a = a[np.argsort(a[:, 0], kind="stable")]
        rpy = a[:, 5:8].copy()
        if len(rpy):
            rpy[:, 2] = np.unwrap(rpy[:, 2])
        ticks = a[:, 0].astype(np.int64)
        b = self.body.numpy()
        body_by_tick = dict(zip(b[:, 0].astype(np.int64).tolist(), b[:, 1].astype(bool).tolist(), strict=True))
        body = np.array([body_by_tick.get(k, False) for k in ticks.tolist()], dtype=bool)
        touching = [self.touching.get(k, []) for k in ticks.tolist()]
        s = Series(a[:, 1], a[:, 2:5], rpy, body, touching, objects=self.objects, pattern_t=np.array(self.pattern_t),
                   pattern=self.pattern, first_red=self.first_red, ticks=ticks)
        ps = [p for p in self.profiles if len(p.x) == len(self.profiles[0].x)] if self.profiles else []
        if ps:
            s.profile_tick = np.array([p.tick for p in ps], dtype=np.int64)
            s.profile_x = np.array(ps[0].x)
            s.profile_z = np.array([[p.left, p.right] for p in ps])
            s.profile_confidence = np.array([[p.left_confidence, p.right_confidence] for p in ps])
        legs = [c.numpy() for c in self.phases]
        if all(len(x) for x in legs):
            common = legs[0][:, 0]
            for x in legs[1:]:
                common = np.intersect1d(common, x[:, 0])
            rows = []
            for x in legs:
                x = x[np.unique(x[:, 0], return_index=True)[1]]
                rows.append(x[np.searchsorted(x[:, 0], common)])
            s.phase_t = rows[0][:, 1]
            s.swing = np.stack([r[:, 2] > 0.5 for r in rows], axis=1)
            s.walking = np.any(np.stack([r[:, 3] > 0.5 for r in rows], axis=1), axis=1)
            s.disabled = [i for i, r in enumerate(rows) if (r[:, 4] > 0.5).any()]
        return s


def load_series(rec: Recording) -> Series:
    """Pose, contacts, phases, world and pattern timeline from a recording (one pass)."""
    b = SeriesBuilder()
    rec.scan(b.registrations())
    return b.build()


# --- metric families ---------------------------------------------------------------------------


def locomotion(s: Series) -> dict[str, float]:
    """Distance, speed, lateral drift, heading change, attitude and height."""
    if len(s.t) < 2:
        return {}
    p0, p1 = s.xyz[0, :2], s.xyz[-1, :2]
    yaw0 = s.rpy[0, 2]
    ahead = np.array([math.cos(yaw0), math.sin(yaw0)])
    left = np.array([-ahead[1], ahead[0]])
    d = p1 - p0
    along, lateral = float(d @ ahead), float(d @ left)
    steps = np.linalg.norm(np.diff(s.xyz[:, :2], axis=0), axis=1)
    duration = float(s.t[-1] - s.t[0])
    last20 = s.t >= s.t[-1] - 20.0
    i20 = int(np.argmax(last20))
    span20 = float(s.t[-1] - s.t[i20])
    settled = s.t >= s.t[0] + SETTLE
    rp = np.degrees(s.rpy[settled, :2]) if settled.any() else np.zeros((1, 2))
    z = s.xyz[settled, 2] if settled.any() else s.xyz[:, 2]
    out = {
        "duration": duration,
        "distance": float(np.linalg.norm(d)),
        "distance_along": along,
        "lateral": lateral,
        "lateral_ratio": abs(lateral) / max(abs(along), 1e-9),
        "path_length": float(steps.sum()),
        "mean_speed": float(np.linalg.norm(d) / max(duration, 1e-9)),
        "speed_last20": float((s.xyz[-1, :2] - s.xyz[i20, :2]) @ ahead / max(span20, 1e-9)),
        "heading_change": float(math.degrees(s.rpy[-1, 2] - yaw0)),
        "roll_abs_max": float(np.abs(rp[:, 0]).max()),
        "pitch_abs_max": float(np.abs(rp[:, 1]).max()),
        "roll_mean": float(rp[:, 0].mean()),
        "pitch_mean": float(rp[:, 1].mean()),
        "height_mean": float(z.mean()),
        "height_dev_max": float(np.abs(z - R.standing_height()).max()),
        "body_contact_ticks": float(s.body_contact.sum()),
    }
    out["mean_speed_body_lengths"] = out["mean_speed"] / R.BODY_BOX_SIZE[0]
    return out


def circle(s: Series) -> dict[str, float]:
    """Fitted circle (least squares, Kasa) of the walked path: radius, its stability, turns."""
    walking = s.t >= s.t[0] + 2.0
    xy = s.xyz[walking, :2]
    if len(xy) < 20:
        return {}
    A = np.c_[2 * xy, np.ones(len(xy))]
    b = (xy ** 2).sum(axis=1)
    cx, cy, c = np.linalg.lstsq(A, b, rcond=None)[0]
    radius = math.sqrt(max(c + cx * cx + cy * cy, 0.0))
    r_i = np.linalg.norm(xy - [cx, cy], axis=1)
    # radius stability: per quarter of the path, the mean distance to the centre
    quarters = [q.mean() for q in np.array_split(r_i, 4)]
    return {
        "circle_radius": radius,
        "circle_radius_spread": float((max(quarters) - min(quarters)) / max(radius, 1e-9)),
        "circle_fit_rms": float(np.sqrt(((r_i - radius) ** 2).mean())),
        "turns": float(abs(s.rpy[-1, 2] - s.rpy[0, 2]) / (2 * math.pi)),
    }


def zigzag(s: Series, min_swing_deg: float = 20.0) -> dict[str, float]:
    """Heading reversals: turning points of the heading confirmed by a swing of at least
    ``min_swing_deg`` back (hysteresis), with the mean amplitude and period between them."""
    yaw = np.degrees(s.rpy[:, 2])
    extremes: list[tuple[float, float]] = []
    mode = ""  # "up": heading rising towards a maximum, "down": falling towards a minimum
    hi = lo = (float(s.t[0]), float(yaw[0])) if len(yaw) else (0.0, 0.0)
    for t, y in zip(s.t.tolist(), yaw.tolist(), strict=True):
        if mode != "down" and y > hi[1]:
            hi = (t, y)
        if mode != "up" and y < lo[1]:
            lo = (t, y)
        if mode != "down" and hi[1] - y >= min_swing_deg:
            extremes.append(hi)
            mode, lo = "down", (t, y)
        elif mode != "up" and y - lo[1] >= min_swing_deg:
            extremes.append(lo)
            mode, hi = "up", (t, y)
    pairs = list(itertools.pairwise(extremes))
    amps = [abs(b[1] - a[1]) for a, b in pairs]
    periods = [2 * (b[0] - a[0]) for a, b in pairs]
    return {
        "heading_reversals": float(len(extremes)),
        "zigzag_amplitude": float(np.mean(amps)) if amps else 0.0,
        "zigzag_period": float(np.mean(periods)) if periods else 0.0,
    }


def obstacle(s: Series) -> dict[str, float]:
    """The first box in the world: how far the whole body got beyond it, and contact with it."""
    boxes = [o for o in s.objects if o["shape"] == "box"]
    if not boxes or not len(s.t):
        return {}
    box = boxes[0]
    far_edge = box["position"][0] + box["size"][0] / 2
    rear = R.BODY_BOX_CENTRE[0] - R.BODY_BOX_SIZE[0] / 2  # rear of the body box in the base frame
    yaw = s.rpy[:, 2]
    rear_x = s.xyz[:, 0] + rear * np.cos(yaw)
    name = box["name"]
    body_hits = sum(1 for touch in s.touching if any(tt.endswith(":" + name) and tt.startswith("base:") for tt in touch))
    leg_hits = sum(1 for touch in s.touching if any(tt.endswith(":" + name) for tt in touch))
    return {
        "obstacle_height": float(box["size"][2]),
        "obstacle_far_edge": float(far_edge),
        "body_rear_beyond_obstacle": float(rear_x.max() - far_edge),
        "obstacle_cleared": float(rear_x.max() > far_edge),
        "obstacle_body_contact_ticks": float(body_hits),
        "obstacle_leg_contact_ticks": float(leg_hits),
    }


def world_objects(s: Series) -> list[WorldObject]:
    """The recorded world's objects as ``WorldObject``s (the geometry of shared/world/world.py)."""
    return [msgspec.convert(o, WorldObject) for o in s.objects]


def terrain(s: Series) -> dict[str, float]:
    """How the body came over the ground the world's objects make (ground truth, from the
    recorded world and pose): the height it gained, where it ended, and its attitude relative to
    the ground under its feet (docs/experiments.md, "terrain").

    The ground under the body is read at the feet of the standing pose, placed by the body's
    position and heading (not the feet's recorded positions: the stroke moves those), with
    ``ground_height`` (the highest object above a point, or 0). Its slope: the front feet's mean
    height against the hind feet's over their fore-aft distance (pitch), the left feet's against
    the right feet's over their distance across (roll); a body parallel to that line has a relative
    pitch (roll) of 0. On a 15 degree ramp the body's own pitch is ~15 degrees, its relative pitch ~0."""
    if len(s.t) < 2:
        return {}
    objects = world_objects(s)
    feet = standing_feet(s.xyz[:, :2], s.rpy[:, 2])  # (n, 6, 2)
    under = ground_height(objects, feet.reshape(-1, 2)).reshape(len(s.t), R.LEG_COUNT)
    local = np.array([R.foot_in_body_frame(leg, R.STANDING_POSE)[:2] for leg in R.LEGS])
    front, hind = list(FRONT_LEGS), list(HIND_LEGS)
    left, right = [leg.index for leg in R.LEGS if leg.is_left], [leg.index for leg in R.LEGS if not leg.is_left]
    fore_aft = local[front, 0].mean() - local[hind, 0].mean()
    side_to_side = local[left, 1].mean() - local[right, 1].mean()
    # rising ahead tips the nose up, a negative pitch (R = Rz Ry Rx); higher on the left, a positive roll
    ground_pitch = -np.arctan2(under[:, front].mean(axis=1) - under[:, hind].mean(axis=1), fore_aft)
    ground_roll = np.arctan2(under[:, left].mean(axis=1) - under[:, right].mean(axis=1), side_to_side)
    ground = under.mean(axis=1)
    settled = s.t >= s.t[0] + SETTLE
    if not settled.any():
        settled = np.ones(len(s.t), dtype=bool)
    first = settled & (s.t < s.t[settled][0] + FINAL_WINDOW)
    last = s.t >= s.t[-1] - FINAL_WINDOW
    rel_pitch = np.degrees(s.rpy[settled, 1] - ground_pitch[settled])
    rel_roll = np.degrees(s.rpy[settled, 0] - ground_roll[settled])
    above = s.xyz[:, 2] - ground
    rear = R.BODY_BOX_CENTRE[0] - R.BODY_BOX_SIZE[0] / 2  # rear of the body box in the base frame
    final_above = float(above[last].mean())
    yaw0 = s.rpy[0, 2]
    across = (s.xyz[:, :2] - s.xyz[0, :2]) @ np.array([-math.sin(yaw0), math.cos(yaw0)])
    return {
        "height_gain": float(s.xyz[last, 2].mean() - s.xyz[first, 2].mean()),
        "lateral_abs_max": float(np.abs(across).max()),
        "ground_height_max": float(ground[settled].max()),
        "ground_height_final": float(ground[last].mean()),
        "height_above_ground_final": final_above,
        "height_above_ground_dev_final": abs(final_above - R.standing_height()),
        "body_rear_x_final": float(s.xyz[-1, 0] + rear * math.cos(s.rpy[-1, 2])),
        "pitch_rel_ground_abs_max": float(np.abs(rel_pitch).max()),
        "roll_rel_ground_abs_max": float(np.abs(rel_roll).max()),
        "ground_pitch_abs_max": float(np.degrees(np.abs(ground_pitch[settled])).max()),
    }


def sensed_ground(s: Series, side_y: float = ANTENNA_SIDE) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The confident bins of the ground profile against the ground they lay over (ground truth:
    the recorded pose and world): world (x, y) of each (m, n x 2), its sensed height (m, n) and
    the true one (m, n). The profile is levelled and relative to the body's centre, so its
    height in the world is the body's height plus the bin's; ``side_y``: m to the side of each
    side's bins (the antennae's ``side``)."""
    empty = (np.zeros((0, 2)), np.zeros(0), np.zeros(0))
    if not len(s.profile_tick) or not len(s.ticks):
        return empty
    at = np.searchsorted(s.ticks, s.profile_tick)
    ok = (at < len(s.ticks)) & (s.ticks[np.minimum(at, len(s.ticks) - 1)] == s.profile_tick)
    at, conf, z = at[ok], s.profile_confidence[ok], s.profile_z[ok]
    xy, sensed = [], []
    for side, y in ((0, side_y), (1, -side_y)):
        for b, x in enumerate(s.profile_x):
            keep = conf[:, side, b] >= PROFILE_CONFIDENT
            yaw = s.rpy[at[keep], 2]
            base = s.xyz[at[keep]]
            xy.append(np.stack([base[:, 0] + x * np.cos(yaw) - y * np.sin(yaw),
                                base[:, 1] + x * np.sin(yaw) + y * np.cos(yaw)], axis=1))
            sensed.append(base[:, 2] + z[keep, side, b])
    points = np.concatenate(xy) if xy else empty[0]
    if not len(points):
        return empty
    return points, np.concatenate(sensed), ground_height(world_objects(s), points)


def ground_sensing(s: Series, side_y: float = ANTENNA_SIDE) -> dict[str, float]:
    """How well the sensed ground profile (ground/profile) matched the ground the robot met."""
    if not len(s.profile_tick):
        return {}
    _xy, sensed, true = sensed_ground(s, side_y)
    bins = s.profile_confidence.size
    out = {"ground_profile_confident_share": float((s.profile_confidence >= PROFILE_CONFIDENT).sum() / bins) if bins else 0.0}
    if len(sensed):
        err = np.abs(sensed - true)
        out.update(ground_profile_error_median=float(np.median(err)), ground_profile_error_p95=float(np.percentile(err, 95)),
                   ground_profile_steps_missed=float(np.mean(err > 0.05)))
    return out


def targets(s: Series) -> dict[str, float]:
    """Braitenberg: closest approach of the body's front to the target (and distractor) surface,
    when it got within 1 m, and how far the robot had turned before it first saw red."""
    from phasmid.shared.schema import messages as msgs
    from phasmid.shared.world.world import surface_distance

    out: dict[str, float] = {}
    if not len(s.t):
        return out
    fronts = [R.body_front(x, y, yaw) for (x, y, _), yaw in zip(s.xyz.tolist(), s.rpy[:, 2].tolist(), strict=True)]
    for role in ("target", "distractor"):
        obj = next((o for o in s.objects if o["name"] == role), None)
        if obj is None:
            continue
        wo = msgspec.convert(obj, msgs.WorldObject)
        d = np.array([surface_distance(fx, fy, wo) for fx, fy in fronts])
        out[f"{role}_surface_distance_min"] = float(d.min())
        out[f"{role}_surface_distance_start"] = float(d[0])
        if role == "target":
            within = np.flatnonzero(d <= 1.0)
            out["target_reached_at"] = float(s.t[within[0]]) if len(within) else -1.0
    first_red = s.first_red
    if first_red is not None:
        i = int(np.searchsorted(s.t, first_red))
        out["first_red_at"] = float(first_red)
        out["turned_before_red_deg"] = float(abs(math.degrees(s.rpy[min(i, len(s.t) - 1), 2] - s.rpy[0, 2])))
    return out


def gait(s: Series) -> dict[str, Any]:
    """Duty factor and step frequency per leg, phase of each leg relative to leg 0 (circular
    mean and spread), and the tripod-synchrony index per window.

    Tripod synchrony: with s_i = +1 in swing and -1 in stance, |s0 - s1 - s2 + s3 + s4 - s5| / 6
    is 1 when the two tripods move in perfect antiphase and drops towards 0.3 for legs that
    step independently; the index is its mean over a window of walking ticks."""
    if not len(s.phase_t) or not s.walking.any():
        return {}
    sw, t = s.swing[s.walking], s.phase_t[s.walking]
    out: dict[str, Any] = {}
    duration = float(t[-1] - t[0]) if len(t) > 1 else 0.0
    onsets: dict[int, np.ndarray] = {}
    for i in range(R.LEG_COUNT):
        on = np.flatnonzero(np.diff(sw[:, i].astype(int)) == 1) + 1
        onsets[i] = t[on]
        out[f"duty_factor_{i}"] = float(1.0 - sw[:, i].mean())
        out[f"step_frequency_{i}"] = float(len(on) / duration) if duration else 0.0
    ref = onsets[0]
    if len(ref) >= 3:
        period = float(np.median(np.diff(ref)))
        for i in range(1, R.LEG_COUNT):
            if not len(onsets[i]):
                continue
            phases = []
            for a, b in itertools.pairwise(ref):
                inside = onsets[i][(onsets[i] >= a) & (onsets[i] < b)]
                if len(inside):
                    phases.append((inside[0] - a) / (b - a))
            if phases:
                z = np.exp(2j * np.pi * np.array(phases))
                out[f"phase_{i}"] = float((np.angle(z.mean()) / (2 * np.pi)) % 1.0)
                out[f"phase_spread_{i}"] = float(1.0 - abs(z.mean()))  # 0 = perfectly stable
        out["cycle_period"] = period
    out.update(coordination(sw, t, s.disabled))
    signs = np.where(sw, 1.0, -1.0)
    index = np.abs(signs[:, 0] - signs[:, 1] - signs[:, 2] + signs[:, 3] + signs[:, 4] - signs[:, 5]) / 6.0
    windows = []
    start = t[0]
    while start < t[-1]:
        sel = (t >= start) & (t < start + SYNC_WINDOW)
        if sel.sum() > 10:
            windows.append(float(index[sel].mean()))
        start += SYNC_WINDOW
    out["tripod_sync"] = float(index.mean())
    out["tripod_sync_windows"] = windows
    out["tripod_sync_first"] = windows[0] if windows else 0.0
    out["tripod_sync_last"] = windows[-1] if windows else 0.0
    return out


TRIPODS = (R.TRIPOD_A, R.TRIPOD_B)
# The two mirror-image tetrapod gaits: three diagonal pairs that swing together, one after the other.
TETRAPODS = (((0, 3), (2, 5), (4, 1)), ((1, 2), (3, 4), (5, 0)))


def coordination_strength(sw: np.ndarray, t: np.ndarray, group: tuple[int, ...], exclusive: bool = False) -> float:
    """How well the legs of ``group`` swing together (after Wosnitza et al. 2013): over every
    stretch of time in which any of them swings, the time all of them swing at once, divided by
    the stretch's length. 1: they lift off and touch down together; 0: never in swing together.
    ``exclusive``: "together" also needs every other leg in stance (a tetrapod pair: otherwise a
    tripod, whose groups contain such pairs, would score as a tetrapod too)."""
    g = sw[:, list(group)]
    any_swing, all_swing = g.any(axis=1), g.all(axis=1)
    if exclusive:
        others = [i for i in range(sw.shape[1]) if i not in group]
        all_swing = all_swing & ~sw[:, others].any(axis=1)
    dt = np.diff(t, append=t[-1] + (t[-1] - t[-2] if len(t) > 1 else 0.0))
    union = float((dt * any_swing).sum())
    return float((dt * all_swing).sum()) / union if union > 0 else 0.0


def coordination(sw: np.ndarray, t: np.ndarray, disabled: list[int]) -> dict[str, float]:
    """Mean legs in stance, mean duty factor and the tripod and tetrapod coordination strengths
    of the walking ticks (legs held out of the gait count as not standing; groups with such a
    leg are left out)."""
    out = {"legs_in_stance_mean": float((~sw).sum(axis=1).mean())}
    walking_legs = [i for i in range(R.LEG_COUNT) if i not in disabled]
    out["duty_factor_mean"] = float(1.0 - sw[:, walking_legs].mean())
    tri = [coordination_strength(sw, t, g) for g in TRIPODS if not set(g) & set(disabled)]
    if tri:
        out["tripod_coordination"] = float(np.mean(tri))
    tetra = [np.mean([coordination_strength(sw[:, walking_legs], t, tuple(walking_legs.index(i) for i in pair), True)
                      for pair in gait if not set(pair) & set(disabled)]) for gait in TETRAPODS]
    out["tetrapod_coordination"] = float(max(tetra))
    return out


def compute(rec: Recording) -> dict[str, Any]:
    """Every metric this recording supports."""
    return compute_series(load_series(rec))


def compute_series(s: Series) -> dict[str, Any]:
    """Every metric a ``Series`` supports."""
    out: dict[str, Any] = {}
    out.update(locomotion(s))
    out.update(circle(s))
    out.update(zigzag(s))
    out.update(obstacle(s))
    out.update(terrain(s))
    out.update(gait(s))
    out.update(targets(s))
    out.update(ground_sensing(s))
    return out


def judge(metrics: dict[str, Any], criteria: dict[str, Any]) -> tuple[bool, list[dict[str, Any]]]:
    """Each criterion with the metric's value and whether it passed; all must pass."""
    rows = []
    for name, bound in criteria.items():
        value = metrics.get(name)
        ok = bound.check(value) if isinstance(value, int | float) else False
        rows.append({"metric": name, "value": value, "bound": bound.describe(), "pass": ok})
    return all(r["pass"] for r in rows), rows
