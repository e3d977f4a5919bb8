"""The processes ``phasmid up`` and ``phasmid run`` start: the run's nodes, packed into processes by
a deployment (shared/settings/deployment.py), as launcher specs. Every process is the one host
entry (``python -m phasmid.services --nodes …``, services/__main__.py)."""

from __future__ import annotations

from phasmid.shared.schema import dataflow
from phasmid.shared.settings.deployment import Deployment, Process, load_deployment, processes

from .launcher import ServiceSpec

HOST_MODULE = "phasmid.services"  # the entry of every process (services/__main__.py)
VIEW_PORT = 8765  # Foxglove's default for a WebSocket data source


def walking() -> list[str]:
    """The walking robot: the nodes of the run's dataflow that start with every robot and step per
    tick (sim, the leg layers, patterns, control, and a user's nodes that start always)."""
    return [n.name for n in dataflow.active().nodes if n.walking]


def default_up() -> list[str]:
    """What ``phasmid up`` starts: every node that starts always (the walking robot and the recorder)."""
    return [n.name for n in dataflow.active().nodes if n.start == "always"]


def startable() -> list[str]:
    """What ``phasmid up --services`` may name: every node but the experiment runner (``phasmid run``'s)."""
    return [n.name for n in dataflow.active().nodes if n.name != "experiment"]


def spec(p: Process) -> ServiceSpec:
    """How the launcher starts one process: the host entry with its node instances."""
    return ServiceSpec(p.name, HOST_MODULE, ["--nodes", ",".join(p.nodes)], p.stop_order, nodes=list(p.nodes))


def specs(names: list[str], recorder_out: str | None = None, view_port: int = VIEW_PORT,
          deployment: Deployment | None = None, split_legs: bool = False) -> list[ServiceSpec]:
    """The processes that run these nodes in a deployment (default: one per layer), with the
    recorder's output and the view's port (ValueError for an unknown node)."""
    df = dataflow.active()
    for n in names:
        try:
            df.node(n)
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
