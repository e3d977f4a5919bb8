"""The processes ``phasmid up`` knows how to start, and the sets it starts by default."""

from __future__ import annotations

from phasmid.shared.schema.dataflow import NODES

from .launcher import ServiceSpec

# Module and stop order from the dataflow (shared/schema/dataflow.py): producers of sim time stop first,
# so every consumer sees the last tick; the recorder last. The experiment runner is started by
# `phasmid run` with its experiment (cli/run.py), not by name.
KNOWN: dict[str, ServiceSpec] = {n.name: ServiceSpec(n.name, n.module, stop_order=n.stop_order)
                                 for n in NODES if n.name != "experiment"}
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
