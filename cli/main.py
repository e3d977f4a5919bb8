"""The ``phasmid`` command line (docs/README.md lists the commands; README.md shows them in use)."""

from __future__ import annotations

import argparse
import os
import secrets
import signal
import sys
import threading
import time
from datetime import datetime
from pathlib import Path

import msgspec
import zenoh

from phasmid.shared.model.patterns import PATTERN_NAMES
from phasmid.shared.recording.segments import SegmentError, base_path, group, resolve, segment_pattern
from phasmid.shared.runtime.process_args import add_config_arguments, add_dataflow_argument, config_from_args, has_own_config
from phasmid.shared.schema import dataflow
from phasmid.shared.schema import messages as m
from phasmid.shared.schema.keys import Keys
from phasmid.shared.settings.config import DEFAULT_ROUTER, Config, ConfigError
from phasmid.shared.settings.deployment import DeploymentError, load_deployment, role, role_nodes, shipped
from phasmid.shared.settings.run_config import FETCH_ROUTER_WITHIN, ConfigMismatch, fetch, join, phasmid_version
from phasmid.shared.world import robot as R

from . import bus_tools
from .headless import clock_processes
from .launcher import Launcher, LaunchLog, recorder_first, tail
from .layout import SHIPPED as LAYOUT_FILE
from .layout import main_layout
from .services import VIEW_PORT, default_up, specs


def new_run_id() -> str:
    """A run's identity: when it started, and a random part for two runs started in one second."""
    return f"{datetime.now().strftime('%Y%m%d-%H%M%S')}-{secrets.token_hex(3)}"


def _new_run_dir(base: str | None, runs: Path = Path("runs")) -> Path:
    """``base``, or a new folder under ``runs`` named by the time, made here: a second run started
    in the same second gets the name with ``-2`` (and so on) instead of sharing the folder (its
    logs and metrics.json would overwrite the first's)."""
    if base:
        return Path(base)
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    runs.mkdir(parents=True, exist_ok=True)
    n = 1
    while True:
        folder = runs / (stamp if n == 1 else f"{stamp}-{n}")
        try:
            folder.mkdir()  # atomic: of two runs racing for a name, one gets it
            return folder
        except FileExistsError:
            n += 1


def _run_dir(run_dir: str | None, out: str | None) -> Path:
    """A run's folder (logs, metrics.json): ``--run-dir``; else, with ``--out DIR/NAME.mcap``, the
    folder DIR/NAME beside the recording, so a run's results stay together; else runs/<time>."""
    if run_dir or not out:
        return _new_run_dir(run_dir)
    folder = base_path(Path(out)).with_suffix("")
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def _install_stop() -> threading.Event:
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, lambda *_: stop.set())
    return stop


def _names(text: str) -> list[str]:
    return [n.strip() for n in text.split(",") if n.strip()]


