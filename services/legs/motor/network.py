"""What the motor primitives are: their spiking networks, described with Nengo (NEF).

Per leg there is a swing and a stance primitive (docs/motor-primitives.md). Each is a chain of LIF populations

    u --b(u)--> f --> g_plus  = (x + s)/2 --square--> goal-out    (x = 2 b_fa - 1, s = step width)
                  --> g_minus = (x - s)/2 --square--> goal-out
                  --> g_lift  = b_lift + h ---------> goal-out      (h: the lift input)

* ``u`` represents the primitive's input u = 1 - r (r: reflection of its behaviour);
* ``f`` represents the base trajectories b(u): fore-aft (1 - cos pi u)/2 and lift
  (1 - cos 2 pi u)/2. Joints that share a trajectory share a dimension (delta and alpha share
  fore-aft, beta and gamma share lift): representing the same function twice only adds noise;
* ``g_plus`` and ``g_minus`` together form the fore-aft joint group: the signed stroke is the
  product x·s = ((x + s)/2)² - ((x - s)/2)², two 1-D squares (swing +x·s, stance -x·s). A
  negative step width swaps min and max of the fore-aft joints, which is the backward primitive,
  a smaller one the inner side of a turn. (A 2-D population decoding x·s directly was 5-8x less
  accurate at the corners x, s = ±1, where the feet wait between phases: rmse 0.09-0.14 against
  0.016 for the squares, measured with Nengo's rate decoders, 150 neurons.)
* ``g_lift`` represents b_lift plus the primitive's lift input h (lift units): for a swing the
  elevator reflex's extra lift or the search's reach below the swing's end, for both the leg's
  posture height from the posture behaviours, so the body's height and level are decoded from
  spikes too.
The decoders of the g populations carry the joint scaling (stroke amplitude, lift amplitudes)
and the left/right mirroring from ``shared.robot``, so what reaches the goal-out node is the
joint command relative to the standing pose, decoded from spikes.

Goal-out: the node sums both primitives of a leg. Each primitive's g populations receive an
inhibition of 1 - (its behaviour's activity): the active primitive passes, the other is silenced
(and with both inhibited, when the robot is not walking, the leg holds the standing pose).

This module only describes the network; ``executor`` runs it fast, ``nengo.Simulator`` runs it
as the reference.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import nengo
import numpy as np

from phasmid.shared.settings import seeds
from phasmid.shared.settings.config import GaitConfig
from phasmid.shared.world import robot as R

from .params import MotorParams

KINDS = ("swing", "stance")
POPULATIONS = ("u", "f", "plus", "minus", "lift")
GATED = ("plus", "minus", "lift")  # the g populations, inhibited when their primitive is not active
F_RADIUS = 1.5  # f holds two values in [0, 1]: |(1, 1)| = 1.41
# g_lift holds the lift (0 … 1) plus the lift input: the elevator reflex's extra lift, the
# search's reach below the swing's end, the posture's height (legs/local/body_posture.py); past
# ±1.2 the joint limits (beta 2.2166 = 1.5 + 1.19 · 0.6) or the leg's reach cut the command anyway,
# so the population need not hold more.
LIFT_RADIUS = 1.2
HALF_RADIUS = 1.1  # (x ± s)/2 lies in [-1, 1]; a little margin keeps ±1 off the tuning edge
EVAL_POINTS = 1500


def lift_value(kind: str, f: np.ndarray, gait: GaitConfig) -> float:
    """What g_lift represents of the trajectory (the lift input adds to it): for swing the lift,
    and the touch-down reach that takes the foot a little below the standing height at the end of
    the swing; for stance the press (down, at mid-stance)."""
    if kind == "swing":
        return float(f[1] - gait.touchdown_reach * f[0])
    return float(-gait.stance_press * f[1])


# Weight of the lift input onto each primitive's g_lift: the input is already in lift units
# (services/legs/motor/layer.py computes it from the leg's elevate, search and posture height).
LIFT_INPUT_GAIN = 1.0


def base_trajectories(u: np.ndarray | float) -> np.ndarray:
    """The base trajectories: [fore-aft (1 - cos pi u)/2, lift (1 - cos 2 pi u)/2]."""
    u = np.asarray(u, dtype=float)
    return np.stack([(1 - np.cos(np.pi * u)) / 2, (1 - np.cos(2 * np.pi * u)) / 2], axis=-1)


def stroke(kind: str, b_fa: float, s: float) -> float:
    """Signed fore-aft stroke in [-1, 1]: swing moves the foot from back to front, stance back."""
    x = 2 * b_fa - 1
    return s * (x if kind == "swing" else -x)


def kind_sign(kind: str) -> float:
    """+1 for swing (x·s), -1 for stance (-x·s)."""
    return 1.0 if kind == "swing" else -1.0


# Inhibition of the g populations, in units of the represented value: Nengo scales a connection
# into ``ens.neurons`` by each neuron's gain, so a neuron with intercept e is silenced once
# k·inhibition > 1 + |x| / radius - ... <= 2 for our radii. k = 3 silences every neuron from an
# inhibition of 0.67 on, and fades them gradually below it: the smooth hand-over of the primitives.
INHIBITION = 3.0


def joint_transforms(leg: R.Leg, kind: str, gait: GaitConfig) -> tuple[np.ndarray, np.ndarray]:
    """(fore-aft 4x1, lift 4x1) transforms from decoded values to (delta, alpha, beta, gamma)."""
    fore_aft = R.fore_aft_joints(leg, gait.protraction, gait.straight_stroke).reshape(4, 1)
    # both primitives move the foot up (+) and down (-) along the same joint direction: nearly
    # vertical, 0.12 m per unit at the standing pose (docs/motor-primitives.md)
    lift = np.array([[0.0], [0.0], [gait.lift_beta], [-gait.lift_gamma]])
    return fore_aft, lift


@dataclass
class Primitive:
    """The handles of one primitive's network."""

    leg: int
    kind: str
    u: nengo.Ensemble
    f: nengo.Ensemble
    plus: nengo.Ensemble
    minus: nengo.Ensemble
    lift: nengo.Ensemble
    lift_synapse: float  # s: the lift output's synapse (``MotorParams.lift_synapse``)
    connections: dict[str, nengo.Connection] = field(default_factory=dict)

    def population(self, name: str) -> nengo.Ensemble:
        return getattr(self, name)


