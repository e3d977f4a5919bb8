"""sim: SAPIEN physics and camera, the only owner of the world and of simulation time (node.py)."""

from __future__ import annotations

from typing import Any

CLOCK = True  # owns simulated time: the run's ticks are its ticks
PLAYBACK = ("Playback", "RenderUnavailable", "BodyFrame")  # phasmid render's way into the sim's scene (playback.py)


def __getattr__(name: str) -> Any:
    """``phasmid.services.sim.Playback`` and its kin, imported when asked (they need SAPIEN)."""
    if name in PLAYBACK:
        from . import playback

        return getattr(playback, name)
    raise AttributeError(name)


def build(ctx: Any) -> Any:
    """The sim node for this run (SAPIEN is imported here, not when the dataflow is checked)."""
    from .node import SimNode

    return SimNode(ctx)
