"""``phasmid run EXPERIMENT``: a headless lockstep run, recorded, measured and judged.

Exit code 0 only if every pass criterion of the experiment holds.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

import msgspec

from phasmid.evaluation import metrics as M
from phasmid.evaluation.health import health
from phasmid.evaluation.reader import Recording
from phasmid.shared.model.patterns import PATTERN_NAMES
from phasmid.shared.recording.segments import display_name
from phasmid.shared.schema import dataflow
from phasmid.shared.settings.config import Config
from phasmid.shared.settings.deployment import Deployment, DeploymentError, load_deployment
from phasmid.shared.settings.experiment import Experiment, ExperimentError, list_experiments, load_experiment, with_speed
from phasmid.shared.world import robot as R

from ..options import add_deployment_argument, command, names, run_dir
from ..orchestration.headless import RunFailed, run_headless
from ..orchestration.launcher import ServiceSpec
from ..orchestration.services import default_up, specs


def placed(exp: Experiment, placements: list[str]) -> Experiment:
    """The experiment with objects moved: each placement is ``NAME=BEARING@RANGE``, the bearing in
    degrees from the robot's start heading (counter-clockwise, 180 = behind), the range in metres
    from its start position to the object's centre."""
    r = msgspec.structs.replace
    objects = {o.name: o for o in exp.objects}
    for item in placements:
        try:
            name, where = item.split("=", 1)
            bearing, distance = (float(v) for v in where.split("@", 1))
        except ValueError as e:
            raise ExperimentError(f"placement {item!r} is not NAME=BEARING@RANGE (e.g. target=135@6)") from e
        if name not in objects:
            raise ExperimentError(f"placement {item!r}: the experiment has no object {name!r} ({', '.join(objects)})")
        a = exp.start.yaw + math.radians(bearing)
        x, y = exp.start.position[0] + distance * math.cos(a), exp.start.position[1] + distance * math.sin(a)
        objects[name] = r(objects[name], position=[round(x, 4), round(y, 4), objects[name].position[2]])
    return r(exp, objects=list(objects.values()))


def resolve_experiment(name: str, variant: str | None = None, place: list[str] | None = None,
                       duration: float | None = None, speed: float | None = None) -> Experiment:
    """The experiment as this run runs it, resolved once: its variant applied, its objects placed,
    its duration and walking speed as asked. The configuration serves it to the run's processes."""
    exp = placed(load_experiment(name, variant), place or [])
    if duration is not None:
        exp = msgspec.structs.replace(exp, duration=duration)
    if speed is not None:
        exp = with_speed(exp, speed)
    return msgspec.structs.replace(exp, variants={})


def experiment_config(cfg: Config, exp: Experiment, pattern: str | None, seed: int | None,
                      random_start: bool = False, disable_legs: tuple[int, ...] = ()) -> Config:
    """The run's configuration: the experiment itself, its world and start pose, pattern, lockstep
    experiment source, seed, a leg held out of the gait."""
    r = msgspec.structs.replace
    if random_start:
        cfg = r(cfg, gait=r(cfg.gait, random_start=True))
    if disable_legs:
        cfg = r(cfg, gait=r(cfg.gait, disabled_legs=sorted(disable_legs)))
    sim = r(cfg.sim, world=exp.world, objects=[*cfg.sim.objects, *exp.objects], stairs=[*cfg.sim.stairs, *exp.stairs],
            rough=[*cfg.sim.rough, *exp.rough], start_position=list(exp.start.position), start_yaw=exp.start.yaw)
    sources = {"experiment", "braitenberg"} if exp.kind == "braitenberg" else {"experiment"}
    control = r(cfg.control, default_pattern=pattern or exp.pattern,
                lockstep_sources=sorted({*cfg.control.lockstep_sources, *sources}))
    run = r(cfg.run, seed=cfg.run.seed if seed is None else seed, name=exp.name)
    return r(cfg, sim=sim, control=control, run=run, experiment=exp)


def experiment_nodes(exp: Experiment, extra: tuple[str, ...] = ()) -> list[str]:
    """The nodes of an experiment run: the walking robot and the recorder (every node the dataflow
    starts always), the experiment runner, for the Braitenberg experiment the vehicle, and the
    ``extra`` nodes asked for (``--ros2``)."""
    return [*default_up(), *(["braitenberg"] if exp.kind == "braitenberg" else []), "experiment", *extra]