def cmd_up(cfg: Config, a: argparse.Namespace) -> int:
    try:
        deployment = load_deployment(a.deployment)
        if a.role:  # one host's share of a deployment: its processes' nodes, and whether it runs the router
            if a.services:
                print("phasmid up: give --role or --services, not both", file=sys.stderr)
                return 2
            r = role(deployment, a.role)
            # the experiment runner needs an experiment: only `phasmid run` starts it
            a.services = ",".join(n for n in role_nodes(deployment, r) if n != "experiment")
            a.no_router = a.no_router or not r.router
    except DeploymentError as e:
        print(f"phasmid up: {e}", file=sys.stderr)
        return 2
    names = _names(a.services) if a.services else default_up()
    if a.no_record and "recorder" in names:
        names.remove("recorder")
    if a.view and "view" not in names:
        names.append("view")
    run_dir = _run_dir(a.run_dir, a.out)
    out = a.out or str(run_dir / "run.mcap")  # then run.001.mcap, …: a restarted recorder writes the next
    try:
        service_specs = specs(names, out, view_port=a.view_port, deployment=deployment, split_legs=a.split_legs)
    except ValueError as e:
        print(f"phasmid up: {e}", file=sys.stderr)
        return 2
    if a.listen:  # the router listens there, and this host's services meet it there
        cfg = msgspec.structs.replace(cfg, bus=msgspec.structs.replace(cfg.bus, connect=list(a.listen)))
    stop = _install_stop()
    found = None
    if a.no_router:  # join the run this router serves, or own one if it serves none
        try:
            found = fetch(cfg.bus, FETCH_ROUTER_WITHIN)
            cfg = join(cfg, found, explicit=a.own_config, who="phasmid up")
        except ConfigMismatch as e:
            print(e, file=sys.stderr)
            return 2
        print(f"joining the run of {found.owner} (configuration {found.digest})" if found else
              f"no run configuration is served on {', '.join(cfg.bus.connect)}: this launcher serves its own",
              flush=True)
    if found is None:  # this launcher owns the run's configuration
        cfg = recorder_first(cfg, names)
    launcher = Launcher(cfg, run_dir, router_zenoh_config=getattr(a, "router_zenoh_config", ""))
    try:
        if not a.no_router and not launcher.start_router():
            return 1
        if found is None:
            launcher.serve_config()
        if not launcher.start(service_specs, timeout=a.timeout):
            print("phasmid up: not every service came up; stopping", file=sys.stderr)
            return 1
        print(launcher.status_table(), flush=True)
        recording = segment_pattern(base_path(out)) if "recorder" in names else "(off)"
        if "view" in names:
            print(f"view: open ws://127.0.0.1:{a.view_port} in Foxglove (Open connection > Foxglove WebSocket); "
                  f"layout: {LAYOUT_FILE}", flush=True)
        print(f"{cfg.time.mode} on {', '.join(cfg.bus.connect)}; recording to {recording};"
              " Ctrl-C stops", flush=True)
        with LaunchLog(cfg) as log:
            owner = OwnerWatch(log.session, cfg) if found is not None and log.session else None
            finished = clock_processes(service_specs) if cfg.time.max_ticks and "sim" in names else None
            reason = launcher.wait(lambda: stop.is_set() or (owner is not None and owner.gone()), finished=finished,
                                   restarts=a.restarts, on_restart=log.restart, on_hung=log.hung)
        if reason == "stopped" and not stop.is_set():
            print(f"phasmid up: the run's owner {found.owner if found else ''} has left; stopping", flush=True)
        if reason not in ("stopped", "finished"):
            print(f"phasmid up: {reason}; end of its log:", file=sys.stderr)
            name = reason.split()[0]
            child = next(c for c in launcher.children if c.spec.name == name)
            print(tail(child.log_path), file=sys.stderr)
    finally:
        launcher.shutdown()
    for c in launcher.children:
        if c.spec.name == "recorder":
            print(tail(c.log_path, 60))
    return 0


class OwnerWatch:
    """Whether the launcher that owns a joined run is still on the bus (its ``run/owner`` token).

    Asked at most once a second; the owner counts as gone only after ``OWNER_GONE_AFTER`` s
    without its token, so a router restart does not end the joined launchers."""

    def __init__(self, session: zenoh.Session, cfg: Config) -> None:
        self.session = session
        self.key = Keys(cfg.bus.robot).run_owner
        self.last_seen = time.monotonic()
        self.last_asked = 0.0

    def gone(self) -> bool:
        now = time.monotonic()
        if now - self.last_asked >= 1.0:
            self.last_asked = now
            if any(r.ok is not None for r in self.session.liveliness().get(self.key, timeout=0.5)):
                self.last_seen = time.monotonic()
        return time.monotonic() - self.last_seen > OWNER_GONE_AFTER


OWNER_GONE_AFTER = 5.0  # s without the token: a brief loss of the router is not the end of the run


def cmd_router(cfg: Config, a: argparse.Namespace) -> int:
    from . import router

    argv = ["--config-json", msgspec.json.encode(cfg).decode()]
    for ep in a.listen or []:
        argv += ["--listen", ep]
    return router.main(argv)


def cmd_cmd(cfg: Config, a: argparse.Namespace) -> int:
    try:
        command = m.ControlCommand(direction=a.direction, pattern=a.pattern, speed=a.speed, turn=a.turn, hold=a.hold)
        command = msgspec.convert(msgspec.to_builtins(command), m.ControlCommand)  # validates ranges
    except msgspec.ValidationError as e:
        print(f"phasmid cmd: {e}", file=sys.stderr)
        return 2
    return bus_tools.cmd(cfg, command, a.source)


