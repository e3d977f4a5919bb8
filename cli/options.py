"""What several commands share: their common options, a run's identity and folder, the dataflow
a command checks before it starts anything."""

from __future__ import annotations

import argparse
import secrets
import signal
import sys
import threading
from datetime import datetime
from pathlib import Path
from typing import Any

from phasmid.shared.recording.segments import SegmentError, base_path, group, resolve
from phasmid.shared.runtime.process_args import add_config_arguments
from phasmid.shared.schema import dataflow
from phasmid.shared.settings.config import Config, ConfigError
from phasmid.shared.settings.deployment import shipped


def command(sub: Any, name: str, func: Any, help: str, *, config: bool = True, **defaults: Any) -> argparse.ArgumentParser:
    """A subcommand ``name`` running ``func(cfg, args)``; with ``config`` it takes the run
    configuration's options (``--config``, ``--set``, ``--router``, …) and gets the built
    configuration, else ``None``. ``defaults`` tell cli/main.py how to build it (``owns_run``,
    ``time_mode``, ``named_bus_joins``)."""
    p = sub.add_parser(name, help=help)
    if config:
        add_config_arguments(p)
    p.set_defaults(func=func, needs_config=config, **defaults)
    return p


def add_deployment_argument(p: argparse.ArgumentParser) -> None:
    """``--deployment NAME|FILE``: which nodes share a process, which processes run on which host."""
    p.add_argument("--deployment", metavar="NAME|FILE", help=f"how the nodes are packed into processes: "
                   f"{' or '.join(shipped())} (default layers: one process per layer) or a deployment file")


def new_run_id() -> str:
    """A run's identity: when it started, and a random part for two runs started in one second."""
    return f"{datetime.now().strftime('%Y%m%d-%H%M%S')}-{secrets.token_hex(3)}"


def new_run_dir(base: str | None, runs: Path = Path("runs")) -> Path:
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


def run_dir(folder: str | None, out: str | None) -> Path:
    """A run's folder (logs, metrics.json): ``--run-dir``; else, with ``--out DIR/NAME.mcap``, the
    folder DIR/NAME beside the recording, so a run's results stay together; else runs/<time>."""
    if folder or not out:
        return new_run_dir(folder)
    beside = base_path(Path(out)).with_suffix("")
    beside.mkdir(parents=True, exist_ok=True)
    return beside


def install_stop() -> threading.Event:
    """An event set by SIGINT, SIGTERM or SIGHUP: the command's cue to stop cleanly."""
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, lambda *_: stop.set())
    return stop


def names(text: str) -> list[str]:
    """``a, b,c`` -> ``["a", "b", "c"]``."""
    return [n.strip() for n in text.split(",") if n.strip()]


def sets_bus(a: argparse.Namespace) -> bool:
    """Whether ``--set`` overrides name the bus to use."""
    return any(o.startswith("bus.connect=") for o in a.overrides)


def recording_files(recordings: list[str], command: str) -> list[Path] | None:
    """The files of the recordings named on a command line (a file, a run folder, a base with its
    segments), in order, or None after saying why not."""
    try:
        return [p for f in recordings for p in resolve(f)]
    except SegmentError as e:
        print(f"phasmid {command}: {e}", file=sys.stderr)
        return None


def one_recording(recordings: list[str], command: str) -> str | list[Path] | None:
    """The one recording named on a command line (segment files of one base are one), or None
    after saying why not."""
    grouped = group(recordings)
    if len(grouped) != 1:
        print(f"phasmid {command}: give one recording (a file, a run folder or the segment files of one run)",
              file=sys.stderr)
        return None
    return grouped[0] if len(grouped[0]) > 1 else str(grouped[0][0])


def film_config(a: argparse.Namespace, command: str) -> Config | None:
    """The configuration of ``--set`` overrides (``render.*``: the film), or None after saying why not."""
    from phasmid.shared.settings.config import build_config

    try:
        return build_config(overrides=a.film_settings)
    except ConfigError as e:
        print(f"phasmid {command}: {e}", file=sys.stderr)
        return None


def use_dataflow(spec: dataflow.DataflowSpec | None) -> str | None:
    """Check the run's dataflow and make it this process's; what is wrong with it (the first
    problem, one line naming the file and the node), or None."""
    df = dataflow.from_spec(spec)
    problems = df.check()
    if problems:
        return problems[0] + (f" (and {len(problems) - 1} more)" if len(problems) > 1 else "")
    dataflow.use(df)
    return None


def check_dataflow_file(path: str | None) -> str | None:
    """Load, check and use the dataflow of a file (None: phasmid's own) for a command that builds
    no run configuration; what is wrong with it, or None."""
    try:
        spec = dataflow.load(Path(path).resolve()) if path else None
    except dataflow.DataflowError as e:
        return str(e)
    return use_dataflow(spec)
