"""The ground-sensing node's parameters: ``[ground]`` in a run's configuration."""

from __future__ import annotations

from typing import Annotated

from msgspec import Meta, Struct, field

from phasmid.shared.model.attitude import AttitudeFilterParams
from phasmid.shared.settings.config import PositiveFloat

MAX_AHEAD = 10.0  # m: a GroundProfile's x bound
MIN_BIN_WIDTH = 0.001  # m: bins published to 4 decimals must stay apart


class GroundParams(Struct, kw_only=True, forbid_unknown_fields=True):
    """The profile of the ground ahead (services/ground/profile.py)."""

    first: float = 0.42  # m ahead of the body's centre: the first bin's centre (the front feet's reach begins)
    bin_width: PositiveFloat = 0.06  # m: about a foot's width, so a bin sees one height or an edge
    bins: Annotated[int, Meta(ge=1, le=64)] = 10  # up to 0.96 m ahead: where the antennae touch
    # s: a bin's height follows its touches this fast: the body walks ~2 cm in it (speed 1, 0.33 m/s)
    height_tau: PositiveFloat = 0.06
    # s: a bin's confidence comes and goes this fast. A bin the rays leave (the ground higher or
    # lower moves where they touch) fades out within about a step's swing
    confidence_tau: PositiveFloat = 0.15
    # m: touches in one bin further apart than this are an edge or a face, not ground to stand on
    even_band: PositiveFloat = 0.02
    attitude: AttitudeFilterParams = field(default_factory=AttitudeFilterParams)

    def __post_init__(self) -> None:
        """The bins must fit the profile's type: ahead within 10 m, apart by a millimetre at least."""
        if self.bin_width < MIN_BIN_WIDTH:
            raise ValueError(f"ground.bin_width {self.bin_width} m: at least {MIN_BIN_WIDTH} m")
        if abs(self.first) > MAX_AHEAD or abs(self.first + (self.bins - 1) * self.bin_width) > MAX_AHEAD:
            raise ValueError(f"ground.first and ground.bins put the bins beyond {MAX_AHEAD} m ahead")
