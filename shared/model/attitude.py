"""The body's roll and pitch from its IMU's gyro and accelerometer: a complementary filter.

A controller on a real robot does not get its attitude: it has rates (the gyro) and the specific
force (the accelerometer, gravity plus whatever the body's own accelerations add: a foot's
impact, a swaying step). The gyro, integrated, follows fast turns but drifts with its bias; the
accelerometer points at gravity on average but is thrown about by every acceleration. The filter
takes the gyro's change each tick and pulls the estimate towards the accelerometer's attitude
with a time constant (``tau``), less the further the accelerometer's magnitude is from 1 g (then
it is not measuring gravity alone; ``reject``). The accelerometer is smoothed first
(``accel_tau``): per tick it scatters by ±3 m/s² while walking (the feet's impacts), and the
attitude of each noisy sample, weighed by its magnitude, is biased (1.3-2° of pitch). Every node that needs the attitude runs its own
filter over the same ``sim/imu`` messages, so they agree (a node restarted mid-run starts its
filter again from the accelerometer and agrees again within ``tau``); nothing of the sim's own
attitude is used.
"""

from __future__ import annotations

import math
from typing import Annotated

from msgspec import Meta, Struct

from phasmid.shared.schema import messages as m

STANDARD_GRAVITY = 9.81  # m/s^2
GYRO_RANGE = 35.0  # rad/s (2000 °/s, a MEMS gyro's widest range): a reading beyond it is clipped there


class AttitudeFilterParams(Struct, kw_only=True, forbid_unknown_fields=True):
    """The complementary filter's figures. Tuned against the true attitude (recordings: forward
    seed 3, ramp with the CPG and the 14 cm box with Cruse at seed 20): roll and pitch error rms
    0.1-0.6°, at most 0.9-2.4°, mean within 0.5° (docs/decisions.md)."""

    # s: the accelerometer's pull. Several steps (0.9 s cycle at speed 1): a step's sway and
    # impacts average out; the gyro's bias (~0.03 °/s after calibration) tilts it by under 0.1°
    tau: Annotated[float, Meta(gt=0)] = 2.0
    # share of g the smoothed accelerometer's magnitude may differ from it and still count
    # (linearly less up to this, nothing beyond): a body accelerating says nothing of where down is
    reject: Annotated[float, Meta(gt=0, le=1)] = 0.3
    accel_tau: Annotated[float, Meta(ge=0)] = 0.1  # s: the accelerometer smoothed over ~10 ticks (0: not)


def accelerometer_attitude(a: m.Vector3) -> tuple[float, float]:
    """Roll and pitch (rad) that put gravity where the specific force ``a`` (body frame) points."""
    roll = math.atan2(a.y, a.z)
    pitch = math.atan2(-a.x, math.sqrt(a.y * a.y + a.z * a.z))
    return roll, pitch


class AttitudeFilter:
    """Roll and pitch (rad, Z-Y-X convention) from the IMU's readings, one per tick."""

    def __init__(self, params: AttitudeFilterParams, dt: float) -> None:
        self.params = params
        self.dt = dt
        self.roll = 0.0
        self.pitch = 0.0
        self.started = False
        self.accel = (0.0, 0.0, 0.0)  # m/s^2, the smoothed specific force
        self.alpha_accel = min(1.0, dt / params.accel_tau) if params.accel_tau > 0 else 1.0

    def update(self, imu: m.ImuReading) -> tuple[float, float]:
        """Take one reading; the estimate after it."""
        a = imu.linear_acceleration
        if not self.started:  # at rest before walking: the accelerometer alone is the best start
            self.accel = (a.x, a.y, a.z)
            self.roll, self.pitch = accelerometer_attitude(a)
            self.started = True
            return self.roll, self.pitch
        k = self.alpha_accel
        ax, ay, az = (f + k * (v - f) for f, v in zip(self.accel, (a.x, a.y, a.z), strict=True))
        self.accel = (ax, ay, az)
        wx, wy, wz = (max(-GYRO_RANGE, min(GYRO_RANGE, v)) for v in (imu.angular_velocity.x, imu.angular_velocity.y,
                                                                       imu.angular_velocity.z))
        sr, cr = math.sin(self.roll), math.cos(self.roll)
        tp = math.tan(max(-1.4, min(1.4, self.pitch)))  # Euler rates are singular at ±90°
        self.roll += (wx + (sr * wy + cr * wz) * tp) * self.dt
        self.pitch = max(-math.pi / 2, min(math.pi / 2, self.pitch + (cr * wy - sr * wz) * self.dt))
        magnitude = math.sqrt(ax * ax + ay * ay + az * az)
        trust = max(0.0, 1.0 - abs(magnitude - STANDARD_GRAVITY) / (self.params.reject * STANDARD_GRAVITY))
        gain = trust * min(1.0, self.dt / self.params.tau)
        roll, pitch = accelerometer_attitude(m.Vector3(ax, ay, az))
        self.roll = _wrap(self.roll + gain * _wrap(roll - self.roll))
        self.pitch += gain * (pitch - self.pitch)
        return self.roll, self.pitch


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


def levelled(points: list[list[float]], attitude: tuple[float, float] | None) -> list[tuple[float, float, float]]:
    """Body-frame points (x, y, z rows) turned by the sensed (roll, pitch): x forward and z up
    are then horizontal and vertical (the heading left out; without an IMU, the body frame's).
    Plain floats: a handful of points per tick, where numpy's per-call cost dominated."""
    if attitude is None:
        return [(x, y, z) for x, y, z in points]
    roll, pitch = attitude
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    # Ry(pitch)·Rx(roll)
    return [(cp * x + sp * sr * y + sp * cr * z, cr * y - sr * z, -sp * x + cp * sr * y + cp * cr * z)
            for x, y, z in points]
