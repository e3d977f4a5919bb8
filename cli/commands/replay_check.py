"""``phasmid replay --check RECORDING --service NAME``: one layer against a recording, byte for byte.

The service runs as a real process on a private router with the recording's configuration
(from its ``run`` metadata; the configuration digest must be the recorded one). Its status says
which keys it consumes with which lag and which it publishes (``shared/runtime/lockstep.py``). This
harness then plays the lockstep sim and every other layer: it publishes the recorded inputs
tick by tick, waits for the service's outputs of the ticks those inputs allow, and compares
each output with the recorded payload. The first difference is named by tick, key and field
(``$.q[1]: recorded 0.123 got 0.124``). Only lockstep recordings can be checked: a realtime
run's inputs depend on timing.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import msgspec
import zenoh
from mcap.reader import make_reader

from phasmid.shared.runtime.bundle import Unpacker
from phasmid.shared.runtime.bundle import carriers as carriers_of
from phasmid.shared.runtime.bus import open_session
from phasmid.shared.schema import dataflow
from phasmid.shared.schema.keys import Keys
from phasmid.shared.settings.config import ConfigError, build_config, config_from_json
from phasmid.shared.settings.deployment import Process
from phasmid.shared.settings.run_config import config_digest

from ..orchestration.headless import own_bus
from ..orchestration.launcher import Launcher
from ..orchestration.services import spec as spec_of

OUTPUT_WITHIN = 20.0  # s for the service's outputs of one tick before the check gives up
STATUS_WITHIN = 10.0  # s for the service's status (its lockstep inputs and outputs)
RESEND_AFTER = 0.5  # s without the outputs of a tick before its inputs are sent again (receivers drop copies)


class CheckError(Exception):
    """The recording cannot be checked (not lockstep, no configuration, the service does not come up)."""


@dataclass
class Difference:
    """The first output that is not the recorded one."""

    tick: int
    key: str
    field: str
    recorded: str
    got: str

    def describe(self) -> str:
        return f"tick {self.tick}, {self.key}: {self.field}: recorded {self.recorded}, got {self.got}"


def first_difference(recorded: Any, got: Any, path: str = "$") -> tuple[str, str, str] | None:
    """(JSON path, recorded value, produced value) of the first place two decoded messages differ."""
    if isinstance(recorded, dict) and isinstance(got, dict):
        for k in list(recorded) + [k for k in got if k not in recorded]:
            if k not in got or k not in recorded:
                return f"{path}.{k}", json.dumps(recorded.get(k, "(absent)")), json.dumps(got.get(k, "(absent)"))
            found = first_difference(recorded[k], got[k], f"{path}.{k}")
            if found:
                return found
        return None
    if isinstance(recorded, list) and isinstance(got, list):
        for i, (a, b) in enumerate(zip(recorded, got, strict=False)):
            found = first_difference(a, b, f"{path}[{i}]")
            if found:
                return found
        if len(recorded) != len(got):
            return f"{path} (length)", str(len(recorded)), str(len(got))
        return None
    if recorded != got or type(recorded) is not type(got):
        return path, json.dumps(recorded), json.dumps(got)
    return None


def compare(tick: int, key: str, recorded: bytes, got: bytes) -> Difference | None:
    """None when the payloads are byte-identical, else where they differ."""
    if recorded == got:
        return None
    try:
        found = first_difference(json.loads(recorded), json.loads(got))
    except json.JSONDecodeError:
        found = None
    if found is None:
        return Difference(tick, key, "$ (bytes)", repr(recorded[:60]), repr(got[:60]))
    return Difference(tick, key, *found)


@dataclass
class RecordedRun:
    """The recording's run metadata: its configuration, digest and version."""

    config_json: str
    digest: str
    version: str


def read_run(files: list[Path]) -> RecordedRun:
    """The ``run`` metadata of the first segment that has it."""
    for path in files:
        with open(path, "rb") as f:
            for md in make_reader(f).iter_metadata():
                if md.name == "run" and md.metadata.get("config"):
                    return RecordedRun(md.metadata["config"], md.metadata.get("config_digest", ""),
                                       md.metadata.get("version", ""))
    raise CheckError("the recording has no run configuration (metadata 'run'); it cannot be replayed")


