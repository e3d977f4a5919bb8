"""``phasmid up``: launch the run's processes (or one host's share of a deployment), wait for them,
supervise them and stop them cleanly; ``phasmid router``: the zenoh router alone."""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

import msgspec
import zenoh

from phasmid.shared.recording.segments import base_path, segment_pattern
from phasmid.shared.schema.keys import Keys
from phasmid.shared.settings.config import Config
from phasmid.shared.settings.deployment import DeploymentError, load_deployment, role, role_nodes
from phasmid.shared.settings.run_config import FETCH_ROUTER_WITHIN, ConfigMismatch, fetch, join

from ..options import add_deployment_argument, command, install_stop, names, run_dir
from ..orchestration.headless import clock_processes
from ..orchestration.launcher import Launcher, LaunchLog, recorder_first, tail
from ..orchestration.services import VIEW_PORT, default_up, specs
from .layout import SHIPPED as LAYOUT_FILE

OWNER_GONE_AFTER = 5.0  # s without the token: a brief loss of the router is not the end of the run


def register(sub: Any) -> None:
    """The ``up`` and ``router`` commands and their options."""
    up = command(sub, "up", cmd_up, "launch the services, wait for them, stop them cleanly",
                 owns_run=lambda a: not a.no_router, time_mode="realtime")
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
    up.add_argument("--ros2", action="store_true", help="also the ros2 node: the robot in ROS 2 on this bus "
                    "(rmw_zenoh's format; --set ros2.domain=N; docs/ros2.md)")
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

    r = command(sub, "router", cmd_router, "run the zenoh router")
    r.add_argument("--listen", action="append", metavar="ENDPOINT")


def cmd_up(cfg: Config, a: argparse.Namespace) -> int:
    """Launch, wait, supervise, stop; the exit status."""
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
    nodes = names(a.services) if a.services else default_up()
    if a.no_record and "recorder" in nodes:
        nodes.remove("recorder")
    if a.view and "view" not in nodes:
        nodes.append("view")
    if a.ros2 and "ros2" not in nodes:
        nodes.append("ros2")
    folder = run_dir(a.run_dir, a.out)
    out = a.out or str(folder / "run.mcap")  # then run.001.mcap, …: a restarted recorder writes the next
    try:
        service_specs = specs(nodes, out, view_port=a.view_port, deployment=deployment, split_legs=a.split_legs)
    except ValueError as e:
        print(f"phasmid up: {e}", file=sys.stderr)
        return 2
    if a.listen:  # the router listens there, and this host's services meet it there
        cfg = msgspec.structs.replace(cfg, bus=msgspec.structs.replace(cfg.bus, connect=list(a.listen)))
    stop = install_stop()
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
        cfg = recorder_first(cfg, nodes)
    launcher = Launcher(cfg, folder, router_zenoh_config=getattr(a, "router_zenoh_config", ""))
    try:
        if not a.no_router and not launcher.start_router():
            return 1
        if found is None:
            launcher.serve_config()
        if not launcher.start(service_specs, timeout=a.timeout):
            print("phasmid up: not every service came up; stopping", file=sys.stderr)
            return 1
        print(launcher.status_table(), flush=True)
        recording = segment_pattern(base_path(out)) if "recorder" in nodes else "(off)"
        if "view" in nodes:
            print(f"view: open ws://127.0.0.1:{a.view_port} in Foxglove (Open connection > Foxglove WebSocket); "
                  f"layout: {LAYOUT_FILE}", flush=True)
        print(f"{cfg.time.mode} on {', '.join(cfg.bus.connect)}; recording to {recording};"
              " Ctrl-C stops", flush=True)
        with LaunchLog(cfg) as log:
            owner = OwnerWatch(log.session, cfg) if found is not None and log.session else None
            finished = clock_processes(service_specs) if cfg.time.max_ticks and "sim" in nodes else None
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
        """Whether the owner's token has been missing for longer than ``OWNER_GONE_AFTER``."""
        now = time.monotonic()
        if now - self.last_asked >= 1.0:
            self.last_asked = now
            if any(r.ok is not None for r in self.session.liveliness().get(self.key, timeout=0.5)):
                self.last_seen = time.monotonic()
        return time.monotonic() - self.last_seen > OWNER_GONE_AFTER


def cmd_router(cfg: Config, a: argparse.Namespace) -> int:
    """The zenoh router in this process, serving the configured bus."""
    from ..orchestration import router

    argv = ["--config-json", msgspec.json.encode(cfg).decode()]
    for ep in a.listen or []:
        argv += ["--listen", ep]
    return router.main(argv)
