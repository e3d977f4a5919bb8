"""The processes ``phasmid up`` knows how to start, and the sets it starts by default."""

from __future__ import annotations

from .launcher import ServiceSpec

# stop_order: producers of sim time first, so every consumer sees the last tick; recorder last.
KNOWN: dict[str, ServiceSpec] = {
    "sim": ServiceSpec("sim", "phasmid.services.sim", stop_order=10),
    "sweep": ServiceSpec("sweep", "phasmid.services.sweep", stop_order=20),
    "legs-local": ServiceSpec("legs-local", "phasmid.services.legs.local", stop_order=20),
    "legs-motor": ServiceSpec("legs-motor", "phasmid.services.legs.motor", stop_order=20),
    "patterns": ServiceSpec("patterns", "phasmid.services.patterns", stop_order=20),
    "control": ServiceSpec("control", "phasmid.services.control", stop_order=20),
    "braitenberg": ServiceSpec("braitenberg", "phasmid.services.braitenberg", stop_order=20),
    "recorder": ServiceSpec("recorder", "phasmid.services.recorder", stop_order=90),
    "view": ServiceSpec("view", "phasmid.services.view", stop_order=80),
}
VIEW_PORT = 8765  # Foxglove's default for a WebSocket data source

WALKING = ["sim", "legs-local", "legs-motor", "patterns", "control"]
DEFAULT_UP = [*WALKING, "recorder"]


def specs(names: list[str], recorder_out: str | None = None, view_port: int = VIEW_PORT) -> list[ServiceSpec]:
    """Service specs for these names (ValueError for an unknown one)."""
    out = []
    for n in names:
        if n not in KNOWN:
            raise ValueError(f"unknown service {n!r}; known: {', '.join(KNOWN)}")
        base = KNOWN[n]
        args = list(base.args)
        if n == "recorder" and recorder_out:
            args += ["--out", recorder_out]
        if n == "view":
            args += ["--port", str(view_port)]
        out.append(ServiceSpec(base.name, base.module, args, base.stop_order))
    return out
