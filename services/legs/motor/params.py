"""The legs-motor node's parameters, its spiking network: ``[motor]`` in a run's configuration."""

from __future__ import annotations

from typing import Literal

from msgspec import Struct

from phasmid.shared.settings.config import PositiveFloat, PositiveInt


class MotorParams(Struct, kw_only=True, forbid_unknown_fields=True):
    """The spiking motor primitives (docs/motor-primitives.md)."""

    backend: Literal["fast", "nengo"] = "fast"
    n_u: PositiveInt = 200
    n_f: PositiveInt = 200
    n_fore_aft: PositiveInt = 100  # each of the two squares that make the fore-aft product (network.py)
    n_lift: PositiveInt = 100
    tau_rc: PositiveFloat = 0.02
    tau_ref: PositiveFloat = 0.002
    max_rate_low: PositiveFloat = 200.0
    max_rate_high: PositiveFloat = 400.0
    synapse: PositiveFloat = 0.005
    # s: the output synapse of both primitives' lift, which carries the posture height (legs/local/
    # body_posture.py), a signal slower than 0.4 s, besides the swing's lift. At the 5 ms of the
    # other synapses its spike noise moved a stance foot by 3.7 mm (std per tick; 0.03 s: 0.95 mm),
    # and on a stiff servo a stance foot had contact in 37-57 % of its stance ticks (0.03 s: 53-77 %;
    # CPG, speed 0.6, 12 s).
    # Forward, seed 0, 30 s, 0.005 -> 0.03 s: CPG at speed 0.6 0.83 -> 1.93 m, Cruse at 0.3 0.48 ->
    # 0.84 m; the 12 cm box, Cruse, rolled 21° -> 12°. 0.05 s lags the swing's lift: the body
    # dipped 4.9 cm at speed 1 (the forward experiment allows 4).
    lift_synapse: PositiveFloat = 0.03
    spike_counts: bool = False  # publish per-neuron spike counts on legs/<i>/spikes
    # Keep the built network per leg on disk (legs/motor/model_cache.py): a warm start loads it in
    # ~0.1 s instead of ~9 s of Nengo's builder. False builds every time.
    cache: bool = True