@dataclass
class MotorNetwork:
    """The motor network of the legs one process runs, with its input and output nodes.

    Inputs are plain arrays the nodes read (set them before stepping): ``u``, ``inhibition`` and
    ``elevate`` (the lift input h, lift units) per primitive, ``step_width`` per leg. Primitive p belongs to leg ``legs[p // 2]``, kind
    ``KINDS[p % 2]``."""

    net: nengo.Network
    legs: tuple[int, ...]
    primitives: list[Primitive]
    u: np.ndarray
    inhibition: np.ndarray
    step_width: np.ndarray
    elevate: np.ndarray
    goal_out: list[nengo.Node]
    input_nodes: dict[str, nengo.Node]
    inhibition_gain: float


def _ensemble(n: int, dims: int, motor: MotorParams, radius: float = 1.0,
              eval_points: np.ndarray | None = None, label: str = "") -> nengo.Ensemble:
    kwargs = {}
    if eval_points is not None:
        kwargs["eval_points"] = eval_points
    return nengo.Ensemble(
        n, dims, radius=radius, label=label,
        neuron_type=nengo.LIF(tau_rc=motor.tau_rc, tau_ref=motor.tau_ref),
        max_rates=nengo.dists.Uniform(motor.max_rate_low, motor.max_rate_high), **kwargs)