def experiment_services(exp: Experiment, split_legs: bool = False, deployment: Deployment | None = None,
                        extra: tuple[str, ...] = ()) -> list[ServiceSpec]:
    """The processes of an experiment run, packed as the deployment says."""
    return specs(experiment_nodes(exp, extra), deployment=deployment, split_legs=split_legs)


# What a run's own host always runs: the run ends with the sim, is judged from the recording, and
# its experiment runner sends the schedule.
RUN_OWNER_NODES = ("sim", "recorder", "experiment")


def only_here(services: list[ServiceSpec], names: list[str] | None) -> list[ServiceSpec]:
    """The run's processes to start on this host (``--services``; the others join from elsewhere):
    the ones named, and those that host the sim, the recorder or the experiment."""
    if names is None:
        return services
    known = {s.name for s in services}
    unknown = [n for n in names if n not in known]
    if unknown:
        raise ExperimentError(f"--services: {', '.join(unknown)} not among this run's processes ({', '.join(known)})")
    return [s for s in services if s.name in names or s.name.rsplit("-", 1)[0] in names
            or any(dataflow.active().parse_instance(n)[0].name in RUN_OWNER_NODES for n in s.nodes)]


def print_metrics(metrics: dict[str, Any], rows: list[dict[str, Any]], ok: bool) -> None:
    width = max([24, *(len(r["metric"]) for r in rows)])  # the longer terrain metric names keep the columns
    print(f"{'criterion':<{width}} {'value':>12}  {'bound':<16} verdict")
    for r in rows:
        v = r["value"]
        shown = f"{v:.4g}" if isinstance(v, int | float) else "missing"
        print(f"{r['metric']:<{width}} {shown:>12}  {r['bound']:<16} {'pass' if r['pass'] else 'FAIL'}")
    print(f"verdict: {'PASS' if ok else 'FAIL'}")


def unstable_without(lost: tuple[int, ...]) -> str:
    """Why the legs left after losing ``lost`` cannot stand (statically), or "" when they can."""
    from phasmid.shared.world.statics import STABLE_MARGIN, standing_margin_without

    margin = standing_margin_without(set(lost))
    if margin >= STABLE_MARGIN:
        return ""
    where = "outside" if margin < 0 else f"only {margin * 100:.1f} cm inside"
    return (f"the body's centre of mass stands {where} the remaining feet (at least {STABLE_MARGIN * 100:.0f} cm "
            "are needed for a statically stable stance)")


def run_experiment(cfg: Config, name: str, *, variant: str | None = None, pattern: str | None = None,
                   seed: int | None = None, out: str | None = None, run_dir: Path,
                   disable_legs: tuple[int, ...] = (), duration: float | None = None, speed: float | None = None,
                   random_start: bool = False, split_legs: bool = False, place: list[str] | None = None,
                   services: list[str] | None = None, listen: list[str] | None = None,
                   deployment: str | None = None, extra: tuple[str, ...] = ()) -> int:
    """Run, record, measure, judge. Returns the exit code.

    ``services`` limits the processes started here (the others join the run's router, on
    ``listen``, from other hosts, and take the run's configuration from it); ``deployment``
    packs the nodes into processes (default: one per layer)."""
    try:
        exp = resolve_experiment(name, variant, place, duration, speed)
        packing = load_deployment(deployment)
        procs = only_here(experiment_services(exp, split_legs, packing, extra), services)  # a bad name fails now
    except (ExperimentError, DeploymentError) as e:
        print(f"phasmid run: {e}", file=sys.stderr)
        return 2
    if disable_legs and (why := unstable_without(disable_legs)):
        print(f"phasmid run: --disable-leg {','.join(map(str, disable_legs))}: {why}", file=sys.stderr)
        return 2
    cfg = experiment_config(cfg, exp, pattern, seed, random_start, disable_legs)
    ticks = round(exp.duration / cfg.time.control_dt)
    print(f"phasmid run {exp.name}: {exp.description} ({exp.duration:g} s, pattern {cfg.control.default_pattern}, "
          f"seed {cfg.run.seed}, deployment {packing.name}) -> {run_dir}", flush=True)
    try:
        ran = run_headless(cfg, run_dir, procs, ticks, out=Path(out) if out else None, listen=listen)
    except RunFailed as e:
        print(f"phasmid run: {e}", file=sys.stderr)
        return 1
    segments, wall = ran.segments, ran.wall
    path = display_name(segments)
    with Recording(segments) as rec:
        metrics = M.compute(rec)
        metrics["real_time_factor"] = health(rec).get("real_time_factor", 0.0)  # as phasmid eval computes it
    ok, rows = M.judge(metrics, exp.criteria)
    result = {"experiment": exp.name, "pattern": cfg.control.default_pattern, "seed": cfg.run.seed,
              "deployment": packing.name, "pass": ok,
              "criteria": rows, "metrics": metrics, "recording": str(path), "wall_s": wall,
              "ticks": ran.ticks, "stopped_by": ran.stopped_by.name if ran.stopped_by else None}
    (run_dir / "metrics.json").write_text(json.dumps(result, indent=2) + "\n")
    print_metrics(metrics, rows, ok)
    print(f"real-time factor {metrics['real_time_factor']:.2f} (the sim's count from its first closed tick; "
          f"{wall:.1f} s wall from all services up to the end); recording {path}; metrics {run_dir / 'metrics.json'}")
    if ran.stopped_by is not None:
        print(f"phasmid run: stopped by {ran.stopped_by.name} after {ran.ticks} of {ticks} ticks: the verdict is of "
              f"what ran", file=sys.stderr)
        return ran.exit_code
    return 0 if ok else 1


