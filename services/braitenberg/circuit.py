"""The 8-neuron Braitenberg circuit in NEST (docs/braitenberg.md): conductance-based LIF with alpha synapses.

Wiring (the neurorobotics platform's reference): camera red in the left half drives neurons 0
and 2, the right half 1 and 3, the non-red part 4, all through Poisson generators; 2 -> 7 and
3 -> 6 excite (red on the left drives the right output, turning the robot left, towards it);
0, 1 -> 5 inhibit; 4 -> 7 and 5 -> 7 excite. Neuron 5 fires tonically (threshold below rest):
with no red in view it and the non-red bias 4 drive output 7 alone and the robot spins; red in
view silences 5 and drives both outputs, and the robot walks towards it. This is the reference
wiring (5 a tonic drive that red inhibits), with the known variant 0, 1 -> 4 inhibitory on by
default (``braitenberg.inhibit_bias``): red silences the bias neuron 4 too, as the paper's prose
has it ("neuron 5 inhibits the bias when red is seen").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from phasmid.shared.settings import seeds

from .params import BraitenbergParams
from .vision import Fractions

# Neuron parameters of the reference circuit (NEST units: pF, ms, mV, nS), docs/braitenberg.md
BASE_PARAMS = {"C_m": 25.0, "g_L": 25.0 / 10.0, "E_L": -60.5, "V_th": -60.0, "V_reset": -60.5, "t_ref": 10.0,
               "tau_syn_ex": 2.5, "tau_syn_in": 2.5, "E_ex": 0.0, "E_in": -75.0}
GO_ON_PARAMS = {"V_th": -60.51, "V_reset": -61.6}  # neuron 5: below rest, tonic ~17 Hz
SYNAPSES = [  # (pre, post, weight nS; negative = inhibitory)
    (2, 7, 0.15), (3, 6, 0.15), (0, 5, -1.2), (1, 5, -1.2), (4, 7, 0.105), (5, 7, 0.14),
]
BIAS_INHIBITION = [(0, 4, -1.2), (1, 4, -1.2)]  # the variant: red also silences the bias
LEFT_OUT, RIGHT_OUT = 6, 7
# spikes a run context may gather before it is closed and the recorder emptied: reading them
# copies them all (asking the recorder anything does), so the copy stays short even while the
# input never changes (a blind camera); 200 costs the least per tick (measured with a steady input)
EVENTS_PER_CONTEXT = 200


@dataclass
class Reading:
    rates: list[float]  # Hz per neuron over the last slice
    v: list[float]  # mV
    spikes: list[int]
    left: float  # leaky-integrated output rates (Hz)
    right: float


class BraitenbergCircuit:
    """The network, stepped in slices of simulated time. NEST has one kernel per process, so a
    process runs one circuit at a time (creating another resets the first).

    The slices run inside one of NEST's run contexts (``Prepare``, ``Run`` per slice, ``Cleanup``)
    instead of a ``Simulate`` each, which pays preparing and cleaning up every time; a context
    lasts while the input stays the same, since a generator's new rate takes effect at the next
    ``Prepare``. ``Simulate(t)`` is ``Prepare``, ``Run(t)``, ``Cleanup``, so the spikes are the
    same as with a ``Simulate`` per slice (tests/test_braitenberg.py)."""

    def __init__(self, cfg: BraitenbergParams, seed: int) -> None:
        import nest  # imported here: NEST prints a banner and takes ~1 s to load

        self.nest = nest
        self.cfg = cfg
        nest.verbosity = nest.VerbosityLevel.ERROR
        nest.ResetKernel()
        nest.SetKernelStatus({"resolution": cfg.resolution, "rng_seed": seeds.braitenberg(seed),
                              "local_num_threads": 1, "print_time": False})
        self.neurons = nest.Create("iaf_cond_alpha", 8, params=BASE_PARAMS)
        self.neurons[5].set(GO_ON_PARAMS)
        self.neurons.set({"V_m": BASE_PARAMS["E_L"]})
        synapses = SYNAPSES + (BIAS_INHIBITION if cfg.inhibit_bias else [])
        for pre, post, w in synapses:
            nest.Connect(self.neurons[pre], self.neurons[post], syn_spec={"weight": w, "delay": cfg.resolution})
        self.gen_left = nest.Create("poisson_generator")
        self.gen_right = nest.Create("poisson_generator")
        self.gen_non_red = nest.Create("poisson_generator")
        w = {"weight": cfg.input_weight, "delay": cfg.resolution}
        nest.Connect(self.gen_left, self.neurons[0] + self.neurons[2], syn_spec=w)
        nest.Connect(self.gen_right, self.neurons[1] + self.neurons[3], syn_spec=w)
        nest.Connect(self.gen_non_red, self.neurons[4], syn_spec=w)
        self.recorder = nest.Create("spike_recorder")
        nest.Connect(self.neurons, self.recorder)
        self._first = self.neurons[0].global_id  # asking NEST costs tens of µs: once
        self.left = 0.0
        self.right = 0.0
        self._input: Fractions | None = None
        self._prepared = False  # inside a run context
        self._seen = 0  # the recorder's events of this context already read

    def set_input(self, f: Fractions) -> None:
        """Poisson rates from the camera fractions (docs/braitenberg.md); the same ones again
        change nothing."""
        if f == self._input:
            return
        self._end_context()
        c = self.cfg
        self.gen_left.rate = f.red_left * c.red_rate
        self.gen_right.rate = f.red_right * c.red_rate
        self.gen_non_red.rate = f.non_red * c.non_red_rate
        self._input = f

    def _end_context(self) -> None:
        if self._prepared:
            self.nest.Cleanup()
            self._prepared = False
        if self._seen:
            self.recorder.n_events = 0  # only outside a context
            self._seen = 0

    def close(self) -> None:
        """End the run context (at the node's finish)."""
        self._end_context()

    def step(self, seconds: float) -> Reading:
        """Simulate ``seconds``; the neurons' activity over that slice."""
        if not self._prepared:
            self.nest.Prepare()
            self._prepared = True
        self.nest.Run(seconds * 1000.0)
        everything = np.asarray(self.recorder.get("events")["senders"])  # this context's, one copy
        senders, self._seen = everything[self._seen:], len(everything)
        if self._seen > EVENTS_PER_CONTEXT:
            self._end_context()
        first = self._first
        counts = np.bincount(senders - first, minlength=8)[:8] if senders.size else np.zeros(8, dtype=int)
        decay = math.exp(-seconds / self.cfg.output_tau)
        # leaky integration: each spike adds 1/tau, so a steady rate r integrates to r (Hz)
        self.left = self.left * decay + float(counts[LEFT_OUT]) / self.cfg.output_tau
        self.right = self.right * decay + float(counts[RIGHT_OUT]) / self.cfg.output_tau
        return Reading(rates=(counts / seconds).tolist(), v=[float(x) for x in self.neurons.get("V_m")],
                       spikes=counts.astype(int).tolist(), left=self.left, right=self.right)


def command(left: float, right: float, cfg: BraitenbergParams) -> tuple[str, float, float, float]:
    """(direction, turn, forward, turning) from the output rates: forward = min(L, R) and
    turning = R - L, both in units of ``rate_unit`` (docs/braitenberg.md), mapped onto the control
    interface's motions: spin on the spot while red is not in view, walk straight or in an arc
    towards it once both outputs are active."""
    fwd = float(min(left, right)) / cfg.rate_unit
    turn = float(right - left) / cfg.rate_unit
    if fwd < cfg.walk_above:
        if abs(turn) < 1e-9:
            return "stop", 1.0, fwd, turn
        return ("left" if turn > 0 else "right"), 1.0, fwd, turn
    if abs(turn) < cfg.straight_below:
        return "forward", 0.0, fwd, turn
    arc = min(cfg.max_arc_turn, abs(right - left) / cfg.turn_unit)
    return ("left" if turn > 0 else "right"), arc, fwd, turn
