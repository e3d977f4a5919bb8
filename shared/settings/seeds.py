"""Every random source of a run, derived from the run's one seed (``run.seed``) in this one place.

Each source has a stream of its own, so adding a source or drawing more from one never changes
another's numbers, and a leg's numbers do not depend on which process runs it. Lockstep runs with
the same seed and schedule therefore repeat exactly (tested), whatever the deployment.
"""

from __future__ import annotations

import zlib

import numpy as np

IMU_STREAM = 7  # the IMU's noise
RANDOM_START_STREAM = 11  # each foot's stroke position before walking (gait.random_start)
TERRAIN_STREAM = 13  # the blocks of a rough patch (shared/world/terrain.py)
ANTENNA_STREAM = 17  # the antennae's range noise
NEST_SEED_RANGE = 2**31 - 1  # NEST takes rng seeds 1 ... 2^31 - 1
LEG_SEED_FACTOR = 1000  # a leg's motor sub-network: seed x 1000 + leg (one network per leg and seed)


def imu(seed: int) -> np.random.Generator:
    """The IMU's noise generator (services/sim/imu.py)."""
    return np.random.default_rng([seed, IMU_STREAM])


def antennae(seed: int) -> np.random.Generator:
    """The antennae's range noise (services/sim/antennae.py)."""
    return np.random.default_rng([seed, ANTENNA_STREAM])


def random_start(seed: int, leg: int) -> np.random.Generator:
    """A leg's random start position (services/legs/local/layer.py)."""
    return np.random.default_rng([seed, RANDOM_START_STREAM, leg])


def terrain(seed: int, patch: str) -> np.random.Generator:
    """The generator of one rough patch's blocks (shared/world/terrain.py), by the patch's name:
    adding or moving another patch leaves this one's ground as it was. CRC-32, not ``hash``:
    Python salts string hashes per process, and every process must build the same ground."""
    return np.random.default_rng([seed, TERRAIN_STREAM, zlib.crc32(patch.encode())])


def motor_evaluation_points(seed: int) -> np.random.Generator:
    """The points the motor primitives' decoders are solved on (services/legs/motor/network.py)."""
    return np.random.default_rng(seed)


def motor_network(seed: int) -> int:
    """The Nengo seed of the whole motor network."""
    return seed


def motor_leg(seed: int, leg: int) -> int:
    """The Nengo seed of one leg's motor sub-network: its neurons' gains, biases and encoders."""
    return seed * LEG_SEED_FACTOR + leg


def braitenberg(seed: int) -> int:
    """NEST's kernel seed for the Braitenberg vehicle's Poisson inputs (services/braitenberg/circuit.py)."""
    return int(seed) % NEST_SEED_RANGE + 1
