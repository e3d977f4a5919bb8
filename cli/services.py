"""The processes ``phasmid up`` and ``phasmid run`` start: the run's nodes, packed into processes by
a deployment (shared/settings/deployment.py), as launcher specs."""

from __future__ import annotations

from phasmid.shared.schema.dataflow import NODES, node, parse_instance
from phasmid.shared.settings.deployment import Deployment, Process, load_deployment, processes
from phasmid.shared.world import robot as R

from .launcher import ServiceSpec

HOST_MODULE = "phasmid.services"  # a process hosting several nodes (services/__main__.py)
VIEW_PORT = 8765  # Foxglove's default for a WebSocket data source

# The walking robot: the nodes the dataflow marks as the walking loop (sim, the leg layers,
# patterns, control); the experiment runner is started by `phasmid run` with its experiment.
WALKING = [n.name for n in NODES if n.walking]
DEFAULT_UP = [*WALKING, "recorder"]
STARTABLE = [n.name for n in NODES if n.name != "experiment"]  # what `phasmid up --services` may name


def spec(p: Process) -> ServiceSpec:
    """How the launcher starts one process: a node alone through its service's own entry
    (``--legs`` for a subset of the legs), several through the node host."""
    if p.alone:
        n, legs = parse_instance(p.name)
        args = ["--legs", ",".join(map(str, legs))] if n.per_leg and legs != tuple(range(R.LEG_COUNT)) else []
        return ServiceSpec(p.name, n.module, args, p.stop_order, nodes=list(p.nodes))
    return ServiceSpec(p.name, HOST_MODULE, ["--nodes", ",".join(p.nodes)], p.stop_order, nodes=list(p.nodes))


def specs(names: list[str], recorder_out: str | None = None, view_port: int = VIEW_PORT,
          deployment: Deployment | None = None, split_legs: bool = False) -> list[ServiceSpec]:
    """The processes that run these nodes in a deployment (default: one per layer), with the
    recorder's output and the view's port (ValueError for an unknown node)."""
    for n in names:
        try:
            node(n)
        except KeyError as e:
            raise ValueError(str(e).strip("'\"")) from e
    out = []
    for p in processes(deployment or load_deployment(), names, split_legs):
        s = spec(p)
        if p.nodes == ("recorder",) and recorder_out:
            s.args += ["--out", recorder_out]
        if p.nodes == ("view",):
            s.args += ["--port", str(view_port)]
        out.append(s)
    return out
