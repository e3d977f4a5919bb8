"""The metrics' descriptions for the report: every metric the evaluation computes is listed with
a group and a unit, and a run's report shows only the ones that apply to it."""

from __future__ import annotations

from phasmid.evaluation.metric_catalogue import GROUPS, describe, grouped


def test_every_metric_of_a_forward_walk_and_a_braitenberg_run_is_described():
    names = ["duration", "distance", "duty_factor_3", "phase_spread_5", "tripod_sync_windows", "roll_abs_max",
             "circle_radius", "zigzag_amplitude", "obstacle_cleared", "target_surface_distance_min",
             "distractor_surface_distance_start", "first_red_at", "real_time_factor"]
    for name in names:
        found = describe(name)
        assert found is not None, name
        assert found[0].group in GROUPS
    info, fill = describe("duty_factor_3")
    assert info.meaning.format(**fill) == "share of the time leg 3 was in stance"


def test_a_forward_report_leaves_out_turning_obstacle_and_target_metrics():
    metrics = {"distance": 2.4, "circle_radius": 42.6, "zigzag_amplitude": 0.0, "obstacle_cleared": 0.0,
               "target_surface_distance_min": 3.0, "roll_abs_max": 0.7, "something_new": 1}
    groups = grouped(metrics, "forward", [{"metric": "distance"}])
    shown = {row[0] for rows in groups.values() for row in rows}
    assert shown == {"distance", "roll_abs_max", "something_new"}
    assert list(groups) == ["progress", "stability", "run"]  # in report order
    assert groups["progress"][0][2] == "m"


def test_a_criterion_on_a_family_brings_its_metrics_in():
    groups = grouped({"circle_radius": 2.8, "turns": 1.1}, "my-walk", [{"metric": "circle_radius"}])
    assert {row[0] for row in groups["turning"]} == {"circle_radius", "turns"}
    assert grouped({"zigzag_period": 4.0}, "zigzag", []) != {}
