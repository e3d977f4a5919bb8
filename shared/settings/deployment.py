"""Which nodes run in which process, and which processes on which host: a deployment, as data.

A deployment file (TOML) packs nodes into processes and gives each host (a *role*) its
processes::

    description = "the brain in one process"

    [processes]                  # a process that hosts several nodes; any other node runs alone
    brain = ["legs-local", "legs-motor", "patterns", "control", "experiment", "braitenberg"]

    [roles.sim]                  # one host's share: `phasmid up --role sim`
    processes = ["sim", "recorder"]
    router = true

The shipped ones are in ``cli/orchestration/deployments/``: ``layers`` (the default: one process per layer,
the paper's architecture) and ``packed``. ``--deployment NAME|FILE`` picks one; compose.yaml is
generated from the default (``phasmid compose``).
"""

from __future__ import annotations

import importlib.resources
import tomllib
from dataclasses import dataclass
from pathlib import Path

import msgspec

from phasmid.shared.schema import dataflow
from phasmid.shared.world import robot as R

DEFAULT = "layers"


def deployments_dir() -> Path:
    """The folder of the deployments shipped with the package."""
    return Path(str(importlib.resources.files("phasmid.cli.orchestration") / "deployments"))


def shipped() -> list[str]:
    """The names of the shipped deployments."""
    return sorted(p.stem for p in deployments_dir().glob("*.toml"))


class Role(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """One host's share of the processes."""

    processes: list[str]
    router: bool = False  # this host runs the router (the others join it with --router)
    description: str = ""


class Deployment(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """Processes by name (each the nodes it hosts) and the roles of the hosts."""

    description: str = ""
    processes: dict[str, list[str]] = msgspec.field(default_factory=dict)
    roles: dict[str, Role] = msgspec.field(default_factory=dict)
    name: str = ""  # the file's stem (set when loaded)


class DeploymentError(ValueError):
    """A deployment file that cannot be used, or a role it does not have."""


@dataclass(frozen=True)
class Process:
    """One process of a run: its name (its liveliness token) and the node instances it hosts."""

    name: str
    nodes: tuple[str, ...]

    @property
    def alone(self) -> bool:
        """It hosts one node, under that node's own name (the service's own entry runs it)."""
        return len(self.nodes) == 1 and self.nodes[0] == self.name

    @property
    def stop_order(self) -> int:
        """When the launcher stops it: with the first of its nodes to stop."""
        return min(dataflow.active().parse_instance(n)[0].stop_order for n in self.nodes)


def resolve(name_or_file: str | Path | None = None) -> Path:
    """The file of a shipped deployment's name, or the file given."""
    text = str(name_or_file or DEFAULT)
    if text in shipped():
        return deployments_dir() / f"{text}.toml"
    p = Path(text)
    if p.suffix == ".toml" or p.exists():
        return p
    raise DeploymentError(f"no deployment {text!r}: shipped ones are {', '.join(shipped())}, or give a file")


def load_deployment(name_or_file: str | Path | None = None) -> Deployment:
    """A deployment by name (``layers``, ``packed``) or file (default: ``layers``), validated."""
    p = resolve(name_or_file)
    try:
        d = msgspec.convert(tomllib.loads(p.read_text()), Deployment)
    except (OSError, tomllib.TOMLDecodeError, msgspec.ValidationError) as e:
        raise DeploymentError(f"deployment {p}: {e}") from e
    d.name = p.stem
    problems = check(d)
    if problems:
        raise DeploymentError(f"deployment {p}: " + "; ".join(problems))
    return d


def check(d: Deployment) -> list[str]:
    """What is wrong with a deployment ([] when nothing)."""
    problems = []
    seen: dict[str, str] = {}
    df = dataflow.active()
    names = {n.name for n in df.nodes}
    removed = set(df.spec.removed)  # the run's dataflow took them out: a deployment may still name them
    for proc, nodes in d.processes.items():
        if not nodes:
            problems.append(f"process {proc} hosts no node")
        if proc in names and nodes != [proc]:
            problems.append(f"process {proc} has a node's name but hosts {', '.join(nodes)}")
        for n in nodes:
            if n in removed:
                continue
            if n not in names:
                problems.append(f"process {proc}: no node {n!r} (known: {', '.join(sorted(names))})")
            elif n in seen:
                problems.append(f"node {n} is in two processes ({seen[n]}, {proc})")
            else:
                seen[n] = proc
                if df.node(n).own_loop and len(nodes) > 1:
                    problems.append(f"process {proc}: {n} runs a loop of its own and must run alone")
    everywhere: dict[str, str] = {}
    for role_name, r in d.roles.items():
        for proc in r.processes:
            if proc not in d.processes and proc not in names and proc not in removed:
                problems.append(f"role {role_name}: no process or node {proc!r}")
            if proc in everywhere:
                problems.append(f"process {proc} is in two roles ({everywhere[proc]}, {role_name})")
            everywhere[proc] = role_name
    if d.roles and sum(r.router for r in d.roles.values()) != 1:
        problems.append("exactly one role runs the router")
    return problems


def role(deployment: Deployment, name: str) -> Role:
    """The role ``name``; DeploymentError naming the known ones otherwise."""
    if name not in deployment.roles:
        raise DeploymentError(f"no role {name!r} in the deployment {deployment.name} "
                              f"(roles: {', '.join(deployment.roles)})")
    return deployment.roles[name]


def role_nodes(deployment: Deployment, r: Role) -> list[str]:
    """The nodes a role's processes host (those the run's dataflow has). The role that runs the router
    also takes the nodes no role names that start with every robot (a user's new node): they run
    on the host that owns the run unless the deployment places them."""
    df = dataflow.active()
    own = [n for proc in r.processes for n in deployment.processes.get(proc, [proc]) if df.has(n)]
    if r.router:
        placed = {n for x in deployment.roles.values() for proc in x.processes for n in deployment.processes.get(proc, [proc])}
        own += [n.name for n in df.nodes if n.start == "always" and n.name not in placed and n.name not in own]
    return own


def processes(deployment: Deployment, nodes: list[str], split_legs: bool = False) -> list[Process]:
    """The processes that run these nodes: the deployment's packing of them (a process keeps the
    nodes of the list it hosts, in the deployment's order), every other node alone.
    ``split_legs``: legs-local and legs-motor as one node per leg, in the process that hosts
    them, or six processes of their own (legs-local-0 ... legs-local-5)."""
    df = dataflow.active()
    unknown = [n for n in nodes if not df.has(n)]
    if unknown:
        raise DeploymentError(f"no node {', '.join(unknown)} (known: {', '.join(x.name for x in df.nodes)})")

    def expand(n: str) -> list[str]:
        split = split_legs and df.node(n).per_leg
        return [df.instance(n, (i,)) for i in range(R.LEG_COUNT)] if split else [n]

    wanted = set(nodes)
    out: list[Process] = []
    placed: set[str] = set()
    for proc, members in deployment.processes.items():
        here = [n for n in members if n in wanted]
        if not here:
            continue
        placed |= set(here)
        if here == [proc]:
            out += [Process(i, (i,)) for i in expand(proc)]
        else:
            out.append(Process(proc, tuple(i for n in here for i in expand(n))))
    for n in nodes:
        if n not in placed:
            out += [Process(i, (i,)) for i in expand(n)]
            placed.add(n)
    return out
