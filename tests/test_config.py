"""Configuration: defaults, TOML file, overrides, validation."""

from __future__ import annotations

import pytest

from phasmid.shared.config import Config, ConfigError, build_config, config_from_json, config_to_json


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
