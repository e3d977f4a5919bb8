"""Which services run on which host: the roles of a deployment (``phasmid up --role NAME``).

A deployment file (TOML) names each role's services and whether the role's host runs the
router. The shipped one (``cli/deployment.toml``) splits phasmid into a sim host and a brain
host; ``compose.yaml`` runs the same services (tests/test_deployment.py checks it).
"""

from __future__ import annotations

import importlib.resources
import tomllib
from pathlib import Path

import msgspec


def default_deployment() -> Path:
    """The deployment file shipped with the package."""
    return Path(str(importlib.resources.files("phasmid.cli") / "deployment.toml"))


class Role(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """One host's share of the services."""

    services: list[str]
    router: bool = False  # this host runs the router (the others join it with --router)
    description: str = ""


class Deployment(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """The roles of a deployment, by name."""

    roles: dict[str, Role]


class DeploymentError(ValueError):
    """A deployment file that cannot be used, or a role it does not have."""


def load_deployment(path: str | Path | None = None) -> Deployment:
    """The deployment in ``path`` (default: the shipped one), validated."""
    p = Path(path) if path else default_deployment()
    try:
        return msgspec.convert(tomllib.loads(p.read_text()), Deployment)
    except (OSError, tomllib.TOMLDecodeError, msgspec.ValidationError) as e:
        raise DeploymentError(f"deployment {p}: {e}") from e


def role(deployment: Deployment, name: str) -> Role:
    """The role ``name``; DeploymentError naming the known ones otherwise."""
    if name not in deployment.roles:
        raise DeploymentError(f"no role {name!r} in the deployment (roles: {', '.join(deployment.roles)})")
    return deployment.roles[name]
