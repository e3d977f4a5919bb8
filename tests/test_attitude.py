"""Roll and pitch from the IMU's gyro and accelerometer (shared/model/attitude.py): a tilted body
at rest, a body turning, and a walking body's shaking accelerometer."""

from __future__ import annotations

import math

import numpy as np

from phasmid.shared.model.attitude import AttitudeFilter, AttitudeFilterParams, levelled
from phasmid.shared.schema import messages as m

DT = 0.01
G = 9.81


def _reading(roll: float, pitch: float, rates: tuple[float, float, float] = (0.0, 0.0, 0.0),
             shake: np.ndarray | None = None) -> m.ImuReading:
    f = np.array([-G * math.sin(pitch), G * math.sin(roll) * math.cos(pitch), G * math.cos(roll) * math.cos(pitch)])
    if shake is not None:
        f = f + shake
    zero = m.Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)  # the unit's own attitude: the filter never reads it
    return m.ImuReading(tick=0, stamp=0.0, orientation=zero, angular_velocity=m.Vector3(*rates),
                        linear_acceleration=m.Vector3(*f.tolist()))


def test_a_tilted_body_at_rest_reads_its_tilt_from_gravity():
    f = AttitudeFilter(AttitudeFilterParams(), DT)
    for _ in range(100):
        roll, pitch = f.update(_reading(math.radians(5), math.radians(-8)))
    assert math.degrees(roll) == pytest_approx(5) and math.degrees(pitch) == pytest_approx(-8)


def test_a_turning_body_is_followed_by_the_gyro_at_once():
    f = AttitudeFilter(AttitudeFilterParams(), DT)
    f.update(_reading(0.0, 0.0))
    rate = math.radians(15)  # pitching nose-down at 15 °/s for 1 s, as onto a ramp
    for k in range(1, 101):
        _roll, pitch = f.update(_reading(0.0, rate * k * DT, (0.0, rate, 0.0)))
    # behind by the smoothed accelerometer's lag only (its 0.1 s at 15 °/s, pulled at 1/tau)
    assert abs(math.degrees(pitch) - 15.0) < 0.6


def test_a_walking_body_s_shaking_accelerometer_does_not_tip_the_estimate():
    rng = np.random.default_rng(0)
    f = AttitudeFilter(AttitudeFilterParams(), DT)
    f.update(_reading(0.0, 0.0))
    errors = []
    for _ in range(3000):  # 30 s of the feet's impacts: ±3 m/s² per tick, as the sim's IMU reads while walking
        roll, pitch = f.update(_reading(0.0, 0.0, shake=rng.normal(0.0, 3.0, 3)))
        errors += [math.degrees(roll), math.degrees(pitch)]
    assert max(map(abs, errors)) < 4.0 and float(np.sqrt(np.mean(np.square(errors)))) < 1.0
    # the same readings straight from the accelerometer, tick by tick, were tens of degrees off
    raw = [math.degrees(math.atan2(-a[0], math.hypot(a[1], G + a[2]))) for a in rng.normal(0.0, 3.0, (300, 3))]
    assert max(abs(r) for r in raw) > 10


def test_levelled_points_are_turned_by_the_body_s_tilt():
    (x, y, z), = levelled([[1.0, 0.0, 0.0]], (0.0, math.radians(30)))  # nose down 30°: a point ahead is below
    assert abs(x - math.cos(math.radians(30))) < 1e-9 and abs(z + 0.5) < 1e-9 and y == 0.0


def pytest_approx(v: float):
    import pytest

    return pytest.approx(v, abs=0.05)


def test_a_wild_gyro_reading_is_clipped_to_the_unit_s_range_and_forgotten():
    f = AttitudeFilter(AttitudeFilterParams(), DT)
    f.update(_reading(0.0, 0.0))
    f.update(_reading(0.0, 0.0, (0.0, 1e9, 0.0)))  # one schema-valid but impossible sample
    assert abs(f.pitch) <= math.pi / 2
    for _ in range(int(10.0 / DT)):  # the accelerometer pulls it back within a few tau
        _roll, pitch = f.update(_reading(0.0, 0.0))
    assert abs(math.degrees(pitch)) < 1.0