def read_payloads(files: list[Path], keys: list[str]) -> dict[str, dict[int, bytes]]:
    """The recorded payloads of these keys by tick (the first copy of each tick)."""
    by_key: dict[str, dict[int, bytes]] = {k: {} for k in keys}
    decoder = msgspec.json.Decoder(dict)
    for path in files:
        with open(path, "rb") as f:
            for _schema, channel, message in make_reader(f).iter_messages(topics=keys, log_time_order=False):
                tick = decoder.decode(message.data).get("tick")
                if isinstance(tick, int):
                    by_key[channel.topic].setdefault(tick, message.data)
    return by_key


class OutputCollector:
    """The first payload of each (key, tick) the service publishes."""

    def __init__(self, session: zenoh.Session, keys: list[str], unpacker: Unpacker) -> None:
        self.got: dict[str, dict[int, bytes]] = {k: {} for k in keys}
        self._decoder = msgspec.json.Decoder(dict)
        self._unpacker = unpacker
        # the outputs as samples of their own and inside the service's bundles (shared/runtime/bundle.py)
        carriers = sorted({c for k in keys for c in carriers_of(unpacker.keys, k)})
        self._subs = [session.declare_subscriber(k, self._on) for k in [*keys, *carriers]]

    def _on(self, sample: zenoh.Sample) -> None:
        for key, data in self._unpacker.expand(str(sample.key_expr), sample.payload.to_bytes(),
                                lambda *_bad: None):  # what the service sends wrong shows as a difference
            if key not in self.got:
                continue
            try:
                tick = self._decoder.decode(data).get("tick")
            except Exception:  # any payload: malformed or nested too deeply
                continue
            if isinstance(tick, int):
                self.got[key].setdefault(tick, data)

    def has(self, tick: int) -> bool:
        return all(tick in by_tick for by_tick in self.got.values())


def _status(session: zenoh.Session, key: str, within: float) -> dict[str, Any]:
    deadline = time.monotonic() + within
    while time.monotonic() < deadline:
        for reply in session.get(key, timeout=1.0):
            if reply.ok is not None:
                body = json.loads(reply.ok.payload.to_string())
                if body.get("lockstep", {}).get("outputs"):
                    return body
        time.sleep(0.2)
    raise CheckError(f"the service did not answer {key} with its lockstep inputs and outputs")


def check(files: list[Path], service: str, run_dir: Path, service_args: list[str] | None = None,
          out: Callable[[str], None] = print, dataflow_file: str | None = None) -> Difference | None:
    """Run the check; the first difference, or None when every output is the recorded one.
    ``dataflow_file``: the layer comes from this dataflow instead of the recording's (a node of
    your own, fed the inputs a recorded run gave the one it replaces)."""
    rec = read_run(files)
    try:
        cfg = config_from_json(rec.config_json)
    except ConfigError as e:
        raise CheckError(f"the recording's configuration is not valid here: {e}") from e
    if cfg.time.mode != "lockstep":
        raise CheckError("the recording is of a realtime run; only lockstep runs replay tick for tick")
    if rec.digest and config_digest(cfg) != rec.digest:
        raise CheckError(f"the recorded configuration gives digest {config_digest(cfg)} here, the recording says "
                         f"{rec.digest} (recorded with phasmid {rec.version or '?'})")
    if dataflow_file:
        try:
            cfg = build_config(base=msgspec.to_builtins(cfg), overrides=["dataflow=" + json.dumps(dataflow_file)])
        except ConfigError as e:
            raise CheckError(str(e)) from e
    df = dataflow.from_spec(cfg.dataflow)
    if problems := df.check():
        raise CheckError(problems[0])
    dataflow.use(df)
    layers = [n.name for n in df.nodes if not n.clock and not n.own_loop]
    nodes = [n.strip() for n in service.split(",") if n.strip()]
    try:
        bad = [n for n in nodes if df.parse_instance(n)[0].name not in layers]
    except KeyError:
        bad = nodes
    if not nodes or bad:
        raise CheckError(f"--service must name layers between the sim and the recorder (several, comma-separated: "
                         f"one process hosting them), of {', '.join(layers)}; got {service!r}")
    cfg = own_bus(cfg)
    name = nodes[0] if len(nodes) == 1 else "checked"
    spec = spec_of(Process(name, tuple(nodes)))
    launcher = Launcher(cfg, run_dir, out=out)
    try:
        if not launcher.start_router():
            raise CheckError("the private router did not start")
        launcher.serve_config()
        if not launcher.start([dataclasses.replace(spec, args=[*spec.args, *(service_args or [])])], timeout=180.0):
            raise CheckError(f"{service} did not come up")
        with open_session(cfg.bus) as session:
            flow = _status(session, launcher.keys.status(name), STATUS_WITHIN)["lockstep"]
            keys = [i["key"] for i in flow["inputs"]] + list(flow["outputs"])
            return _feed_and_compare(session, flow, read_payloads(files, keys), service, out,
                                     Unpacker(Keys(cfg.bus.robot), cfg.bus.max_payload))
    finally:
        launcher.shutdown()


