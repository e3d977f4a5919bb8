"""The body's inertial measurement unit: what a real robot's IMU reports, errors included.

Gyro: the body-frame angular velocity plus a constant bias and white noise. Accelerometer: the
body-frame specific force (linear acceleration minus gravity, so a robot at rest reads +9.81 m/s^2
up) plus bias and noise. Orientation: what the unit's own filter reports: the true attitude with
its heading drifting by the integrated gyro bias and a little white noise on each angle. The
noise comes from one generator seeded by the run's seed, so lockstep runs repeat exactly.
"""

from __future__ import annotations

import numpy as np

from phasmid.shared.schema import messages as m
from phasmid.shared.settings import seeds
from phasmid.shared.settings.config import ImuConfig

GRAVITY = np.array([0.0, 0.0, -9.81])


def quat_to_matrix(w: float, x: float, y: float, z: float) -> np.ndarray:
    """Rotation matrix (body -> world) of a unit quaternion."""
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of (w, x, y, z) quaternions."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw])


def small_rotation(rx: float, ry: float, rz: float) -> np.ndarray:
    """Quaternion (w, x, y, z) of a rotation vector."""
    angle = float(np.sqrt(rx * rx + ry * ry + rz * rz))
    if angle < 1e-12:
        return np.array([1.0, 0.0, 0.0, 0.0])
    s = np.sin(angle / 2) / angle
    return np.array([np.cos(angle / 2), rx * s, ry * s, rz * s])


class Imu:
    """One IMU on the base link, read once per control tick."""

    def __init__(self, cfg: ImuConfig, seed: int, dt: float) -> None:
        self.cfg = cfg
        self.dt = dt
        self.rng = seeds.imu(seed)
        self.heading_drift = 0.0
        self.last_velocity: np.ndarray | None = None

    def read(self, tick: int, stamp: float, q_wxyz: np.ndarray, v_world: np.ndarray, w_world: np.ndarray) -> m.ImuReading:
        """The reading of this tick from the body's true attitude and twist (world frame)."""
        c = self.cfg
        rot = quat_to_matrix(*q_wxyz)
        accel = (v_world - self.last_velocity) / self.dt if self.last_velocity is not None else np.zeros(3)
        self.last_velocity = np.array(v_world, dtype=float)
        gyro = rot.T @ np.asarray(w_world) + np.asarray(c.gyro_bias) + self.rng.normal(0.0, c.gyro_noise, 3)
        specific = rot.T @ (accel - GRAVITY) + np.asarray(c.accel_bias) + self.rng.normal(0.0, c.accel_noise, 3)
        self.heading_drift += c.gyro_bias[2] * self.dt
        noise = self.rng.normal(0.0, c.orientation_noise, 3)
        reported = quat_multiply(small_rotation(0.0, 0.0, self.heading_drift),
                                 quat_multiply(np.asarray(q_wxyz, dtype=float), small_rotation(*noise)))
        reported /= np.linalg.norm(reported)
        w, x, y, z = (round(float(v), 7) for v in reported)
        return m.ImuReading(
            tick=tick, stamp=stamp,
            orientation=m.Quaternion(x=x, y=y, z=z, w=w),
            angular_velocity=m.Vector3(*(round(float(v), 6) for v in gyro)),
            linear_acceleration=m.Vector3(*(round(float(v), 5) for v in specific)))
