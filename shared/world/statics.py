"""Static stability as a leg senses it: how far inside the other standing feet is the body's
centre of mass?

The support polygon is the convex hull of the feet in stance, each from its leg's forward
kinematics in the body frame (the ``foot`` of its behaviour message); the centre of mass comes
from the robot's own model and the sensed legs. On six legs a tripod keeps it ~0.15 m inside; on
five the legs beside the gap leave it on the polygon's edge, and their swings are made faster
(``pattern_behaviours.CruseLegBehaviour.swing_pace``).
"""

from __future__ import annotations

import math

import numpy as np

from phasmid.shared.schema import messages as m
from phasmid.shared.world import robot as R

Point = tuple[float, float]


def convex_hull(points: list[Point]) -> list[Point]:
    """The hull's corners, counter-clockwise (Andrew's monotone chain); collinear points dropped."""
    pts = sorted(set(points))
    if len(pts) < 3:
        return pts

    def cross(o: Point, a: Point, b: Point) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[Point] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list[Point] = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return lower[:-1] + upper[:-1]


def support_margin(feet: list[Point], centre: Point = (0.0, 0.0)) -> float:
    """Signed distance (m) from ``centre`` to the edge of the feet's support polygon: > 0 inside.
    Fewer than three feet (no area) give -inf."""
    hull = convex_hull(feet)
    if len(hull) < 3:
        return -math.inf
    margin = math.inf
    for (x0, y0), (x1, y1) in zip(hull, hull[1:] + hull[:1], strict=True):
        length = math.hypot(x1 - x0, y1 - y0)
        # counter-clockwise hull: the inside is to the left of each edge
        left = ((x1 - x0) * (centre[1] - y0) - (y1 - y0) * (centre[0] - x0)) / length
        margin = min(margin, left)
    return margin


def standing_feet(states: dict[int, m.LegBehaviour | None], without: set[int]) -> list[Point]:
    """The feet of the legs in stance, but ``without``, body frame. Contact is not asked for:
    the bumpers of lightly loaded stance feet flicker (half the ticks of a five-legged walk had
    fewer than three stance feet in contact), and the check is about where the feet stand."""
    return [(b.foot[0], b.foot[1]) for j, b in states.items()
            if j not in without and b is not None and not b.disabled and b.phase == "stance"]


def centre_of_mass(states: dict[int, m.LegBehaviour | None]) -> Point:
    """The robot's centre of mass in the body frame (x, y), from its own model: the base and head
    where the model has them, each leg's mass half-way between its mount and its sensed foot
    (the links spread evenly along it). A held-up leg moves it: the lifted middle leg's 4 kg put
    it ~2 cm towards the gap, onto the wrong side of the diagonal that carries the body."""
    feet = {j: (b.foot[0], b.foot[1]) for j, b in states.items() if b is not None}
    return centre_of_mass_of(feet)


_LEG_MASS = R.JOINTS_PER_LEG * R.LEG_LINK_MASS
_MOUNTS = np.array([[leg.mount[0], leg.mount[1]] for leg in R.LEGS])
# the base's and the head's moments (kg·m, x and y) and every leg's mount half, which do not move
_FIXED_MOMENT = (R.BASE_MASS * np.array(R.BASE_COM[:2]) + (R.HEAD_PAN_MASS + R.HEAD_TILT_MASS)
                 * np.array(R.HEAD_PAN_ORIGIN[:2]) + _LEG_MASS / 2.0 * _MOUNTS.sum(axis=0))


def centre_of_mass_of(feet: dict[int, Point]) -> Point:
    """``centre_of_mass`` from the feet themselves (body frame x, y; a leg not given counts at its
    mount)."""
    xy = _MOUNTS.copy()
    for j, f in feet.items():
        xy[j] = f
    x, y = centre_of_mass_xy(xy)
    return float(x), float(y)


def centre_of_mass_xy(feet: np.ndarray) -> np.ndarray:
    """The centre of mass (x, y) in the body frame from every leg's foot (6 x 2 or more columns,
    leg-major): each leg's mass half-way between its mount and its foot."""
    return (_FIXED_MOMENT + _LEG_MASS / 2.0 * feet[:, :2].sum(axis=0)) / R.total_mass()


def static_shares(feet: list[Point] | np.ndarray, centre: Point | np.ndarray) -> list[float]:
    """Each standing foot's share of the weight (summing to 1) when the feet carry the body at
    rest with the centre of mass over ``centre``: the forces balance the weight and its moments
    about both horizontal axes, and of the many distributions that do (four feet and more), the
    most even one (least squares). A foot the balance would have pull is given none, and the rest
    are scaled to carry it all. Beside a lost leg the feet next to the gap carry more than the
    others: that is their share, not an overload."""
    pts = [(float(p[0]), float(p[1])) for p in feet]
    n = len(pts)
    if n == 0:
        return []
    if n < 3:
        return [1.0 / n] * n
    # plain floats: six feet at most, and numpy's per-call cost was most of the posture's tick
    sx = sum(x for x, _ in pts)
    sy = sum(y for _, y in pts)
    sxx = sum(x * x for x, _ in pts)
    sxy = sum(x * y for x, y in pts)
    syy = sum(y * y for _, y in pts)
    # the Gram matrix A Aᵀ of A = [1; x; y] and its cofactors (symmetric)
    c00, c01, c02 = sxx * syy - sxy * sxy, sxy * sy - sx * syy, sx * sxy - sxx * sy
    det = n * c00 + sx * c01 + sy * c02
    if abs(det) < 1e-9:  # the feet on one line: no moment about it can be balanced
        return [1.0 / n] * n
    c11, c12, c22 = n * syy - sy * sy, sx * sy - n * sxy, n * sxx - sx * sx
    cx, cy = float(centre[0]), float(centre[1])
    # the least-norm forces meeting the three balances: f = Aᵀ (A Aᵀ)⁻¹ b, b = (1, cx, cy)
    l0 = (c00 + c01 * cx + c02 * cy) / det
    l1 = (c01 + c11 * cx + c12 * cy) / det
    l2 = (c02 + c12 * cx + c22 * cy) / det
    f = [max(0.0, l0 + l1 * x + l2 * y) for x, y in pts]
    total = sum(f)
    return [v / total for v in f] if total > 0.0 else [1.0 / n] * n


# m the body's centre of mass must stand inside the standing feet of the legs kept: a few cm, so
# that a stance with the lost legs' gap is stable at rest (the gait then lifts one leg at a time)
STABLE_MARGIN = 0.03


def standing_margin_without(lost: set[int] | frozenset[int]) -> float:
    """How far (m) the body's centre of mass stands inside the support polygon of the standing
    pose's feet, all legs but ``lost`` down (> 0: statically stable at rest)."""
    feet = R.feet_in_body_frame([list(R.STANDING_POSE)] * R.LEG_COUNT)
    kept = [(float(feet[i, 0]), float(feet[i, 1])) for i in range(R.LEG_COUNT) if i not in lost]
    return support_margin(kept, (R.BASE_COM[0], R.BASE_COM[1]))