def list_command() -> int:
    for name in list_experiments():
        exp = load_experiment(name)
        variants = f" (variants: {', '.join(exp.variants)})" if exp.variants else ""
        print(f"{name:<14} {exp.description}{variants}")
    return 0


def register(sub: Any) -> None:
    """The ``run`` command and its options."""
    rn = command(sub, "run", cmd_run, "run an experiment headless in lockstep, record, measure, judge",
                 owns_run=lambda a: True, named_bus_joins=True)
    rn.add_argument("experiment", nargs="?", help="experiment name (phasmid run --list) or file")
    rn.add_argument("--list", action="store_true", help="list the experiments")
    rn.add_argument("--variant", help="a variant of the experiment")
    rn.add_argument("--pattern", choices=PATTERN_NAMES)
    rn.add_argument("--seed", type=int)
    rn.add_argument("--out", help="the recording X.mcap (default <run-dir>/run.mcap); the run's logs and metrics.json "
                    "go to the folder X beside it unless --run-dir says otherwise")
    rn.add_argument("--run-dir", help="folder for logs, recording and metrics.json (default runs/<time>)")
    rn.add_argument("--disable-leg", type=R.leg_list, metavar="LEGS", help="hold these legs lifted: 2, or 0,5 (any set "
                    "that leaves a statically stable stance)")
    rn.add_argument("--duration", type=float, help="override the experiment's duration (s)")
    rn.add_argument("--speed", type=float, help="walking speed of every command, 0.1 to 1 (default: the schedule's)")
    rn.add_argument("--random-start", action="store_true", help="each foot at a random (seeded) stroke position first")
    rn.add_argument("--place", action="append", default=[], metavar="NAME=BEARING@RANGE",
                    help="move an object of the experiment: bearing (deg from the start heading) and range (m)")
    rn.add_argument("--services", help="the run's processes to start here (sim, recorder and experiment always "
                    "are); the others join from other hosts: phasmid up --no-router --router ENDPOINT --services …")
    rn.add_argument("--listen", action="append", metavar="ENDPOINT",
                    help="the run's own router listens here (default a free 127.0.0.1 port), e.g. tcp/10.0.0.1:7447")
    rn.add_argument("--split-legs", action="store_true", help="legs-local and legs-motor as one node per leg (six "
                    "processes each, or six nodes each in the process the deployment packs them into)")
    add_deployment_argument(rn)
    rn.add_argument("--ros2", action="store_true", help="also the ros2 node: the robot in ROS 2 on the run's bus "
                    "(rmw_zenoh's format; --set ros2.domain=N; docs/ros2.md)")


def cmd_run(cfg: Config, a: argparse.Namespace) -> int:
    """``phasmid run``: list the experiments, or run one."""
    if a.list:
        return list_command()
    if not a.experiment:
        print("phasmid run: name an experiment (phasmid run --list shows them)", file=sys.stderr)
        return 2
    return run_experiment(cfg, a.experiment, variant=a.variant, pattern=a.pattern, seed=a.seed, out=a.out,
                          run_dir=run_dir(a.run_dir, a.out), disable_legs=a.disable_leg or (), duration=a.duration,
                          speed=a.speed, random_start=a.random_start, split_legs=a.split_legs, place=a.place,
                          services=names(a.services) if a.services else None, listen=a.listen,
                          deployment=a.deployment, extra=("ros2",) if a.ros2 else ())
