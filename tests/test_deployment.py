"""The deployment file is the one list of which service runs on which host: compose.yaml and
``phasmid up --role`` follow it."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
import yaml

from phasmid.cli.main import main
from phasmid.cli.services import KNOWN
from phasmid.shared.settings.deployment import DeploymentError, load_deployment, role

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


# The third-party packages a service's code imports, and the extra (pyproject.toml) that brings them.
EXTRA_OF = {"sapien": "sim", "nengo": "brain", "numba": "brain", "nest": "vision", "matplotlib": "eval",
            "dask": "sweep", "distributed": "sweep", "foxglove": "view"}


def _third_party_imports(folder: Path) -> set[str]:
    import ast

    names = set()
    for f in folder.rglob("*.py"):
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.Import):
                names |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names.add(node.module.split(".")[0])
    return names & set(EXTRA_OF)


def test_each_role_image_installs_the_extras_its_services_import():
    import tomllib

    root = COMPOSE.parent
    extras = tomllib.loads((root / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    compose = yaml.safe_load(COMPOSE.read_text())
    shared_needs = {EXTRA_OF[n] for n in _third_party_imports(root / "shared")}
    assert shared_needs == set(), f"shared/ must need only the core packages: {shared_needs}"
    for role_name, r in load_deployment().roles.items():
        for name in r.services:
            service = compose["services"][name]
            assert service["image"] == f"phasmid-{role_name}:latest", (name, service["image"])
            installed = set(service["build"]["args"]["EXTRAS"].split(","))
            assert installed <= set(extras)
            module_dir = root / KNOWN[name].module.removeprefix("phasmid.").replace(".", "/")
            needs = {EXTRA_OF[n] for n in _third_party_imports(module_dir)}
            assert needs <= installed, f"{name} imports packages of {needs - installed}, not in its image"
    # only the sim's image renders the camera, so only it carries Mesa
    assert {n: s["build"]["args"]["MESA"] for n, s in compose["services"].items() if "build" in s} == {
        n: ("1" if n in load_deployment().roles["sim"].services else "0") for n, s in compose["services"].items()
        if "build" in s}


# The Compose specification's JSON Schema, fetched by `scripts/setup.sh --test` (from PyPI's
# docker-compose 1.29.2 wheel: no Docker engine or compose plugin is available here).
COMPOSE_SCHEMA = Path(sys.prefix) / "share" / "compose-spec" / "compose_spec.json"


def _compose_validator():
    import json
    import warnings

    import jsonschema

    assert COMPOSE_SCHEMA.is_file(), f"{COMPOSE_SCHEMA} is missing: run scripts/setup.sh --test"
    schema = json.loads(COMPOSE_SCHEMA.read_text())
    with warnings.catch_warnings():  # it names draft 2019-09's meta-schema, which jsonschema resolves itself
        warnings.simplefilter("ignore", DeprecationWarning)
        return jsonschema.validators.validator_for(schema)(schema)


def test_compose_yaml_follows_the_compose_specification_s_json_schema():
    errors = [f"{'/'.join(map(str, e.path))}: {e.message}" for e in _compose_validator().iter_errors(
        yaml.safe_load(COMPOSE.read_text()))]
    assert errors == []


def test_the_compose_schema_check_catches_a_misspelled_service_key():
    compose = yaml.safe_load(COMPOSE.read_text())
    name = next(iter(compose["services"]))
    compose["services"][name]["restart_policy"] = "always"  # `restart` is the key
    assert list(_compose_validator().iter_errors(compose))