def describe(legs: tuple[int, ...], motor: MotorParams, gait: GaitConfig, seed: int) -> MotorNetwork:
    """The Nengo network of the swing and stance primitives of ``legs``.

    Each leg is a sub-network seeded from (seed, leg), so a leg has the same neurons whichever
    process (or subset of legs) runs it."""
    n_prim = 2 * len(legs)
    u_in = np.zeros(n_prim)
    inh_in = np.ones(n_prim)
    e_in = np.zeros(n_prim)
    s_in = np.ones(len(legs))
    tau = motor.synapse
    k_inh = INHIBITION
    rng = seeds.motor_evaluation_points(seed)
    u_samples = rng.uniform(0, 1, EVAL_POINTS)
    f_points = base_trajectories(u_samples) + rng.normal(0, 0.03, (EVAL_POINTS, 2))
    half_points = rng.uniform(-1.05, 1.05, (EVAL_POINTS, 1))
    u_points = rng.uniform(-0.05, 1.05, (EVAL_POINTS, 1))
    lift_points = rng.uniform(-LIFT_RADIUS, LIFT_RADIUS, (EVAL_POINTS, 1))

    net = nengo.Network(label="motor primitives", seed=seeds.motor_network(seed))
    primitives: list[Primitive] = []
    goal_out: list[nengo.Node] = []
    with net:
        u_node = nengo.Node(lambda t: u_in, label="u input")
        inh_node = nengo.Node(lambda t: inh_in, label="inhibition input")
        s_node = nengo.Node(lambda t: s_in, label="step width input")
        e_node = nengo.Node(lambda t: e_in, label="elevate input")
        for li, leg_index in enumerate(legs):
            leg = R.LEGS[leg_index]
            with nengo.Network(label=f"leg {leg_index}", seed=seeds.motor_leg(seed, leg_index)):
                out = nengo.Node(size_in=R.JOINTS_PER_LEG, label=f"goal-out leg {leg_index}")
                goal_out.append(out)
                for kind in KINDS:
                    p = 2 * li + KINDS.index(kind)
                    prim = Primitive(
                        leg=leg_index, kind=kind,
                        u=_ensemble(motor.n_u, 1, motor, eval_points=u_points, label=f"{kind} u"),
                        f=_ensemble(motor.n_f, 2, motor, radius=F_RADIUS, eval_points=f_points, label=f"{kind} f(u)"),
                        plus=_ensemble(motor.n_fore_aft, 1, motor, radius=HALF_RADIUS, eval_points=half_points,
                                       label=f"{kind} g plus"),
                        minus=_ensemble(motor.n_fore_aft, 1, motor, radius=HALF_RADIUS, eval_points=half_points,
                                        label=f"{kind} g minus"),
                        lift=_ensemble(motor.n_lift, 1, motor, radius=LIFT_RADIUS, eval_points=lift_points,
                                       label=f"{kind} g lift"),
                        lift_synapse=motor.lift_synapse,
                    )
                    t_fa, t_lift = joint_transforms(leg, kind, gait)
                    c = prim.connections
                    c["u_in"] = nengo.Connection(u_node[p], prim.u, synapse=tau)
                    c["u_f"] = nengo.Connection(prim.u, prim.f, function=lambda x: base_trajectories(x[0]), synapse=tau)
                    half_x = lambda x: [x[0] - 0.5]  # noqa: E731 - (2 b - 1) / 2
                    c["f_plus"] = nengo.Connection(prim.f[0], prim.plus, function=half_x, synapse=tau)
                    c["s_plus"] = nengo.Connection(s_node[li], prim.plus, transform=0.5, synapse=tau)
                    c["f_minus"] = nengo.Connection(prim.f[0], prim.minus, function=half_x, synapse=tau)
                    c["s_minus"] = nengo.Connection(s_node[li], prim.minus, transform=-0.5, synapse=tau)
                    c["f_lift"] = nengo.Connection(prim.f, prim.lift, function=lambda x, k=kind: [lift_value(k, x, gait)],
                                                   synapse=tau)
                    # the lift input: elevator and search (swing), the posture's height (both)
                    c["e_lift"] = nengo.Connection(e_node[p], prim.lift, transform=LIFT_INPUT_GAIN, synapse=tau)
                    sign = kind_sign(kind)
                    square = lambda x: [x[0] * x[0]]  # noqa: E731
                    c["plus_out"] = nengo.Connection(prim.plus, out, function=square, transform=sign * t_fa, synapse=tau)
                    c["minus_out"] = nengo.Connection(prim.minus, out, function=square, transform=-sign * t_fa, synapse=tau)
                    c["lift_out"] = nengo.Connection(prim.lift, out, transform=t_lift, synapse=prim.lift_synapse)
                    for pop in (prim.plus, prim.minus, prim.lift):
                        c[f"inh_{pop.label}"] = nengo.Connection(
                            inh_node[p], pop.neurons, transform=-k_inh * np.ones((pop.n_neurons, 1)), synapse=tau)
                    primitives.append(prim)
    return MotorNetwork(net=net, legs=legs, primitives=primitives, u=u_in, inhibition=inh_in, step_width=s_in,
                        elevate=e_in, goal_out=goal_out,
                        input_nodes={"u": u_node, "inhibition": inh_node, "step_width": s_node, "elevate": e_node},
                        inhibition_gain=k_inh)


def ideal_command(leg_index: int, kind: str, u: float, s: float, gait: GaitConfig) -> np.ndarray:
    """What the primitive approximates, computed directly (for tests and error bounds only:
    the motor service never uses it)."""
    f = base_trajectories(u)
    t_fa, t_lift = joint_transforms(R.LEGS[leg_index], kind, gait)
    return np.asarray(R.STANDING_POSE) + (t_fa[:, 0] * stroke(kind, float(f[0]), s) + t_lift[:, 0] * lift_value(kind, f, gait))
