"""The body's inertial measurement unit: what a real robot's IMU reports, errors included.

Gyro: the body-frame angular velocity plus a bias and white noise; the bias is the residual
after the start-up calibration (drawn once) plus a random walk (the in-run drift). Accelerometer:
the body-frame specific force (linear acceleration minus gravity, so a robot at rest reads +9.81
m/s^2 up) plus bias and noise. Orientation: what the unit's own filter reports: roll and pitch
from gravity, so tilted by the accelerometer's bias (bias / g), and a heading that drifts by the
integrated z bias (no compass), with a little white noise on each angle. All of it comes from one
generator seeded by the run's seed, so lockstep runs repeat exactly. The unit class and its
figures: ``ImuConfig``.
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
        self.gyro_bias = np.asarray(cfg.gyro_bias, dtype=float) + self.rng.normal(0.0, cfg.gyro_bias_sigma, 3)
        self.accel_bias = np.asarray(cfg.accel_bias, dtype=float) + self.rng.normal(0.0, cfg.accel_bias_sigma, 3)
        self.heading_drift = 0.0
        self.last_velocity: np.ndarray | None = None

    def read(self, tick: int, stamp: float, q_wxyz: np.ndarray, v_world: np.ndarray, w_world: np.ndarray) -> m.ImuReading:
        """The reading of this tick from the body's true attitude and twist (world frame)."""
        c = self.cfg
        rot = quat_to_matrix(*q_wxyz)
        accel = (v_world - self.last_velocity) / self.dt if self.last_velocity is not None else np.zeros(3)
        self.last_velocity = np.array(v_world, dtype=float)
        self.gyro_bias += self.rng.normal(0.0, c.gyro_bias_walk * np.sqrt(self.dt), 3)
        gyro = rot.T @ np.asarray(w_world) + self.gyro_bias + self.rng.normal(0.0, c.gyro_noise, 3)
        specific = rot.T @ (accel - GRAVITY) + self.accel_bias + self.rng.normal(0.0, c.accel_noise, 3)
        self.heading_drift += self.gyro_bias[2] * self.dt
        noise = self.rng.normal(0.0, c.orientation_noise, 3)
        # the filter's "down" is the accelerometer's: its bias tilts roll and pitch by bias / g
        tilt = small_rotation(self.accel_bias[1] / -GRAVITY[2], -self.accel_bias[0] / -GRAVITY[2], 0.0)
        reported = quat_multiply(small_rotation(0.0, 0.0, self.heading_drift),
                                 quat_multiply(np.asarray(q_wxyz, dtype=float), quat_multiply(tilt, small_rotation(*noise))))
        reported /= np.linalg.norm(reported)
        w, x, y, z = (round(float(v), 7) for v in reported)
        return m.ImuReading(
            tick=tick, stamp=stamp,
            orientation=m.Quaternion(x=x, y=y, z=z, w=w),
            angular_velocity=m.Vector3(*(round(float(v), 6) for v in gyro)),
            linear_acceleration=m.Vector3(*(round(float(v), 5) for v in specific)))
