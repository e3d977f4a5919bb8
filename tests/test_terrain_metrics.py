"""The terrain metrics: height gained, where the body ended, and its attitude relative to the
ground under its feet, from the recorded world and pose."""

from __future__ import annotations

import math

import msgspec
import numpy as np
import pytest

from phasmid.evaluation.metric_catalogue import describe, grouped
from phasmid.evaluation.metrics import Series, compute_series, terrain
from phasmid.shared.settings.experiment import load_experiment
from phasmid.shared.world import robot as R
from phasmid.shared.world.world import World, expand

SLOPE = math.radians(15)
N = 400  # 4 s at 10 ms


def _series(x: np.ndarray, z: np.ndarray, pitch: np.ndarray, objects: list, y: np.ndarray | None = None) -> Series:
    t = np.arange(len(x)) * 0.01
    xyz = np.c_[x, np.zeros(len(x)) if y is None else y, z]
    rpy = np.c_[np.zeros(len(x)), pitch, np.zeros(len(x))]
    dicts = [msgspec.to_builtins(o) for o in objects]
    return Series(t, xyz, rpy, np.zeros(len(x), dtype=bool), [[] for _ in x], objects=dicts)


def _experiment_world(name: str) -> list:
    exp = load_experiment(name)
    return expand(World(objects=exp.objects, stairs=exp.stairs, rough=exp.rough), 0).objects


def test_a_body_parallel_to_the_ramp_has_no_pitch_relative_to_the_ground():
    objects = _experiment_world("ramp")
    x = np.full(N, 1.5)  # the base in the middle of the up slope, all feet on it
    ground = (1.5 - 1.0) * math.tan(SLOPE)
    s = _series(x, np.full(N, ground + R.standing_height()), np.full(N, -SLOPE), objects)
    out = terrain(s)
    assert out["pitch_rel_ground_abs_max"] == pytest.approx(0.0, abs=0.1)
    assert out["ground_pitch_abs_max"] == pytest.approx(15.0, abs=0.1)
    assert compute_series(s)["pitch_abs_max"] == pytest.approx(15.0, abs=0.01)  # its own pitch: the slope's
    tipped = terrain(_series(x, np.full(N, 0.5), np.full(N, -SLOPE + math.radians(6)), objects))
    assert tipped["pitch_rel_ground_abs_max"] == pytest.approx(6.0, abs=0.1)


def test_on_flat_ground_the_relative_pitch_is_the_pitch():
    out = terrain(_series(np.linspace(0, 1, N), np.full(N, 0.42), np.full(N, math.radians(4)), []))
    assert out["pitch_rel_ground_abs_max"] == pytest.approx(4.0)
    assert out["ground_height_final"] == 0.0 and out["height_gain"] == pytest.approx(0.0)


def test_a_climb_onto_the_landing_gains_its_height_and_ends_with_the_rear_beyond_the_last_rise():
    objects = _experiment_world("stairs")
    x = np.r_[np.linspace(0.0, 2.25, N), np.full(N // 2, 2.25)]  # walks up, then stands 2 s (the stop)
    ground_at_end = 0.15
    z = np.where(x < 1.0, 0.0, np.minimum(0.15, (x - 1.0) / 0.6 * 0.15)) + R.standing_height()
    out = terrain(_series(x, z, np.zeros(len(x)), objects))
    assert out["height_gain"] == pytest.approx(0.15, abs=0.01)
    assert out["ground_height_final"] == pytest.approx(ground_at_end)
    assert out["height_above_ground_dev_final"] == pytest.approx(0.0, abs=1e-6)
    rear = R.BODY_BOX_CENTRE[0] - R.BODY_BOX_SIZE[0] / 2
    assert out["body_rear_x_final"] == pytest.approx(2.25 + rear)
    assert out["body_rear_x_final"] >= load_experiment("stairs").criteria["body_rear_x_final"].min


def test_a_body_sitting_on_the_platform_edge_is_not_down():
    objects = _experiment_world("step_down")
    x = np.full(N, 0.8)  # hind feet still on the platform (x < 0.6), front feet below
    out = terrain(_series(x, np.full(N, 0.45), np.zeros(N), objects))
    assert 0.0 < out["ground_height_final"] < 0.08
    assert out["height_above_ground_dev_final"] > 0.0


def test_a_walk_round_the_side_of_the_ramp_never_has_its_feet_on_the_top():
    objects = _experiment_world("ramp")
    x = np.linspace(0.0, 4.9, N)
    over = terrain(_series(x, np.full(N, 0.5), np.zeros(N), objects))
    aside = np.maximum(-3.0 * x, -1.5)  # 1.5 m to the right before the ramp's foot (x 1.0), then along it
    beside = terrain(_series(x, np.full(N, 0.42), np.zeros(N), objects, y=aside))
    assert over["ground_height_max"] == pytest.approx(0.268, abs=1e-3) and over["lateral_abs_max"] == 0.0
    assert beside["ground_height_max"] == 0.0 and beside["lateral_abs_max"] == pytest.approx(1.5)
    assert beside["body_rear_x_final"] >= load_experiment("ramp").criteria["body_rear_x_final"].min  # that alone passes


def test_the_terrain_metrics_are_catalogued_and_shown_for_runs_judged_on_them():
    names = ["height_gain", "lateral_abs_max", "ground_height_max", "ground_height_final", "height_above_ground_final",
             "height_above_ground_dev_final",
             "body_rear_x_final", "pitch_rel_ground_abs_max", "roll_rel_ground_abs_max", "ground_pitch_abs_max"]
    for name in names:
        found = describe(name)
        assert found is not None and found[0].group == "terrain", name
    metrics = {"distance": 2.0, "height_gain": 0.15, "pitch_rel_ground_abs_max": 3.0}
    assert "terrain" not in grouped(metrics, "forward", [])
    assert {row[0] for row in grouped(metrics, "stairs", [{"metric": "height_gain"}])["terrain"]} == {
        "height_gain", "pitch_rel_ground_abs_max"}
