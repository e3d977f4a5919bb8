"""What each metric is, for people: its group, unit and one-line meaning, and which runs it
applies to (the report shows a run only its own; metrics.json keeps them all)."""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class MetricInfo:
    """One metric (or a family ``duty_factor_{i}``, ``{role}_surface_distance_min``) described."""

    pattern: str  # the name, with {i} for a leg number and {role} for target/distractor
    group: str  # a heading of the report's metrics
    unit: str
    meaning: str
    family: str = ""  # "" applies to every run; else only to runs of that kind (see applies)


GROUPS = ("progress", "gait and coordination", "stability", "turning", "obstacle", "terrain", "ground sensing", "target", "run")

CATALOGUE = (
    MetricInfo("duration", "progress", "s", "simulated time the run lasted"),
    MetricInfo("distance", "progress", "m", "straight-line distance from the start to the end"),
    MetricInfo("distance_along", "progress", "m", "distance along the start heading"),
    MetricInfo("lateral", "progress", "m", "sideways offset from the start heading at the end"),
    MetricInfo("lateral_ratio", "progress", "", "|lateral| / |distance_along|: how far off straight"),
    MetricInfo("path_length", "progress", "m", "length of the walked path"),
    MetricInfo("mean_speed", "progress", "m/s", "distance over duration"),
    MetricInfo("mean_speed_body_lengths", "progress", "body lengths/s", "mean speed in body lengths"),
    MetricInfo("speed_last20", "progress", "m/s", "speed over the last 20 % of the run"),
    MetricInfo("heading_change", "progress", "deg", "net change of heading, start to end"),
    MetricInfo("duty_factor_{i}", "gait and coordination", "", "share of the time leg {i} was in stance"),
    MetricInfo("step_frequency_{i}", "gait and coordination", "1/s", "steps of leg {i} per second"),
    MetricInfo("phase_{i}", "gait and coordination", "cycles", "mean lift-off phase of leg {i} relative to leg 0"),
    MetricInfo("phase_spread_{i}", "gait and coordination", "", "how unsteady that phase is (0: locked)"),
    MetricInfo("cycle_period", "gait and coordination", "s", "mean step cycle of leg 0"),
    MetricInfo("legs_in_stance_mean", "gait and coordination", "legs", "legs on the ground, on average"),
    MetricInfo("duty_factor_mean", "gait and coordination", "", "mean duty factor of the walking legs"),
    MetricInfo("tripod_coordination", "gait and coordination", "", "how well the tripods swing together (0 to 1)"),
    MetricInfo("tetrapod_coordination", "gait and coordination", "", "the same for the best tetrapod pairs"),
    MetricInfo("tripod_sync", "gait and coordination", "", "tripod synchrony over the whole walk (1: locked)"),
    MetricInfo("tripod_sync_windows", "gait and coordination", "", "tripod synchrony per window of the walk"),
    MetricInfo("tripod_sync_first", "gait and coordination", "", "tripod synchrony in the first window"),
    MetricInfo("tripod_sync_last", "gait and coordination", "", "tripod synchrony in the last window"),
    MetricInfo("roll_abs_max", "stability", "deg", "largest roll of the body"),
    MetricInfo("pitch_abs_max", "stability", "deg", "largest pitch of the body"),
    MetricInfo("roll_mean", "stability", "deg", "mean roll"),
    MetricInfo("pitch_mean", "stability", "deg", "mean pitch"),
    MetricInfo("height_mean", "stability", "m", "mean body height"),
    MetricInfo("height_dev_max", "stability", "m", "largest deviation of the body height from the standing height"),
    MetricInfo("body_contact_ticks", "stability", "ticks", "ticks the body box touched something"),
    MetricInfo("circle_radius", "turning", "m", "radius of the circle fitted to the path", "circle"),
    MetricInfo("circle_radius_spread", "turning", "", "how much that radius changes quarter by quarter", "circle"),
    MetricInfo("circle_fit_rms", "turning", "m", "how far the path lies from that circle", "circle"),
    MetricInfo("turns", "turning", "turns", "full turns of the heading", "circle"),
    MetricInfo("heading_reversals", "turning", "", "changes of turning direction", "zigzag"),
    MetricInfo("zigzag_amplitude", "turning", "deg", "mean heading swing of a zigzag", "zigzag"),
    MetricInfo("zigzag_period", "turning", "s", "mean time of a full zigzag (two turns)", "zigzag"),
    MetricInfo("obstacle_height", "obstacle", "m", "height of the first box", "obstacle"),
    MetricInfo("obstacle_far_edge", "obstacle", "m", "x of its far edge", "obstacle"),
    MetricInfo("body_rear_beyond_obstacle", "obstacle", "m", "how far the body's rear got past that edge", "obstacle"),
    MetricInfo("obstacle_cleared", "obstacle", "", "1 when the whole body got past it", "obstacle"),
    MetricInfo("obstacle_body_contact_ticks", "obstacle", "ticks", "ticks the body touched it", "obstacle"),
    MetricInfo("obstacle_leg_contact_ticks", "obstacle", "ticks", "ticks any link touched it", "obstacle"),
    MetricInfo("height_gain", "terrain", "m", "body height at the end over that at the start (last second, first settled second)",
               "terrain"),
    MetricInfo("lateral_abs_max", "terrain", "m", "largest sideways offset from the start heading's line during the run",
               "terrain"),
    MetricInfo("ground_height_max", "terrain", "m", "highest ground under the standing feet (their mean) during the run",
               "terrain"),
    MetricInfo("ground_height_final", "terrain", "m", "height of the ground under the standing feet at the end", "terrain"),
    MetricInfo("height_above_ground_final", "terrain", "m", "body height over that ground at the end", "terrain"),
    MetricInfo("height_above_ground_dev_final", "terrain", "m", "its deviation from the standing height", "terrain"),
    MetricInfo("body_rear_x_final", "terrain", "m", "world x of the body box's rear at the end", "terrain"),
    MetricInfo("pitch_rel_ground_abs_max", "terrain", "deg", "largest pitch relative to the ground's slope under the feet",
               "terrain"),
    MetricInfo("roll_rel_ground_abs_max", "terrain", "deg", "largest roll relative to the ground's tilt under the feet",
               "terrain"),
    MetricInfo("ground_pitch_abs_max", "terrain", "deg", "steepest slope of the ground under the feet", "terrain"),
    MetricInfo("ground_profile_confident_share", "ground sensing", "", "share of the profile's bins sensed with confidence "
               "(ground/profile)"),
    MetricInfo("ground_profile_error_median", "ground sensing", "m", "median error of the confident bins' heights "
               "against the ground they lay over"),
    MetricInfo("ground_profile_error_p95", "ground sensing", "m", "95th percentile of that error"),
    MetricInfo("ground_profile_steps_missed", "ground sensing", "", "share of confident bins more than 5 cm off the "
               "ground (a step seen where there was none, or missed)"),
    MetricInfo("{role}_surface_distance_min", "target", "m", "closest approach of the body's front to the {role}",
               "braitenberg"),
    MetricInfo("{role}_surface_distance_start", "target", "m", "that distance at the start", "braitenberg"),
    MetricInfo("target_reached_at", "target", "s", "when the front got within 1 m of the target (-1: never)", "braitenberg"),
    MetricInfo("first_red_at", "target", "s", "when the camera first saw red", "braitenberg"),
    MetricInfo("turned_before_red_deg", "target", "deg", "how far the robot had turned by then", "braitenberg"),
    MetricInfo("real_time_factor", "run", "×", "simulated time over wall time"),
)