def _feed_and_compare(session: zenoh.Session, flow: dict[str, Any], by_key: dict[str, dict[int, bytes]],
                      service: str, out: Callable[[str], None], unpacker: Unpacker) -> Difference | None:
    inputs = [(i["key"], i["lag"]) for i in flow["inputs"]]
    outputs = list(flow["outputs"])
    for key in [k for k, _ in inputs] + outputs:
        if not by_key.get(key):
            raise CheckError(f"the recording has no channel {key} ({service} {'consumes' if key not in outputs else 'publishes'} it)")
    if not inputs or not outputs:
        raise CheckError(f"{service} reports no lockstep inputs or outputs: nothing to feed or compare")
    ticks = sorted(set.intersection(*(set(by_key[k]) for k in outputs)))
    if not ticks:
        raise CheckError(f"the recording has no tick in which every output of {service} was recorded")
    min_lag = min(lag for _, lag in inputs)
    collector = OutputCollector(session, outputs, unpacker)
    # blocking puts, and only once the service's subscriptions are known here: a sample sent
    # before would be lost, and the service would wait for it for ever
    pubs = {k: session.declare_publisher(k, congestion_control=zenoh.CongestionControl.BLOCK) for k, _ in inputs}
    deadline = time.monotonic() + STATUS_WITHIN
    while not all(p.matching_status.matching for p in pubs.values()):
        if time.monotonic() > deadline:
            raise CheckError(f"{service} does not subscribe to all its declared inputs")
        time.sleep(0.01)
    out(f"checking {service}: {len(inputs)} inputs, {len(outputs)} outputs over {len(ticks)} recorded ticks")
    last = ticks[-1] if ticks else -1
    fed = -1
    compared = 0
    for tick in ticks:
        # feed every input tick the outputs of `tick` need: input tick tick - lag, for every lag
        while fed < max(tick - min_lag, 0):  # at least tick 0: a participant starts when its first input arrives
            fed += 1
            for key, _lag in inputs:
                data = by_key[key].get(fed)
                if data is not None:
                    pubs[key].put(data)
        deadline = time.monotonic() + OUTPUT_WITHIN
        resend_at = time.monotonic() + RESEND_AFTER
        while not collector.has(tick):
            if time.monotonic() > resend_at:  # as a lockstep participant would: the last inputs again
                for key, _lag in inputs:
                    if (data := by_key[key].get(fed)) is not None:
                        pubs[key].put(data)
                resend_at = time.monotonic() + RESEND_AFTER
            if time.monotonic() > deadline:
                missing = [k for k in outputs if tick not in collector.got[k]]
                raise CheckError(f"{service} published nothing for tick {tick} on {', '.join(missing)} "
                                 f"within {OUTPUT_WITHIN:.0f} s (an input of the recording missing at that tick?)")
            time.sleep(0.0005)
        for key in outputs:
            diff = compare(tick, key, by_key[key][tick], collector.got[key][tick])
            if diff is not None:
                return diff
            compared += 1
        if tick % 100 == 0 or tick == last:
            out(f"  tick {tick} of {last}: identical so far ({compared} outputs)")
    if not compared:
        raise CheckError("no output was compared")
    return None


def main_check(files: list[Path], service: str, run_dir: Path, service_args: list[str],
               dataflow_file: str | None = None) -> int:
    """``phasmid replay --check``: exit 0 identical, 1 a difference (named), 2 not checkable."""
    try:
        diff = check(files, service, run_dir, service_args, out=lambda s: print(s, file=sys.stderr, flush=True),
                     dataflow_file=dataflow_file)
    except CheckError as e:
        print(f"phasmid replay --check: {e}", file=sys.stderr)
        return 2
    if diff is not None:
        print(f"DIFFERS at {diff.describe()}")
        return 1
    print(f"identical: every output of {service} is the recorded one, byte for byte")
    return 0
