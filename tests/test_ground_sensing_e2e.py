"""The ground-sensing node through real processes: a dataflow that removes the node runs the legs
as a run whose antennae touch nothing (the front legs climb by their reflexes alone), payload for
payload. A run's profile, its accuracy and the report's figure of it: tests/test_terrain_e2e.py
(the stairs)."""

from __future__ import annotations

import pytest
from test_deployments_e2e import per_tick_payloads
from test_walking_e2e import packed_run

pytestmark = pytest.mark.e2e

STEP = ("obstacle", "--duration", "10", "--seed", "5")  # the box's first climb, short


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
