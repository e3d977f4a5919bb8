"""``phasmid sweep``: the cases it makes, its results table, and a real sweep on a local Dask
cluster that resumes without redoing finished runs."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from phasmid.cli.commands.sweep import Case, cases, expand_sets, write_results


def test_cases_are_every_combination_in_a_fixed_order():
    cs = cases("obstacle", ["high", "near"], ["cpg", "cruse"], ["0", "1"], ["gait.swing_time=0.4,0.5"], [], [])
    assert len(cs) == 16 and len({c.id for c in cs}) == 16
    assert cs[0] == Case("obstacle", "high", "cpg", 0, ("gait.swing_time=0.4",))
    assert "--variant" in cs[0].argv(__import__("pathlib").Path("/tmp/x"))


def test_a_list_value_stays_one_value_of_a_swept_key():
    assert expand_sets(["sim.start_position=[0,1],[2,3]"]) == [["sim.start_position=[0,1]"], ["sim.start_position=[2,3]"]]
    with pytest.raises(ValueError):
        expand_sets(["no_equals_sign"])


def test_results_table_and_summary_count_the_passes(tmp_path):
    rows = [{"case": f"c{i}", "experiment": "forward", "variant": "", "pattern": "cruse", "seed": i, "set": "",
             "place": "", "rc": 0 if i else 1, "pass": bool(i), "wall_s": 1.0, "distance": 1.0 + i} for i in range(3)]
    write_results(tmp_path, rows)
    assert len(json.loads((tmp_path / "results.json").read_text())) == 3
    assert (tmp_path / "results.csv").read_text().count("\n") == 4
    assert "2/3 runs pass" in (tmp_path / "summary.html").read_text()


@pytest.mark.e2e
def test_sweep_runs_isolated_runs_on_dask_and_resumes(tmp_path):
    def sweep(seeds: str) -> subprocess.CompletedProcess:
        cmd = [sys.executable, "-m", "phasmid.cli.main", "sweep", "forward", "--seeds", seeds, "--workers", "2",
               "--run-args", "--duration 2 --set sim.camera.enabled=false", "--out", str(tmp_path)]
        return subprocess.run(cmd, capture_output=True, text=True, timeout=600)

    first = sweep("0")  # as if a sweep of seeds 0 and 1 had been stopped after its first run
    assert first.returncode == 0, first.stdout + first.stderr
    r = sweep("0,1")
    assert r.returncode == 0 and "1 done before, 1 to run" in r.stdout, r.stdout + r.stderr
    rows = json.loads((tmp_path / "results.json").read_text())
    assert sorted(row["seed"] for row in rows) == [0, 1] and all(row["rc"] in (0, 1) for row in rows)
    assert all((tmp_path / "runs" / row["case"] / "metrics.json").exists() for row in rows)


def test_the_terrain_profile_has_every_acceptance_case_and_judges_each_by_its_bounds(tmp_path):
    from terrain_profile import judged, profile_cases  # tests/terrain_profile.py (make terrain)

    pcs = profile_cases([12, 13], terrain_seeds=[20, 21])
    assert [sum(pc.group == g for pc in pcs) for g in ("terrain", "two legs lost", "five legs")] == [22, 4, 12]
    assert {pc.case.seed for pc in pcs if pc.group != "five legs"} == {20, 21}  # held out: no setting tuned on them
    five = next(pc for pc in pcs if pc.group == "five legs")
    assert five.case.seed == 12 and five.case.sets == ("gait.disabled_legs=[0]",)
    assert judged(five, tmp_path) == (False, [("no result (see its run.log)", False)])
    run = tmp_path / "runs" / five.case.id
    run.mkdir(parents=True)
    metrics = {"distance": 1.5, "lateral_ratio": 0.25, "heading_change": 3.0, "roll_abs_max": 4.0, "pitch_abs_max": 6.0}
    (run / "metrics.json").write_text(json.dumps({"metrics": metrics}))
    ok, checks = judged(five, tmp_path)
    assert not ok and ("drift 25 %", False) in checks and ("1.50 m", True) in checks  # the bound it misses
    (run / "metrics.json").write_text(json.dumps({"metrics": {**metrics, "lateral_ratio": 0.1}}))
    assert judged(five, tmp_path)[0]
    (run / "metrics.json").write_text(json.dumps({"metrics": {**metrics, "lateral_ratio": 0.1, "pitch_abs_max": 21.0}}))
    assert judged(five, tmp_path) == (False, [("1.50 m", True), ("drift 10 %", True), ("heading +3.0°", True),
                                              ("roll 4.0°", True), ("pitch 21.0°", False)])
