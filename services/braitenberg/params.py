"""The Braitenberg vehicle's parameters: ``[braitenberg]`` in a run's configuration."""

from __future__ import annotations

from msgspec import Struct

from phasmid.shared.settings.config import Fraction, PositiveFloat


class BraitenbergParams(Struct, kw_only=True, forbid_unknown_fields=True):
    """The spiking Braitenberg vehicle (docs/braitenberg.md: the neurorobotics platform's circuit)."""

    # Hz of Poisson input per unit red fraction of a half. The reference gives 1000; the 8 m target
    # (~2 % of a half) then drives ~20 Hz, too weak to hold the search neuron 5 off (far, seed 1:
    # 3.0 m away after 120 s). 2000: 15 of 15 runs of all variants, seeds 0-2 (docs/braitenberg.md).
    red_rate: PositiveFloat = 2000.0
    # Hz per unit non-red fraction. The reference circuit gives 1000 and a vehicle variant with 75; at 1000 the
    # bias neuron 4 runs at its refractory limit (100 Hz) and no red input can silence it.
    non_red_rate: PositiveFloat = 75.0
    # The reference circuit's variant with 0, 1 -> 4 inhibitory too: red in view silences the bias neuron 4 as
    # well as 5, so only the red detectors drive the outputs. Without it 4 -> 7 keeps turning the
    # robot left while the target is small and on the right: from 8 m it never got closer than
    # 6.2 m in 120 s, spinning round each time the target left the view (braitenberg:far).
    inhibit_bias: bool = True
    input_weight: PositiveFloat = 0.15  # nS
    resolution: PositiveFloat = 0.1  # ms, NEST's integration step
    output_tau: PositiveFloat = 0.3  # s, leaky integration of the output neurons' spikes
    # Command mapping: rates in units of this (Hz); both outputs above spin_below -> walk.
    rate_unit: PositiveFloat = 20.0
    walk_above: Fraction = 0.25  # min(L, R) / rate_unit above this: walk (else spin on the spot)
    straight_below: Fraction = 0.2  # |R - L| / rate_unit below this: straight ahead, else an arc
    turn_unit: PositiveFloat = 100.0  # Hz of |R - L| per unit of arc turn: gentle arcs keep the target in view
    max_arc_turn: Fraction = 0.5  # the arc's turn amount (inner step width 1 - 2 turn) at most
