"""The deployment file is the one list of which service runs on which host: compose.yaml and
``phasmid up --role`` follow it."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from phasmid.cli.main import main
from phasmid.cli.services import KNOWN
from phasmid.shared.deployment import DeploymentError, load_deployment, role

COMPOSE = Path(__file__).resolve().parent.parent / "compose.yaml"


def test_every_role_names_known_services_and_exactly_one_runs_the_router():
    d = load_deployment()
    assert sum(r.router for r in d.roles.values()) == 1
    for r in d.roles.values():
        assert set(r.services) <= set(KNOWN), r.services
    everything = [s for r in d.roles.values() for s in r.services]
    assert len(everything) == len(set(everything)), "a service in two roles"


def test_compose_runs_the_deployments_services_with_their_modules():
    compose = yaml.safe_load(COMPOSE.read_text())
    services = {name for name in compose["services"] if name != "router"}
    d = load_deployment()
    assert services == {s for r in d.roles.values() for s in r.services}
    for name in services:
        command = compose["services"][name]["command"]
        assert command[0] == KNOWN[name].module, (name, command)
        assert "--router" in command and command[command.index("--router") + 1] == "tcp/router:7447"


def test_an_unknown_role_is_a_clear_error(tmp_path, capsys):
    with pytest.raises(DeploymentError, match="roles: sim, brain, vision"):
        role(load_deployment(), "kitchen")
    assert main(["up", "--role", "kitchen", "--run-dir", str(tmp_path)]) == 2
    assert "no role 'kitchen'" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text("[roles.x]\nservices = 3\n")
    with pytest.raises(DeploymentError, match=r"bad\.toml"):
        load_deployment(bad)