def cmd_recover(cfg: Config, a: argparse.Namespace) -> int:
    from phasmid.shared.recording.recover import RecoverError, recover

    try:  # every argument is part of one recording: files, a run folder, a base with segments
        srcs = [p for f in a.files for p in resolve(f)]
    except SegmentError as e:
        print(f"phasmid recover: {e}", file=sys.stderr)
        return 1
    if a.output:
        dst = Path(a.output)
    elif len(a.files) == 1 and Path(a.files[0]).is_file():
        dst = srcs[0].with_suffix(".recovered.mcap")
    else:  # several segments into one file beside them: runs/x/run.recovered.mcap
        dst = base_path(srcs[0]).with_suffix(".recovered.mcap")
    try:
        res = recover(srcs, dst)
    except (OSError, RecoverError) as e:
        print(f"phasmid recover: {e}", file=sys.stderr)
        return 1
    print(f"recovered {res.messages} messages from {len(srcs)} file(s) in {res.channels} channels ({res.metadata} metadata, "
          f"{res.attachments} attachments) into {dst}" + (f"; the tail was cut: {res.stopped_by}" if res.stopped_by else ""))
    return 0


def cmd_secure(_cfg: None, a: argparse.Namespace) -> int:
    from .security import ROLES, init

    folder = Path(a.folder)
    try:
        made = init(folder, a.address or ["127.0.0.1"], days=a.days)
    except (RuntimeError, OSError) as e:
        print(f"phasmid secure: {e}", file=sys.stderr)
        return 1
    print(f"wrote an authority, the router's certificate ({', '.join(a.address or ['127.0.0.1'])}) and one per role "
          f"({', '.join(ROLES)}) with their zenoh files to {folder}:\n"
          f"  phasmid up --secure {folder}                                  # the robot\n"
          f"  phasmid cmd forward --router tls/127.0.0.1:7447 --zenoh-config {made.role('operator')}\n"
          f"  phasmid echo sim/pose --router tls/127.0.0.1:7447 --zenoh-config {made.role('viewer')}")
    return 0


def cmd_replay(cfg: Config, a: argparse.Namespace) -> int:
    from .bus_tools import full_key
    from .replay import main_replay

    try:
        files = [p for f in a.recording for p in resolve(f)]
    except SegmentError as e:
        print(f"phasmid replay: {e}", file=sys.stderr)
        return 1
    if a.check:
        import shlex
        import tempfile

        from .replay_check import main_check

        if not a.service:
            print("phasmid replay --check: name the layer to check with --service (e.g. legs-motor)", file=sys.stderr)
            return 2
        run_dir = Path(a.run_dir) if a.run_dir else Path(tempfile.mkdtemp(prefix="phasmid-check-"))
        return main_check(files, a.service, run_dir, shlex.split(a.service_args),
                          str(Path(a.dataflow).resolve()) if a.dataflow else None)
    keyexpr = full_key(Keys(cfg.bus.robot), a.topics) if a.topics else None
    # a bus of its own unless one was named (--router, $PHASMID_ROUTER, --set bus.connect=...)
    named = bool(a.router or os.environ.get("PHASMID_ROUTER") or _sets_bus(a))
    if a.listen and named:
        print("phasmid replay: --listen is for a bus of its own; leave out --router", file=sys.stderr)
        return 2
    return main_replay(cfg, files, a.rate, a.loop, keyexpr, own_bus=not named, listen=a.listen)


def _sets_bus(a: argparse.Namespace) -> bool:
    """Whether ``--set`` overrides name the bus to use."""
    return any(o.startswith("bus.connect=") for o in a.overrides)


def cmd_run(cfg: Config, a: argparse.Namespace) -> int:
    from .run import list_command, run_experiment

    if a.list:
        return list_command()
    if not a.experiment:
        print("phasmid run: name an experiment (phasmid run --list shows them)", file=sys.stderr)
        return 2
    return run_experiment(cfg, a.experiment, variant=a.variant, pattern=a.pattern, seed=a.seed, out=a.out,
                          run_dir=_run_dir(a.run_dir, a.out), disable_legs=a.disable_leg or (), duration=a.duration,
                          speed=a.speed, random_start=a.random_start, split_legs=a.split_legs, place=a.place,
                          services=_names(a.services) if a.services else None, listen=a.listen,
                          deployment=a.deployment)