_MATCHERS = [(re.compile("^" + re.escape(c.pattern).replace(r"\{i\}", r"(?P<i>\d+)")
                         .replace(r"\{role\}", r"(?P<role>[a-z]+)") + "$"), c) for c in CATALOGUE]


def describe(name: str) -> tuple[MetricInfo, dict[str, str]] | None:
    """The catalogue entry of a metric and the values of its placeholders (None: not listed)."""
    for rx, info in _MATCHERS:
        if found := rx.match(name):
            return info, found.groupdict()
    return None


def applies(info: MetricInfo, experiment: str, criteria: list[dict[str, Any]]) -> bool:
    """Whether a metric means something for this run: every run's, or one of its family where
    the experiment is of that kind (its name, or a criterion on that family)."""
    if not info.family:
        return True
    judged = {describe(c["metric"])[0].family for c in criteria if describe(c["metric"])}
    return info.family in judged or info.family in experiment


def grouped(metrics: dict[str, Any], experiment: str, criteria: list[dict[str, Any]]) -> dict[str, list[list[Any]]]:
    """The metrics that apply to the run, by group in report order: rows of name, value, unit,
    meaning (an unlisted metric goes under "run", with no unit)."""
    out: dict[str, list[list[Any]]] = {g: [] for g in GROUPS}
    for name, value in metrics.items():
        found = describe(name)
        if found is None:
            out["run"].append([name, value, "", ""])
            continue
        info, fill = found
        if applies(info, experiment, criteria):
            out[info.group].append([name, value, info.unit, info.meaning.format(**fill)])
    return {g: rows for g, rows in out.items() if rows}
