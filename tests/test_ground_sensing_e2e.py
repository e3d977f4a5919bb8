"""The ground-sensing node through real processes: a run records its profile and the report shows
it against the ground met; a dataflow that removes the node runs the legs as a run whose antennae
touch nothing (the front legs climb by their reflexes alone), payload for payload."""

from __future__ import annotations

import pytest
from test_deployments_e2e import per_tick_payloads
from test_eval_e2e import phasmid_eval
from test_walking_e2e import packed_run

pytestmark = pytest.mark.e2e

STEP = ("obstacle", "--duration", "14", "--seed", "5")  # the 12 cm box's first climb, short


def test_without_the_ground_node_the_legs_do_what_they_do_with_antennae_that_touch_nothing(tmp_path):
    blind = tmp_path / "blind.toml"
    blind.write_text('extends = "phasmid"\nremove = ["ground"]\n')
    _rc, removed, out = packed_run(tmp_path / "removed", *STEP, "--dataflow", str(blind))
    assert removed, out
    _rc, numb, out = packed_run(tmp_path / "numb", *STEP, "--set", "sim.antennae.enabled=false")
    assert numb, out
    a, b = per_tick_payloads(tmp_path / "removed" / "obstacle"), per_tick_payloads(tmp_path / "numb" / "obstacle")
    assert not any(k.endswith("ground/profile") for k in a)  # no node, no channel
    assert any(k.endswith("ground/profile") for k in b)
    legs = [k for k in a if "/legs/" in k]
    assert len(legs) == 18 and all(a[k] == b[k] for k in legs)  # behaviours, commands, spikes: the same
    sensing = {k for k in numb["metrics"] if k.startswith("ground_profile")}
    walked = {k: v for k, v in numb["metrics"].items() if k not in sensing and k != "real_time_factor"}
    assert sensing and walked == {k: v for k, v in removed["metrics"].items() if k != "real_time_factor"}


def test_a_run_s_profile_is_recorded_and_matches_the_ground_it_met(tmp_path):
    _rc, result, out = packed_run(tmp_path, *STEP)
    assert result, out
    mt = result["metrics"]
    assert mt["ground_profile_confident_share"] > 0.5
    assert mt["ground_profile_error_median"] < 0.02 and mt["ground_profile_steps_missed"] < 0.05
    r = phasmid_eval(result["recording"], "--out", str(tmp_path / "eval"))
    assert r.returncode == 0, r.stdout + r.stderr
    assert "The ground ahead as the ground-sensing node reported it" in (tmp_path / "eval" / "report.html").read_text()