def cmd_sweep(cfg: Config | None, a: argparse.Namespace) -> int:
    import shlex

    from .sweep import SWEEP_DEPLOYMENT, cases, split_list, sweep

    places = [p.strip() for p in (a.places or "").split(";") if p.strip()]
    run_args = shlex.split(a.run_args)
    if a.dataflow:  # every run of the sweep with it, checked once here first
        if (why := _check_dataflow_file(a.dataflow)) is not None:
            print(f"phasmid sweep: {why}", file=sys.stderr)
            return 2
        run_args += ["--dataflow", str(Path(a.dataflow).resolve())]
    try:
        todo = cases(a.experiment, split_list(a.variants), split_list(a.patterns), split_list(a.seeds), a.sweep_sets,
                     places, run_args, split_list(a.speeds), a.deployment or SWEEP_DEPLOYMENT)
    except ValueError as e:
        print(f"phasmid sweep: {e}", file=sys.stderr)
        return 2
    folder = Path(a.out) if a.out else Path("runs") / f"sweep-{Path(a.experiment).stem}-{datetime.now():%Y%m%d-%H%M%S}"
    rows = sweep(todo, folder, a.workers, a.scheduler, out=lambda s: print(s, flush=True))
    passed = sum(r["pass"] for r in rows)
    print(f"phasmid sweep: {passed}/{len(rows)} runs pass; {folder / 'results.csv'}, {folder / 'summary.html'}")
    return 0


def cmd_eval(cfg: Config, a: argparse.Namespace) -> int:
    from .evaluate import evaluate_recordings

    recordings = group(a.recordings)  # segment files of one base are one recording
    first = recordings[0][0]
    base = base_path(first) if len(recordings[0]) > 1 else first
    if a.out:
        out = Path(a.out)
    elif first.is_dir():
        out = first / "eval"
    elif (base.parent / base.stem / "metrics.json").is_file():  # phasmid run --out X.mcap: its folder X beside it
        out = base.parent / base.stem / "eval"
    else:
        out = base.parent / (base.stem + "_eval")
    film = _render_config(a, "eval") if a.video else None
    if a.video and film is None:
        return 2
    return evaluate_recordings([r if len(r) > 1 else r[0] for r in recordings], out, leg=a.leg, film=film)


def _one_recording(recordings: list[str], command: str) -> str | list[Path] | None:
    """The one recording named on a command line (segment files of one base are one), or None
    after saying why not."""
    grouped = group(recordings)
    if len(grouped) != 1:
        print(f"phasmid {command}: give one recording (a file, a run folder or the segment files of one run)",
              file=sys.stderr)
        return None
    return grouped[0] if len(grouped[0]) > 1 else str(grouped[0][0])


def _default_video(recording: str | list[Path]) -> Path:
    """walk.mp4 beside a recording file, or inside a run folder."""
    first = Path(recording if isinstance(recording, str) else recording[0])
    if first.is_dir():
        return first / "walk.mp4"
    base = base_path(first) if isinstance(recording, list) else first
    return base.parent / (base.stem + ".mp4")


def _render_config(a: argparse.Namespace, command: str) -> Config | None:
    """The configuration of ``--set`` overrides (``render.*``: the film), or None after saying why not."""
    from phasmid.shared.settings.config import build_config

    try:
        return build_config(overrides=a.film_settings)
    except ConfigError as e:
        print(f"phasmid {command}: {e}", file=sys.stderr)
        return None


def cmd_render(_cfg: None, a: argparse.Namespace) -> int:
    from .render import main_render, parse_size

    recording = _one_recording(a.recordings, "render")
    cfg = _render_config(a, "render")
    if recording is None or cfg is None:
        return 2
    try:
        size = parse_size(a.size) if a.size else None
    except ValueError as e:
        print(f"phasmid render: {e}", file=sys.stderr)
        return 2
    out = Path(a.out) if a.out else _default_video(recording)
    return main_render(cfg, recording, out, camera=a.camera, size=size, rate=a.rate, start=a.start, duration=a.duration)


def cmd_export(_cfg: None, a: argparse.Namespace) -> int:
    from .export_ros2 import main_export

    recording = _one_recording(a.recordings, "export")
    if recording is None:
        return 2
    return main_export(recording, Path(a.ros2))


def cmd_demo(cfg: Config, a: argparse.Namespace) -> int:
    from .demo import demo

    return demo(cfg, _new_run_dir(a.run_dir), sweep=a.sweep, deployment=a.deployment)


def cmd_topics(cfg: Config, a: argparse.Namespace) -> int:
    """``phasmid topics``: the topic table (or schemas) for the configured robot."""
    from .topics import topics_command

    return topics_command(a.keyexpr, cfg.bus.robot, a.schema)


