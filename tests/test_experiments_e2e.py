"""The paper's walking experiments 1-4 as one-command runs, with the CPG tripod and with Cruse;
CPG Local drifting; switching patterns mid-run."""

from __future__ import annotations

import subprocess
import sys

import pytest
from test_walking_e2e import packed_run

from phasmid.evaluation.reader import Recording

pytestmark = pytest.mark.e2e


@pytest.mark.parametrize("experiment, pattern", [
    ("circle", "cpg"), ("zigzag", "cpg"), ("obstacle", "cpg"), ("circle", "cruse"), ("obstacle", "cruse"),
])  # forward with cpg: test_walking_e2e; forward with cruse: test_coordination_e2e
def test_experiment_passes_its_criteria(tmp_path, experiment, pattern):
    rc, result, out = packed_run(tmp_path, experiment, "--pattern", pattern)
    assert rc == 0, out
    assert result["pass"] and result["pattern"] == pattern
    assert all(row["pass"] for row in result["criteria"])
    print(f"{experiment}/{pattern}: real-time factor {result['metrics']['real_time_factor']:.2f}")


def test_a_run_that_misses_its_criteria_exits_nonzero(tmp_path):
    exp = tmp_path / "short.toml"
    exp.write_text('name = "short"\nduration = 3.0\n[[schedule]]\nat = 0.5\ncommand = { direction = "left", turn = 0.5 }\n'
                   '[criteria]\nturns = { min = 1.0 }\nbody_contact_ticks = { max = 0 }\n')
    rc, result, out = packed_run(tmp_path, str(exp))
    assert rc == 1 and not result["pass"], out
    assert [row["pass"] for row in result["criteria"]] == [False, True]
    assert "FAIL" in out


def test_cpg_local_drifts_out_of_sync_while_cpg_stays_locked(tmp_path):
    _rc, local, _out_l = packed_run(tmp_path, "forward_long", "--pattern", "cpg-local")
    _rc, cpg, out_c = packed_run(tmp_path / "cpg", "forward_long", "--pattern", "cpg")
    lw, cw = local["metrics"]["tripod_sync_windows"], cpg["metrics"]["tripod_sync_windows"]
    assert min(cw) > 0.9, out_c  # the tripod re-synchronises every half cycle
    # CPG Local starts as a tripod and drifts out of it: each leg alternates on its own sensed
    # reflections, no leg hears another, so nothing pulls the phases back. Measured over 10 s
    # windows (make paper, seeds 0/1/2): first 0.61/0.57/0.70, mean 0.45/0.40/0.57, seed 0's lowest
    # 0.25; it wanders back part-way at times (a chance alignment, not a lock).
    assert min(lw[1:]) < lw[0] - 0.2, f"cpg-local synchrony per 10 s: {lw} (no drift from its start)"
    assert min(lw) < min(cw) - 0.3, f"cpg-local synchrony per 10 s: {lw}, cpg: {cw}"
    assert sum(lw) / len(lw) < min(cw) - 0.15, f"cpg-local synchrony per 10 s: {lw}, cpg: {cw}"


def test_switching_patterns_mid_run_keeps_the_robot_walking(tmp_path):
    rc, result, out = packed_run(tmp_path, "switching")
    assert rc == 0, out
    with Recording(result["recording"]) as rec:
        timeline = []
        for _s, st, _ in rec.messages("patterns/state"):
            if not timeline or timeline[-1] != st.active:
                timeline.append(st.active)
            assert st.walking or st.stamp < 0.6
    assert timeline == [None, "cpg", "cruse", "cpg"]


def test_run_lists_the_experiments():
    r = subprocess.run([sys.executable, "-m", "phasmid.cli.main", "run", "--list"], capture_output=True, text=True,
                       timeout=60)
    for name in ("forward", "circle", "zigzag", "obstacle"):
        assert name in r.stdout
