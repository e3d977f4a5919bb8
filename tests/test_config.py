"""Configuration: defaults, TOML file, overrides, validation."""

from __future__ import annotations

import pytest

from phasmid.shared.settings.config import Config, ConfigError, build_config, config_from_json, config_to_json


def test_defaults_follow_the_design_guide_values():
    cfg = Config()
    assert (cfg.time.physics_dt, cfg.time.control_dt, cfg.time.snn_dt) == (0.002, 0.01, 0.001)
    assert cfg.time.mode == "lockstep"
    assert cfg.substeps == 5
    assert cfg.bus.robot == "lauron"


def test_file_then_overrides_win_in_that_order(tmp_path):
    f = tmp_path / "run.toml"
    f.write_text('[time]\ncontrol_dt = 0.02\n[sim.camera]\nwidth = 320\n')
    cfg = build_config(f, ["sim.camera.width=160", "run.seed=7", "bus.connect=[\"tcp/10.0.0.1:7447\"]"])
    assert cfg.time.control_dt == 0.02
    assert cfg.sim.camera.width == 160
    assert cfg.run.seed == 7
    assert cfg.bus.connect == ["tcp/10.0.0.1:7447"]


@pytest.mark.parametrize("override, needle", [
    ("time.control_dt=-1", "control_dt"),
    ("time.mode=sometimes", "mode"),
    ("sim.camera.bogus=1", "bogus"),
    ("nonsense", "section.key=value"),
])
def test_invalid_configuration_is_a_clear_error(override, needle):
    with pytest.raises(ConfigError, match=needle):
        build_config(overrides=[override])


def test_json_round_trip_is_lossless():
    cfg = build_config(overrides=["run.seed=42", "sim.world=showcase"])
    assert config_from_json(config_to_json(cfg)) == cfg


def _served(cfg):
    from phasmid.shared.settings.run_config import served

    return served(cfg)


def test_the_digest_leaves_out_how_a_host_reaches_the_bus_but_not_the_run():
    from phasmid.shared.settings.run_config import config_digest

    base = build_config()
    other_host = build_config(overrides=['bus.connect=["tcp/10.0.0.1:7447"]', "bus.mode=peer"])
    assert config_digest(base) == config_digest(other_host)
    assert config_digest(base) != config_digest(build_config(overrides=["gait.swing_time=0.4"]))
    assert config_digest(base) != config_digest(build_config(overrides=["bus.robot=other"]))


def test_a_process_takes_the_served_configuration_with_its_own_way_onto_the_bus():
    from phasmid.shared.settings.run_config import join

    run = build_config(overrides=["run.seed=7", "time.mode=lockstep"])
    local = build_config(overrides=['bus.connect=["tcp/10.0.0.1:7447"]'])
    got = join(local, _served(run), explicit=False)
    assert got.run.seed == 7 and got.time.mode == "lockstep"
    assert got.bus.connect == ["tcp/10.0.0.1:7447"]
    assert join(local, None, explicit=True) is local  # nothing served: its own


@pytest.mark.parametrize("case", ["other digest", "other version", "other expected digest", "nothing served"])
def test_a_process_that_is_not_the_runs_is_refused_in_one_line_naming_both(case):
    import msgspec

    from phasmid.shared.settings.run_config import ConfigMismatch, config_digest, join

    run = build_config(overrides=["run.seed=7"])
    served = _served(run)
    local, kw = run, {"explicit": True}
    if case == "other digest":
        local = build_config(overrides=["run.seed=8"])
        both = (served.digest, config_digest(local))
    elif case == "other version":
        served = msgspec.structs.replace(served, version="0.0.1")
        both = ("0.0.1", served.digest)
    elif case == "other expected digest":
        kw = {"explicit": False, "expect": "0123456789abcdef"}
        both = (served.digest, "0123456789abcdef")
    else:
        served, kw = None, {"explicit": False, "expect": "0123456789abcdef"}
        both = ("0123456789abcdef",)
    with pytest.raises(ConfigMismatch) as e:
        join(local, served, who="legs-motor", **kw)
    text = str(e.value)
    assert "\n" not in text and text.startswith("legs-motor: ")
    for part in both:
        assert part in text


def test_the_environment_names_the_router_only_where_no_launcher_gave_the_bus(monkeypatch):
    import argparse

    from phasmid.shared.runtime.process_args import add_config_arguments, config_from_args

    monkeypatch.setenv("PHASMID_ROUTER", "tcp/10.9.9.9:7447")
    p = argparse.ArgumentParser()
    add_config_arguments(p)
    assert config_from_args(p.parse_args([])).bus.connect == ["tcp/10.9.9.9:7447"]
    assert config_from_args(p.parse_args(["--router", "tcp/127.0.0.1:1"])).bus.connect == ["tcp/127.0.0.1:1"]
    child = p.parse_args(["--bus-json", '{"connect": ["tcp/127.0.0.1:2"]}'])
    assert config_from_args(child).bus.connect == ["tcp/127.0.0.1:2"]
    router = p.parse_args(["--config-json", config_to_json(build_config(overrides=['bus.connect=["tcp/127.0.0.1:3"]']))])
    assert config_from_args(router).bus.connect == ["tcp/127.0.0.1:3"]