def add_deployment_argument(p: argparse.ArgumentParser) -> None:
    """``--deployment NAME|FILE``: which nodes share a process, which processes run on which host."""
    p.add_argument("--deployment", metavar="NAME|FILE", help=f"how the nodes are packed into processes: "
                   f"{' or '.join(shipped())} (default layers: one process per layer) or a deployment file")


def build_parser() -> argparse.ArgumentParser:
    """The ``phasmid`` argument parser with every subcommand."""
    p = argparse.ArgumentParser(prog="phasmid", description="phasmid: spiking hexapod locomotion over Zenoh")
    p.add_argument("--version", action="version", version=f"phasmid {phasmid_version()}")
    # not required: a bare `phasmid` prints the help (main) instead of an argparse error
    sub = p.add_subparsers(dest="command", metavar="COMMAND")

    def with_config(sp: argparse.ArgumentParser) -> argparse.ArgumentParser:
        add_config_arguments(sp)
        return sp

    up = with_config(sub.add_parser("up", help="launch the services, wait for them, stop them cleanly"))
    up.add_argument("--services", help="comma-separated nodes (default: those the dataflow starts always: sim, "
                    "legs-local, legs-motor, patterns, control, recorder)")
    up.add_argument("--role", help="start one host's share of a deployment, e.g. sim or brain (its processes; "
                    "a role without the router joins --router)")
    add_deployment_argument(up)
    up.add_argument("--split-legs", action="store_true", help="legs-local and legs-motor as one node per leg")
    up.add_argument("--lockstep", action="store_true", help="lockstep time (default for up: realtime)")
    up.add_argument("--world", help="world file or name")
    up.add_argument("--out", help="the recording X.mcap (X.001.mcap, … after a restart)")
    up.add_argument("--no-record", action="store_true", help="do not start the recorder")
    up.add_argument("--view", action="store_true", help="also serve the live view to Foxglove (phasmid view)")
    up.add_argument("--view-port", type=int, default=VIEW_PORT, help=f"the live view's port (default {VIEW_PORT})")
    up.add_argument("--no-router", action="store_true",
                    help="join a router that is already running (--router ENDPOINT) and the run it serves")
    up.add_argument("--listen", action="append", metavar="ENDPOINT",
                    help="the router listens here and this host's services connect here, e.g. tcp/10.0.0.1:7447 "
                    "(default bus.connect, tcp/127.0.0.1:7447)")
    up.add_argument("--run-dir", help="folder for logs and the recording (default runs/<time>)")
    up.add_argument("--timeout", type=float, default=60.0, help="seconds to wait for liveliness")
    up.add_argument("--restarts", type=int, default=3, help="restart a service that dies up to N times (0: stop all)")
    up.add_argument("--secure", metavar="FOLDER", help="access by role over mutual TLS with the files of phasmid secure "
                    "init FOLDER: the router admits only its authority's certificates, the services run as robot "
                    "(tcp/ endpoints become tls/)")
    up.set_defaults(func=cmd_up)

    r = with_config(sub.add_parser("router", help="run the zenoh router"))
    r.add_argument("--listen", action="append", metavar="ENDPOINT")
    r.set_defaults(func=cmd_router)

    st = with_config(sub.add_parser("status", help="list the live processes"))
    st.set_defaults(func=lambda cfg, a: bus_tools.status(cfg))

    e = with_config(sub.add_parser("echo", help="print the messages on a key expression as JSON lines"))
    e.add_argument("keyexpr", help="e.g. sim/pose, legs/*/command, '**' (relative to phasmid/<robot>/)")
    e.add_argument("--count", type=int, default=0, help="exit after N messages")
    e.add_argument("--timeout", type=float, default=0.0, help="exit after S seconds")
    e.set_defaults(func=lambda cfg, a: bus_tools.echo(cfg, a.keyexpr, a.count, a.timeout))

    c = with_config(sub.add_parser("cmd", help="send a motion command (source cli)"))
    c.add_argument("direction", choices=["forward", "backward", "left", "right", "stop"])
    c.add_argument("--pattern", choices=PATTERN_NAMES)
    c.add_argument("--speed", type=float, default=1.0)
    c.add_argument("--turn", type=float, default=1.0, help="1: turn on the spot; less: an arc")
    c.add_argument("--hold", type=float, help="send once, valid for S seconds (default: repeat until Ctrl-C)")
    c.add_argument("--source", default="cli")
    c.set_defaults(func=cmd_cmd)

    rc = with_config(sub.add_parser("recover", help="repair a recording whose recorder was killed (a file, a run "
                                                   "folder or its segments: one finished file)"))
    rc.add_argument("files", nargs="+", metavar="RECORDING")
    rc.add_argument("-o", "--output")
    rc.set_defaults(func=cmd_recover)

    rp = with_config(sub.add_parser("replay", help="publish a recording on the bus again with its original timing"))
    rp.add_argument("recording", nargs="+", metavar="RECORDING", help="a file, a run folder or its segments")
    rp.add_argument("--rate", type=float, default=1.0, help="speed factor (2: twice as fast)")
    rp.add_argument("--loop", action="store_true", help="start again at the end")
    rp.add_argument("--listen", action="append", metavar="ENDPOINT", help="the endpoint of the replay's own bus "
                    "(default: a free 127.0.0.1 port, printed); --router instead: replay on that bus (refused when it "
                    "serves a run)")
    rp.add_argument("--topics", metavar="KEYEXPR", help="only these keys, e.g. 'sim/**' (relative to phasmid/<robot>/)")
    rp.add_argument("--check", action="store_true", help="instead: feed one service (--service) its recorded inputs "
                    "in lockstep and compare its outputs with the recorded ones, byte for byte")
    rp.add_argument("--service", help="with --check: the layer to check, e.g. legs-motor, legs-local, patterns")
    rp.add_argument("--service-args", default="", help="with --check: extra arguments the service ran with, "
                    "e.g. '--disable-leg 2'")
    rp.add_argument("--run-dir", help="with --check: folder for the service's log (default: a temporary one)")
    rp.set_defaults(func=cmd_replay)

    vw = with_config(sub.add_parser("view", help="a Foxglove WebSocket server showing the running robot live, in 3D"))
    vw.add_argument("--host", default="127.0.0.1", help="address to serve on (0.0.0.0: every interface)")
    vw.add_argument("--port", type=int, default=VIEW_PORT, help=f"port (default {VIEW_PORT})")
    vw.set_defaults(func=cmd_view)

    sc = sub.add_parser("secure", help="make the certificates and zenoh files of access by role (robot, operator, "
                        "viewer) over mutual TLS")
    sc.add_argument("action", choices=["init"])
    sc.add_argument("folder", help="where to write them (then: phasmid up --secure FOLDER)")
    sc.add_argument("--address", action="append", metavar="ADDR",
                    help="an address or host name the router is reached at (repeatable; default 127.0.0.1)")
    sc.add_argument("--days", type=int, default=365, help="how long the certificates are valid")
    sc.set_defaults(func=cmd_secure)

    ly = sub.add_parser("layout", help="the Foxglove layout for a robot (import it in Foxglove)")
    ly.add_argument("--robot", default=None, help="robot id (default: the configuration's, lauron)")
    ly.add_argument("--out", help="write it here instead of printing it")
    ly.set_defaults(func=lambda _cfg, a: main_layout(a.robot or Config().bus.robot, a.out))

    rn = with_config(sub.add_parser("run", help="run an experiment headless in lockstep, record, measure, judge"))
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
    rn.set_defaults(func=cmd_run)

    sw = sub.add_parser("sweep", help="many isolated runs of an experiment as tasks on Dask (a results table)")
    sw.add_argument("experiment")
    sw.add_argument("--variants", help="comma-separated variants ('default': the experiment without one)")
    sw.add_argument("--patterns", help="comma-separated patterns")
    sw.add_argument("--seeds", help="comma-separated seeds")
    sw.add_argument("--speeds", help="comma-separated walking speeds (phasmid run --speed)")
    sw.add_argument("--set", dest="sweep_sets", action="append", default=[], metavar="KEY=V1,V2",
                    help="a configuration value to sweep (repeatable: every combination)")
    sw.add_argument("--places", help="semicolon-separated NAME=BEARING@RANGE placements (phasmid run --place)")
    sw.add_argument("--run-args", default="", help="more phasmid run arguments for every case, e.g. '--speed 0.5'")
    sw.add_argument("--workers", type=int, default=1, help="runs at once on the local cluster")
    sw.add_argument("--scheduler", help="address of an existing Dask scheduler (default: a local cluster)")
    sw.add_argument("--out", help="sweep folder (default runs/sweep-<experiment>-<time>); the same folder resumes")
    sw.add_argument("--deployment", metavar="NAME|FILE", help="how each run packs its nodes into processes "
                    "(default packed; layers: one process per layer)")
    add_dataflow_argument(sw)
    sw.set_defaults(func=cmd_sweep)

    ev = sub.add_parser("eval", help="metrics.json and report.html from a recording; two or more: side by side in "
                        "compare.html (criteria and metrics with their differences, trajectories, gaits)")
    ev.add_argument("recordings", nargs="+", metavar="RECORDING",
                    help="a file (its restart segments X.001.mcap, … follow), a run folder or segment files; several "
                    "recordings: a comparison")
    ev.add_argument("--out", help="folder for the report (default: <folder>/eval; for X.mcap, X/eval when phasmid run "
                    "left its folder X beside it, else X_eval)")
    ev.add_argument("--leg", type=int, default=0, choices=range(6), help="the leg of the joint and spike plots")
    ev.add_argument("--video", action="store_true", help="also film the walk (phasmid render) into walk.mp4 beside "
                    "the report, which shows it")
    ev.add_argument("--set", dest="film_settings", action="append", default=[], metavar="render.KEY=VALUE",
                    help="with --video: a setting of the film, e.g. render.camera=side (repeatable)")
    ev.set_defaults(func=cmd_eval)

    rd = sub.add_parser("render", help="the walk on video: the recorded joints and pose played back into the "
                        "sim's scene, filmed offscreen (MP4 or GIF)")
    rd.add_argument("recordings", nargs="+", metavar="RECORDING", help="a file, a run folder or segment files: one recording")
    rd.add_argument("--out", help="the video, .mp4 or .gif, or one still, .png (default: walk.mp4 in a run folder, X.mp4 beside X.mcap)")
    rd.add_argument("--camera", choices=("chase", "side", "top", "head"),
                    help="chase (behind, default), side, top, or head (the robot's own camera)")
    rd.add_argument("--size", metavar="WxH", help="picture size (default 640x360)")
    rd.add_argument("--rate", type=float, help="frames per second (default 20)")
    rd.add_argument("--start", type=float, default=0.0, help="s into the walk to begin at (default 0)")
    rd.add_argument("--duration", type=float, help="s of walk to film (default: to the end)")
    rd.add_argument("--set", dest="film_settings", action="append", default=[], metavar="render.KEY=VALUE",
                    help="any other setting of the film, e.g. render.shader=default (repeatable; shared/settings/config.py)")
    rd.set_defaults(func=cmd_render)

    ex = sub.add_parser("export", help="a recording for ROS 2 tools: a rosbag2 folder (MCAP, CDR, ROS 2 messages)")
    ex.add_argument("recordings", nargs="+", metavar="RECORDING", help="a file, a run folder or segment files: one recording")
    ex.add_argument("--ros2", required=True, metavar="OUT", help="the rosbag2 folder to write (new, or empty)")
    ex.set_defaults(func=cmd_export)

    tp = with_config(sub.add_parser("topics", help="list the topics: key, message type, schema, publisher"))
    tp.add_argument("keyexpr", nargs="?", help="only the topics this key expression matches, e.g. 'sim/*' or "
                    "phasmid/lauron/sim/pose (relative to phasmid/<robot>/ unless it starts with phasmid/)")
    tp.add_argument("--schema", action="store_true", help="print the JSON Schemas instead (one object, key -> schema)")
    tp.set_defaults(func=cmd_topics)

    cp = sub.add_parser("compose", help="a Docker Compose file for a deployment (compose.yaml is the default's)")
    add_deployment_argument(cp)
    cp.add_argument("--out", help="write it here instead of printing it")
    add_dataflow_argument(cp)
    cp.set_defaults(func=cmd_compose)

    nw = sub.add_parser("new", help="a working start of your own, outside phasmid's package: a node folder (module, "
                        "message, parameters, dataflow file, test) or a commented experiment file")
    nw.add_argument("kind", choices=["node", "experiment"])
    nw.add_argument("name", help="the node's name (lowercase words joined by '-') or the experiment's")
    nw.add_argument("--dir", help="where to write it (a node: ./NAME; an experiment: the current folder)")
    nw.set_defaults(func=lambda _cfg, a: __import__("phasmid.cli.new", fromlist=["main_new"]).main_new(
        a.kind, a.name, a.dir))

    d = with_config(sub.add_parser("demo", help="the main job: run, record and evaluate"))
    d.add_argument("--run-dir")
    d.add_argument("--sweep", action="store_true", help="the foundation demo: stand and sweep the joints")
    add_deployment_argument(d)
    d.set_defaults(func=cmd_demo)
    return p


