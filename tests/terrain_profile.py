"""The terrain and lost-legs profile (``make terrain``): every case of the body on uneven ground,
each a real ``phasmid run`` (packed, lockstep) as a case of ``phasmid sweep``, judged against its
bounds, as one table.

* terrain: ``stairs``, ``step_down``, ``ramp`` and ``rough`` with both patterns, the 12 cm box
  (``obstacle --variant high``) with both, and the 14 cm one (``tall``) with Cruse: each by its
  experiment's own criteria, and roll and pitch within ±15°: on the ramp the pitch relative to
  its slope (``pitch_rel_ground_abs_max``), so the body may follow it; on steps, boxes and rough
  ground the body's own pitch;
* two legs lost, Cruse, 30 s forward: both middle legs (``2,3``) and a diagonal pair (``0,5``):
  at least 1 m, roll and pitch (relative, as above) within ±15°, heading within ±20°;
* five legs, Cruse, 30 s forward: every leg lost in turn, on seeds that no setting was tuned on
  (12-17 by default): at least 1.2 m, lateral drift at most 20 % of the distance, heading within
  ±20°, roll within ±15°, pitch within ±20°.

The terrain and two-legs cases run on seeds 22 and 23 by default, which no setting was tuned on
(the tuning seeds are ``TUNING_SEEDS``); the profile prints the seeds it uses.

Writes ``summary.md`` and ``summary.json`` (and the sweep's own results, one run folder per
case) into ``--out``, and with ``--results`` the JSON there too (``make terrain``:
results/terrain.json, which the docs' terrain figures come from: scripts/figures.py);
a profile started again in the same folder runs only the cases it has no result for. With
``--results``, the cases that were within their bounds in the file's last results and are out of
them now are named as regressions (held-out cases included: a change that moves one out is a
regression even when the tuning cases improve). Exits 1 when a case is outside its bounds.
Long (~60 runs, 20-25 min on two cores): not part of ``make test``, whose
tests/test_terrain_e2e.py runs a few of these cases.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from phasmid.cli.commands.sweep import Case, sweep

BOUND_DEG = 15.0
FIVE_LEGS_PITCH_DEG = 20.0  # a lost leg's side tips the body fore and aft as its neighbours step
TERRAIN = [("stairs", None, "cpg"), ("stairs", None, "cruse"), ("step_down", None, "cpg"), ("step_down", None, "cruse"),
           ("ramp", None, "cpg"), ("ramp", None, "cruse"), ("rough", None, "cpg"), ("rough", None, "cruse"),
           ("obstacle", "high", "cpg"), ("obstacle", "high", "cruse"), ("obstacle", "tall", "cruse")]
TWO_LOST = ("2,3", "0,5")
SLOPES = ("ramp",)  # the pitch judged relative to the ground's slope; on steps and boxes the body's own
# The seeds the tuned constants were tuned on (docs/decisions.md names each constant's): the
# profile judges on others, so a setting that fits its tuning cases and breaks elsewhere shows
# (0-11: the gait, posture and footing constants; 20, 21, 24-27: the ground sensing's, docs/ground.md)
TUNING_SEEDS = (*range(12), 20, 21, 24, 25, 26, 27)
TERRAIN_SEEDS = (22, 23)
FIVE_LEGS_SEEDS = (12, 13, 14, 15, 16, 17)


def _seeds(text: str) -> list[int]:
    return [int(s) for s in text.split(",") if s.strip()]


@dataclass(frozen=True)
class ProfileCase:
    """A run and how it is judged: a list of (what, passed) from its metrics.json."""

    group: str
    case: Case
    judge: Callable[[dict[str, Any]], list[tuple[str, bool]]]


def _tilt(mt: dict[str, Any], relative: bool = True) -> list[tuple[str, bool]]:
    pitch = mt.get("pitch_rel_ground_abs_max", mt["pitch_abs_max"]) if relative else mt["pitch_abs_max"]
    return [(f"roll {mt['roll_abs_max']:.1f}°", mt["roll_abs_max"] <= BOUND_DEG),
            (f"pitch {pitch:.1f}°{' (relative)' if relative else ''}", pitch <= BOUND_DEG)]


def _terrain(result: dict[str, Any]) -> list[tuple[str, bool]]:
    failed = [c["metric"] for c in result.get("criteria", []) if not c["pass"]]
    verdict = ("criteria" if not failed else "failed: " + " ".join(failed), bool(result.get("pass")))
    return [verdict, *_tilt(result["metrics"], relative=result.get("experiment") in SLOPES)]


def _two_lost(result: dict[str, Any]) -> list[tuple[str, bool]]:
    mt = result["metrics"]
    return [(f"{mt['distance']:.2f} m", mt["distance"] >= 1.0), *_tilt(mt),
            (f"heading {mt['heading_change']:+.1f}°", abs(mt["heading_change"]) <= 20)]


def _five_legs(result: dict[str, Any]) -> list[tuple[str, bool]]:
    mt = result["metrics"]
    return [(f"{mt['distance']:.2f} m", mt["distance"] >= 1.2),
            (f"drift {100 * mt['lateral_ratio']:.0f} %", mt["lateral_ratio"] <= 0.2),
            (f"heading {mt['heading_change']:+.1f}°", abs(mt["heading_change"]) <= 20),
            (f"roll {mt['roll_abs_max']:.1f}°", mt["roll_abs_max"] <= BOUND_DEG),
            (f"pitch {mt['pitch_abs_max']:.1f}°", mt["pitch_abs_max"] <= FIVE_LEGS_PITCH_DEG)]


def profile_cases(seeds: list[int], sets: tuple[str, ...] = (), terrain_seeds: list[int] | None = None
                  ) -> list[ProfileCase]:
    """Every case of the profile, in a fixed order; ``sets``: configuration changes for all;
    ``terrain_seeds``: the terrain and two-legs cases' seeds (None: the run's default seed)."""
    on: list[int | None] = list(terrain_seeds) if terrain_seeds else [None]
    out = [ProfileCase("terrain", Case(e, v, p, s, sets=sets), _terrain) for s in on for e, v, p in TERRAIN]
    out += [ProfileCase("two legs lost", Case("forward", None, "cruse", s, sets=(f"gait.disabled_legs=[{legs}]", *sets)),
                        _two_lost) for s in on for legs in TWO_LOST]
    out += [ProfileCase("five legs", Case("forward", None, "cruse", s, (f"gait.disabled_legs=[{leg}]", *sets)), _five_legs)
            for s in seeds for leg in range(6)]
    return out


def judged(pc: ProfileCase, folder: Path) -> tuple[bool, list[tuple[str, bool]]]:
    """Whether the case is within its bounds, and its checks (what was measured, within its
    bound); a run without metrics fails."""
    metrics = folder / "runs" / pc.case.id / "metrics.json"
    if not metrics.exists():
        return False, [("no result (see its run.log)", False)]
    checks = pc.judge(json.loads(metrics.read_text()))
    return all(ok for _w, ok in checks), checks


def summary(verdicts: list[tuple[ProfileCase, bool, list[tuple[str, bool]]]], five_seeds: list[int],
            sets: tuple[str, ...], terrain_seeds: list[int] | None = None) -> dict[str, Any]:
    """The profile as data: every case with its seed and checks (what, within its bound)."""
    from phasmid.shared.settings.config import build_config

    default_seed = build_config().run.seed
    cases = [{"group": pc.group, "case": pc.case.id, "experiment": pc.case.experiment, "variant": pc.case.variant,
              "pattern": pc.case.pattern, "seed": default_seed if pc.case.seed is None else pc.case.seed,
              "checks": checks, "passed": ok} for pc, ok, checks in verdicts]
    groups: dict[str, dict[str, int]] = {}
    for c in cases:  # per group ("five_legs"): how many within, of how many
        g = groups.setdefault(c["group"].replace(" ", "_"), {"within": 0, "count": 0})
        g["within"] += c["passed"]
        g["count"] += 1
    return {"bound_deg": BOUND_DEG, "five_legs_seeds": five_seeds, "terrain_seeds": terrain_seeds or [default_seed],
            "sets": list(sets), "within": sum(c["passed"] for c in cases), "count": len(cases), "groups": groups,
            "cases": cases}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="runs/terrain", help="profile folder (the same folder resumes)")
    ap.add_argument("--seeds", default=",".join(map(str, FIVE_LEGS_SEEDS)), help="the five-legs seeds")
    ap.add_argument("--terrain-seeds", default=",".join(map(str, TERRAIN_SEEDS)),
                    help="the terrain and two-legs cases' seeds")
    ap.add_argument("--workers", type=int, default=2, help="runs at once")
    ap.add_argument("--only", choices=("terrain", "two", "five"), help="one group of cases")
    ap.add_argument("--match", help="only the cases whose id matches this regular expression")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a setting for every run (repeatable)")
    ap.add_argument("--results", help="also write summary.json here (make terrain: results/terrain.json)")
    a = ap.parse_args(argv)
    folder = Path(a.out)
    five, terrain = _seeds(a.seeds), _seeds(a.terrain_seeds)
    print(f"seeds: terrain and two legs lost {terrain}, five legs {five} (no setting was tuned on these: "
          f"tuning seeds {list(TUNING_SEEDS)})", flush=True)
    pcs = profile_cases(five, tuple(a.set), terrain)
    if a.only:
        pcs = [pc for pc in pcs if pc.group.startswith(a.only)]
    if a.match:
        pcs = [pc for pc in pcs if re.search(a.match, pc.case.id)]
    sweep([pc.case for pc in pcs], folder, a.workers, None)
    verdicts = [(pc, *judged(pc, folder)) for pc in pcs]
    lines = ["| group | case | within bounds | measured |", "|---|---|---|---|"]
    lines += [f"| {pc.group} | {pc.case.id} | {'yes' if ok else 'NO'} | "
              f"{', '.join(w if good else f'**{w}**' for w, good in checks)} |" for pc, ok, checks in verdicts]
    passed = sum(ok for _pc, ok, _w in verdicts)
    groups = dict.fromkeys(pc.group for pc in pcs)
    tally = [f"{g}: {sum(ok for pc, ok, _w in verdicts if pc.group == g)}/{sum(pc.group == g for pc in pcs)}" for g in groups]
    text = "\n".join([f"# terrain profile: {passed}/{len(pcs)} within bounds ({'; '.join(tally)})", "", *lines, ""])
    if a.results and Path(a.results).exists():  # the last results: a case within its bounds then and out now regressed
        before = {c["case"]: c["passed"] for c in json.loads(Path(a.results).read_text()).get("cases", [])}
        regressed = [pc.case.id for pc, ok, _w in verdicts if before.get(pc.case.id) and not ok]
        text += (f"\nregressions against {a.results}: {', '.join(regressed)}\n" if regressed
                 else f"\nno case within its bounds in {a.results} is out of them now\n")
    (folder / "summary.md").write_text(text)
    body = summary(verdicts, five, tuple(a.set), terrain)
    for path in [folder / "summary.json", *([Path(a.results)] if a.results else [])]:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(body, indent=2, ensure_ascii=False) + "\n")
    print(text)
    return 0 if passed == len(pcs) else 1


if __name__ == "__main__":
    sys.exit(main())
