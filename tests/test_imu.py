"""The simulated IMU: a MEMS unit's noise, its calibrated bias and the bias's drift, seeded by the run."""

from __future__ import annotations

import math

import numpy as np
import pytest

from phasmid.evaluation.metrics import quat_rpy
from phasmid.services.sim.imu import Imu
from phasmid.shared.settings.config import ImuConfig

DT = 0.01
LEVEL = np.array([1.0, 0.0, 0.0, 0.0])  # (w, x, y, z)


def _readings(cfg: ImuConfig, seed: int, seconds: float):
    imu = Imu(cfg, seed, DT)
    return [imu.read(k, k * DT, LEVEL, np.zeros(3), np.zeros(3)) for k in range(int(seconds / DT))]


def _heading(q) -> float:
    return math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))


def test_a_resting_unit_reads_gravity_and_small_rates_with_its_stated_noise():
    cfg = ImuConfig()
    r = _readings(cfg, 0, 20.0)
    gyro = np.array([[x.angular_velocity.x, x.angular_velocity.y, x.angular_velocity.z] for x in r])
    acc = np.array([[x.linear_acceleration.x, x.linear_acceleration.y, x.linear_acceleration.z] for x in r])
    assert acc[:, 2].mean() == pytest.approx(9.81, abs=0.1)
    # white noise as stated, around a bias of the calibration's size
    assert gyro[:, 0].std() == pytest.approx(cfg.gyro_noise, rel=0.15)
    assert np.all(np.abs(gyro.mean(axis=0)) < 5 * cfg.gyro_bias_sigma + 3 * cfg.gyro_bias_walk * math.sqrt(20))
    q = r[-1].orientation
    roll, pitch, _yaw = quat_rpy(q.x, q.y, q.z, q.w)
    assert abs(roll) < 0.01 and abs(pitch) < 0.01  # the filter's level follows gravity: no drift


def test_the_heading_drifts_with_the_gyro_bias_and_differs_by_seed_but_repeats_for_one():
    cfg = ImuConfig()
    ends = {seed: _heading(_readings(cfg, seed, 60.0)[-1].orientation) for seed in range(6)}
    assert len({round(v, 9) for v in ends.values()}) == 6  # each run's unit has a bias of its own
    assert any(abs(v) > 1e-3 for v in ends.values())  # it drifts (rad over a minute)
    assert all(abs(v) < math.radians(5) for v in ends.values())  # a calibrated MEMS unit: a few degrees at most
    again = _heading(_readings(cfg, 3, 60.0)[-1].orientation)
    assert again == ends[3]  # the same seed, the same unit
    still = ImuConfig(gyro_bias_sigma=0.0, gyro_bias_walk=0.0)
    assert abs(_heading(_readings(still, 3, 60.0)[-1].orientation)) < 0.005  # no bias: no drift beyond the noise
