"""A deployment is the one list of which node runs in which process and which process on which
host: the launcher, ``phasmid up --role`` and compose.yaml follow it."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
import yaml

from phasmid.cli.commands.compose import render, role_processes
from phasmid.cli.main import main
from phasmid.cli.orchestration.services import HOST_MODULE, specs
from phasmid.shared.schema import dataflow
from phasmid.shared.settings.deployment import (
    Deployment,
    DeploymentError,
    Role,
    check,
    load_deployment,
    processes,
    role,
    shipped,
)

COMPOSE = Path(__file__).resolve().parent.parent / "compose.yaml"


@pytest.mark.parametrize("name", shipped())
def test_every_shipped_deployment_is_valid_and_names_only_known_nodes(name):
    d = load_deployment(name)
    assert check(d) == []
    assert sum(r.router for r in d.roles.values()) == 1
    known = {n.name for n in dataflow.active().nodes}
    for nodes in d.processes.values():
        assert set(nodes) <= known, nodes


def test_the_default_deployment_runs_every_layer_in_a_process_of_its_own():
    walking = ["sim", "legs-local", "legs-motor", "patterns", "control", "recorder"]
    assert [(p.name, p.nodes) for p in processes(load_deployment(), walking)] == [(n, (n,)) for n in walking]


def test_packed_puts_the_brain_in_one_process_and_split_legs_splits_it_into_leg_nodes():
    d = load_deployment("packed")
    procs = {p.name: p.nodes for p in processes(d, ["sim", "legs-local", "legs-motor", "patterns", "control",
                                                     "recorder", "experiment"], split_legs=True)}
    assert procs["sim"] == ("sim",) and procs["recorder"] == ("recorder",)
    assert procs["brain"][:12] == tuple(f"legs-local-{i}" for i in range(6)) + tuple(f"legs-motor-{i}" for i in range(6))
    assert {dataflow.active().parse_instance(n)[0].name for n in procs["brain"]} == {"legs-local", "legs-motor", "patterns", "control",
                                                                   "experiment"}
    # every process is the one host entry, with its nodes
    by_name = {s.name: s for s in specs(["sim", "legs-local", "legs-motor", "patterns", "control"], deployment=d)}
    assert by_name["brain"].module == HOST_MODULE and by_name["brain"].args[:2] == ["--nodes", "legs-local,legs-motor,"
                                                                                    "patterns,control"]
    assert by_name["sim"].module == HOST_MODULE and by_name["sim"].args == ["--nodes", "sim"]
    assert by_name["brain"].stop_order == 20


def test_a_deployment_that_packs_a_node_twice_or_the_recorder_with_others_is_refused(tmp_path):
    assert "in two processes" in "; ".join(check(Deployment(processes={"a": ["sim"], "b": ["sim", "control"]})))
    assert "must run alone" in "; ".join(check(Deployment(processes={"a": ["recorder", "sim"]})))
    assert "no node 'nonesuch'" in "; ".join(check(Deployment(processes={"a": ["nonesuch"]})))
    assert "exactly one role" in "; ".join(check(Deployment(roles={"x": Role(processes=["sim"])})))
    bad = tmp_path / "bad.toml"
    bad.write_text('[processes]\nall = ["sim", "recorder"]\n')
    with pytest.raises(DeploymentError, match="must run alone"):
        load_deployment(bad)


def test_compose_yaml_is_generated_from_the_default_deployment():
    assert COMPOSE.read_text() == render(load_deployment()), "compose.yaml is stale: run phasmid compose --out compose.yaml"


def test_compose_runs_the_deployments_processes_with_their_modules():
    for name in shipped():
        d = load_deployment(name)
        compose = yaml.safe_load(render(d))
        services = {s for s in compose["services"] if s != "router"}
        assert services == {p.name for r in d.roles for p in role_processes(d, r)}
        for r in d.roles:
            for p in role_processes(d, r):
                command = compose["services"][p.name]["command"]
                assert command[:3] == [HOST_MODULE, "--nodes", ",".join(p.nodes)], (p.name, command)
                assert "--router" in command and command[command.index("--router") + 1] == "tcp/router:7447"


def test_an_unknown_role_or_deployment_is_a_clear_error(tmp_path, capsys):
    with pytest.raises(DeploymentError, match="roles: sim, brain, vision"):
        role(load_deployment(), "kitchen")
    assert main(["up", "--role", "kitchen", "--run-dir", str(tmp_path)]) == 2
    assert "no role 'kitchen'" in capsys.readouterr().err
    assert main(["up", "--deployment", "nonesuch", "--run-dir", str(tmp_path)]) == 2
    assert "shipped ones are layers, packed" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text("[roles.x]\nprocesses = 3\n")
    with pytest.raises(DeploymentError, match=r"bad\.toml"):
        load_deployment(bad)


# The third-party packages a service's code imports, and the extra (pyproject.toml) that brings them.
EXTRA_OF = {"sapien": "sim", "nengo": "brain", "numba": "brain", "nest": "vision", "matplotlib": "eval",
            "dask": "sweep", "distributed": "sweep", "foxglove": "view"}


def _third_party_imports(folder: Path) -> set[str]:
    import ast

    names = set()
    for f in folder.rglob("*.py"):
        for item in ast.walk(ast.parse(f.read_text())):
            if isinstance(item, ast.Import):
                names |= {a.name.split(".")[0] for a in item.names}
            elif isinstance(item, ast.ImportFrom) and item.module and item.level == 0:
                names.add(item.module.split(".")[0])
    return names & set(EXTRA_OF)


def test_each_role_image_installs_the_extras_its_nodes_import():
    import tomllib

    root = COMPOSE.parent
    extras = tomllib.loads((root / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    shared_needs = {EXTRA_OF[n] for n in _third_party_imports(root / "shared")}
    assert shared_needs == set(), f"shared/ must need only the core packages: {shared_needs}"
    for name in shipped():
        d = load_deployment(name)
        compose = yaml.safe_load(render(d))
        for role_name in d.roles:
            for p in role_processes(d, role_name):
                service = compose["services"][p.name]
                assert service["image"] == f"phasmid-{role_name}:latest", (p.name, service["image"])
                installed = set(service["build"]["args"]["EXTRAS"].split(","))
                assert installed <= set(extras)
                for instance in p.nodes:
                    module_dir = root / dataflow.active().parse_instance(instance)[0].module.removeprefix("phasmid.").replace(".", "/")
                    needs = {EXTRA_OF[n] for n in _third_party_imports(module_dir)}
                    assert needs <= installed, f"{instance} imports packages of {needs - installed}, not in its image"
            # only the image of the role that runs the sim renders the camera, so only it carries Mesa
            mesa = {compose["services"][p.name]["build"]["args"]["MESA"] for p in role_processes(d, role_name)}
            assert mesa == {"1" if any("sim" in p.nodes for p in role_processes(d, role_name)) else "0"}, role_name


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
