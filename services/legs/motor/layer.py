"""The motor control layer's domain: the spiking motor primitives of the legs one node runs
(docs/motor-primitives.md). No networking: services/legs/motor/node.py steps it once per tick.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from phasmid.shared.schema import messages as m
from phasmid.shared.settings.config import Config
from phasmid.shared.world import robot as R

from .executor import POPS, FastExecutor, NengoExecutor
from .model_cache import leg_parameters
from .network import KINDS, LIFT_RADIUS, describe
from .params import MotorParams

STANDING = np.asarray(R.STANDING_POSE)


class MotorLayer:
    """The spiking motor primitives of some legs (no networking)."""

    def __init__(self, legs: tuple[int, ...], cfg: Config, say: Callable[[str], None] = lambda _s: None,
                 motor: MotorParams | None = None) -> None:
        """``say`` hears what a cold start builds; ``motor``: the node's parameters (defaults when None)."""
        motor = motor or MotorParams()
        self.motor = motor
        self.legs = legs
        self.cfg = cfg
        self.net = describe(legs, motor, cfg.gait, cfg.run.seed)
        self.built: list[int] = list(legs)  # the legs Nengo's builder ran for (the rest came from the cache)
        dt = cfg.time.snn_dt
        self.steps = max(1, round(cfg.time.control_dt / dt))
        if motor.backend == "nengo":
            self.executor: FastExecutor | NengoExecutor = NengoExecutor(self.net, dt)
        else:
            params, self.built = leg_parameters(legs, cfg, motor, motor.cache, say)
            self.executor = FastExecutor(self.net, dt, motor.tau_rc, motor.tau_ref, motor.synapse,
                                         params=params)
            self.executor.run(0)  # compile (or load the cached kernel) before the first tick
        per_pop = {"u": "n_u", "f": "n_f", "plus": "n_fore_aft", "minus": "n_fore_aft", "lift": "n_lift"}
        self.sizes = {name: getattr(motor, per_pop[name]) for name in POPS}
        self._pop_names = [f"{kind}.{name}" for kind in KINDS for name in POPS]  # a leg's, in message order
        # a leg's rest posture moves along its stroke by the centre its behaviour asks for
        # (legs/local/posture.py): these joint offsets per stroke unit, the primitives' own
        self._per_stroke = np.stack([R.fore_aft_joints(R.LEGS[i], cfg.gait.protraction, cfg.gait.straight_stroke)
                                     for i in legs])
        self._centre = np.zeros(len(legs))
        self._lo = np.array([R.LIMITS[n][0] for n in R.JOINT_NAMES])
        self._hi = np.array([R.LIMITS[n][1] for n in R.JOINT_NAMES])

    def set_inputs(self, behaviours: dict[int, m.LegBehaviour | None]) -> None:
        """u = 1 - r and inhibition = 1 - activity per primitive, step width per leg."""
        n = self.net
        for li, leg in enumerate(self.legs):
            b = behaviours.get(leg)
            for k, kind in enumerate(KINDS):
                p = 2 * li + k
                if b is None:
                    n.u[p], n.inhibition[p], n.elevate[p] = 0.0, 1.0, 0.0
                else:
                    trace = b.swing if kind == "swing" else b.stance
                    n.u[p] = 1.0 - trace.reflection
                    n.inhibition[p] = 1.0 - trace.activity  # standing: both inactive, the standing pose
                    n.elevate[p] = self.lift_input(kind, b)
            n.step_width[li] = b.step_width if b is not None else 1.0
            self._centre[li] = b.centre if b is not None else 0.0

    def lift_input(self, kind: str, b: m.LegBehaviour) -> float:
        """A primitive's lift input (lift units): the leg's posture height, and for the swing the
        elevator reflex's extra lift (+) or the search's reach below the swing's end (-)."""
        g = self.cfg.gait
        extra = 0.0
        if kind == "swing":
            extra = g.elevator_lift * b.elevate if b.elevate > 0 else g.search_depth * b.elevate
        return float(np.clip(b.height + extra, -LIFT_RADIUS, LIFT_RADIUS))

    def step(self) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Run one control tick of the network: joint targets (L, 4) and spike counts. The
        decoded output is relative to the rest posture: the standing pose, moved along the stroke
        to the leg's centre where it has one."""
        out = self.executor.run(self.steps)
        rest = STANDING + self._centre[:, None] * self._per_stroke if self._centre.any() else STANDING
        return rest + out, self.executor.take_counts()

    def targets(self, q: np.ndarray) -> list[list[float]]:
        """Each leg's joint targets as sent: rounded to 6 decimals, never beyond the joint limits."""
        return np.clip(np.round(q, 6), self._lo, self._hi).tolist()

    def spikes(self, tick: int, stamp: float, counts: dict[str, np.ndarray], with_counts: bool) -> list[m.LegSpikes]:
        """Mean population rates (Hz) per leg over the tick."""
        span = self.steps * self.cfg.time.snn_dt
        # (primitive, population) rates in one array: row 2*leg+kind, one column per population
        rates = np.round(np.stack([counts[name].sum(axis=1) / (counts[name].shape[1] * span) for name in POPS],
                                  axis=1), 3).tolist()
        names = self._pop_names
        msgs = []
        for li, leg in enumerate(self.legs):
            row = rates[2 * li] + rates[2 * li + 1]  # swing's populations, then stance's
            pops = [m.PopulationActivity(name=name, rate=rate, counts=(
                counts[name.split(".")[1]][2 * li + (j >= len(POPS))].tolist() if with_counts else None))
                for j, (name, rate) in enumerate(zip(names, row, strict=True))]
            msgs.append(m.LegSpikes(tick=tick, stamp=stamp, leg=leg, populations=pops))
        return msgs