def cmd_view(cfg: Config, a: argparse.Namespace) -> int:
    """``phasmid view``: the live view beside a running system, the view node in this process (it
    joins the run the bus serves)."""
    from phasmid.shared.runtime.host import host_main

    print(f"layout for Foxglove: {LAYOUT_FILE} (phasmid layout --robot {cfg.bus.robot} writes one for this robot)",
          flush=True)
    argv = ["--nodes", "view", "--name", f"view-{os.getpid()}", "--host", a.host, "--port", str(a.port),
            "--bus-json", msgspec.json.encode(cfg.bus).decode()]  # its own name beside `phasmid up --view`'s
    if a.own_config:  # what this command was told must agree with the run it joins
        argv += [x for o in a.overrides for x in ("--set", o)] + (["--config", a.config] if a.config else [])
    return host_main(argv)


def main(argv: list[str] | None = None) -> int:
    """Run one ``phasmid`` command; the exit status."""
    parser = build_parser()
    a = parser.parse_args(argv)
    if a.command is None:
        parser.print_help()
        return 0
    extra = []
    # a configuration the user asked for, which must agree with a run this process joins
    a.own_config = bool((hasattr(a, "overrides") and has_own_config(a)) or getattr(a, "lockstep", False)
                        or getattr(a, "world", None))
    if a.command in ("eval", "sweep", "layout", "compose", "secure", "render", "export", "new"):
        return a.func(None, a)
    if getattr(a, "secure", None):
        from .security import SecureFolder, as_tls

        secure = SecureFolder(Path(a.secure))
        if why := secure.check():
            print(f"phasmid {a.command}: {why}", file=sys.stderr)
            return 2
        if a.zenoh_config:
            print(f"phasmid {a.command}: give --secure or --zenoh-config, not both", file=sys.stderr)
            return 2
        a.zenoh_config = str(secure.role("robot"))  # the services' identity; the router's is its own
        a.router_zenoh_config = str(secure.router)
        a.router = as_tls(a.router or [DEFAULT_ROUTER])
        a.listen = as_tls(a.listen) if a.listen else None
    if getattr(a, "lockstep", False):
        extra.append("time.mode=lockstep")
    elif a.command == "up":
        extra.append("time.mode=realtime")
    if getattr(a, "world", None):
        extra.append(f"sim.world={a.world}")
    if a.command in ("run", "demo") and a.router:
        extra.append("run.isolated=false")  # --router joins that bus on purpose: no router of its own
    if a.command in ("run", "demo") or (a.command == "up" and not a.no_router):
        extra.append(f"run.id={new_run_id()}")  # a launcher that owns a run names it; a joining one takes its name
    a.overrides = extra + a.overrides
    try:
        cfg = config_from_args(a)
    except ConfigError as e:
        print(f"phasmid: {e}", file=sys.stderr)
        return 2
    if (why := use_dataflow(cfg.dataflow)) is not None:
        print(f"phasmid {a.command}: {why}", file=sys.stderr)
        return 2
    return a.func(cfg, a)


def _check_dataflow_file(path: str | None) -> str | None:
    """Load, check and use the dataflow of a file (None: phasmid's own) for a command that builds
    no run configuration; what is wrong with it, or None."""
    try:
        spec = dataflow.load(Path(path).resolve()) if path else None
    except dataflow.DataflowError as e:
        return str(e)
    return use_dataflow(spec)


def cmd_compose(_cfg: None, a: argparse.Namespace) -> int:
    from .compose import main_compose

    if (why := _check_dataflow_file(a.dataflow)) is not None:
        print(f"phasmid compose: {why}", file=sys.stderr)
        return 2
    return main_compose(a.deployment, a.out)


def use_dataflow(spec: dataflow.DataflowSpec | None) -> str | None:
    """Check the run's dataflow and make it this process's; what is wrong with it (the first
    problem, one line naming the file and the node), or None."""
    df = dataflow.from_spec(spec)
    problems = df.check()
    if problems:
        return problems[0] + (f" (and {len(problems) - 1} more)" if len(problems) > 1 else "")
    dataflow.use(df)
    return None


if __name__ == "__main__":
    sys.exit(main())
