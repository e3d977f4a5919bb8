"""The sweep commander's parameters: ``[sweep]`` in a run's configuration."""

from __future__ import annotations

from msgspec import Struct

from phasmid.shared.settings.config import NonNegFloat, PositiveFloat


class SweepParams(Struct, kw_only=True, forbid_unknown_fields=True):
    """The joint-sweep commander that stands in for the leg layers (services/sweep: the
    foundation demo and tests)."""

    stand: NonNegFloat = 2.0  # s of standing before the sweep
    per_leg: PositiveFloat = 1.0  # s per leg
    hold: bool = False  # never sweep: stand still
