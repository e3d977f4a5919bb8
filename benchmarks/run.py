"""``make bench``: phasmid's performance figures, printed as a table and saved to results.json.

Timings here never decide a test; they are what the README reports. Each figure says what was
run. Run on an idle machine; figures vary about ±10 % between runs.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import itertools
import json
import os
import platform
import statistics
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path

import msgspec

from phasmid.evaluation.reader import Recording as RecordingReader
from phasmid.services.recorder.recording import Recording
from phasmid.shared.runtime.bus import open_session
from phasmid.shared.schema import messages as m
from phasmid.shared.schema.keys import Keys
from phasmid.shared.world import robot as R

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import Bench, wait_exit

RESULTS = Path(__file__).resolve().parent / "results.json"


def clock_rtf(path: Path) -> tuple[float, int]:
    """Real-time factor from the recorded sim/clock: simulated span / receive-time span."""
    with RecordingReader(path) as rec:
        first = last = None
        for _s, msg, t_ns in rec.messages("sim/clock"):
            if first is None:
                first = (msg.stamp, t_ns)
            last = (msg.stamp, t_ns)
    assert first and last
    return (last[0] - first[0]) / ((last[1] - first[1]) / 1e9), rec.channels["sim/clock"].count


def bench_stand_loop(tmp: Path, camera: bool, ticks: int = 3000) -> dict:
    """Lockstep sim (camera on/off) + recorder + a stand-still commander: real-time factor."""
    b = Bench(tmp, f"sim.camera.enabled={'true' if camera else 'false'}")
    try:
        out = tmp / "stand.mcap"
        b.start("recorder", "phasmid.services", "--nodes", "recorder", "--out", str(out))
        b.start("legs-motor", "phasmid.services", "--nodes", "sweep", "--set", "sweep.hold=true")
        time.sleep(1.5)
        sim = b.start("sim", "phasmid.services", "--nodes", "sim", "--set", f"time.max_ticks={ticks}")
        wait_exit(sim, 300)
        time.sleep(0.5)
    finally:
        b.close()
    rtf, n = clock_rtf(out)
    return {"real_time_factor": round(rtf, 2), "ticks": n, "camera": camera}


def bench_latency(tmp: Path, mode: str, n: int = 2000) -> dict:
    """One-way latency per hop between two phasmid processes (half the ping-pong round trip)."""
    b = Bench(tmp, f"bus.mode={mode}")
    try:
        b.start("pong", "benchmarks.pong")
        cfg = b.config()
        keys = Keys(cfg.bus.robot)
        import zenoh

        with open_session(cfg.bus) as s:
            sub = s.declare_subscriber(keys.key("bench/pong"), zenoh.handlers.FifoChannel(16))
            pub = s.declare_publisher(keys.key("bench/ping"))
            payload = msgspec.json.encode(m.LegCommand(tick=1, stamp=0.01, leg=0, q=list(R.STANDING_POSE)))
            deadline = time.monotonic() + 30
            while time.monotonic() < deadline:  # wait for the pong process
                pub.put(payload)
                if sub.try_recv() is not None:
                    break
                time.sleep(0.1)
            while sub.try_recv() is not None:
                pass
            rtts = []
            for _ in range(n):
                t0 = time.perf_counter()
                pub.put(payload)
                sub.recv()
                rtts.append(time.perf_counter() - t0)
            sub.undeclare()
            pub.undeclare()
    finally:
        b.close()
    rtts.sort()
    return {"mode": mode, "one_way_median_us": round(statistics.median(rtts) / 2 * 1e6, 1),
            "one_way_p99_us": round(rtts[int(0.99 * len(rtts))] / 2 * 1e6, 1), "samples": n}


def _recorded_messages(n: int) -> list[tuple[str, bytes]]:
    """``n`` encoded messages of a walking run's mix (clock, joints, contacts, six commands, state per tick)."""
    msgs = []
    for tick in range(n // 10):
        stamp = tick * 0.01
        msgs.append(("sim/clock", m.SimClock(tick=tick, stamp=stamp, physics_dt=0.002, control_dt=0.01, mode="lockstep")))
        msgs.append(("sim/joints", m.JointState(tick=tick, stamp=stamp, position=R.standing_targets(),
                                                velocity=[[0.0] * 4] * 6, effort=[[1.0] * 4] * 6,
                                                target=R.standing_targets(), head=[0.0, 0.0])))
        msgs.append(("sim/contacts", m.FootContacts(tick=tick, stamp=stamp, contact=[True] * 6, force=[70.0] * 6,
                                                    body_contact=False)))
        for i in range(6):
            msgs.append((f"legs/{i}/command", m.LegCommand(tick=tick, stamp=stamp, leg=i, q=list(R.STANDING_POSE))))
        msgs.append(("patterns/state", m.PatternState(tick=tick, stamp=stamp, active="cpg", walking=True,
                                                      patterns={"cpg": m.BehaviourTrace(1, 1, 0.5)})))
    return [(f"phasmid/lauron/{k}", msgspec.json.encode(v)) for k, v in msgs]


def _write(encoded: list[tuple[str, bytes]], compression: str) -> tuple[float, int]:
    """(s of CPU to record ``encoded``, bytes written) with that chunk compression."""
    buf = io.BytesIO()
    rec = Recording(buf, "lauron", compression=compression)
    t0 = time.thread_time()
    for i, (k, data) in enumerate(encoded):
        rec.add(k, data, i)
        if i % 5000 == 0:
            rec.flush()
    rec.finish()
    return time.thread_time() - t0, buf.tell()


def bench_recorder_write(n: int = 60_000) -> dict:
    """Recorder write path in-process: validate + dedupe + MCAP (zstd) per message."""
    encoded = _recorded_messages(n)
    dt, size = _write(encoded, "zstd")
    return {"messages_per_s": round(len(encoded) / dt), "messages": len(encoded), "bytes": size}


def bench_recorder_compression(n: int = 60_000, rounds: int = 3) -> dict:
    """Recorder write path in-process with each chunk compression (recorder.compression), alternated
    round by round in one process: CPU µs per message and bytes per message, ratios to none."""
    encoded = _recorded_messages(n)
    cpu: dict[str, list[float]] = {c: [] for c in ("none", "lz4", "zstd")}
    size: dict[str, int] = {}
    for _ in range(rounds):
        for c in cpu:
            dt, size[c] = _write(encoded, c)
            cpu[c].append(dt)
    us = {c: statistics.median(v) / len(encoded) * 1e6 for c, v in cpu.items()}
    return {"messages": len(encoded), **{f"{c}_us_per_msg": round(us[c], 2) for c in cpu},
            **{f"{c}_bytes_per_msg": round(size[c] / len(encoded), 1) for c in cpu},
            "zstd_cpu_vs_none": round(us["zstd"] / us["none"], 2), "zstd_size_vs_none": round(size["zstd"] / size["none"], 3),
            "lz4_cpu_vs_none": round(us["lz4"] / us["none"], 2), "lz4_size_vs_none": round(size["lz4"] / size["none"], 3)}


def bench_recorder_bus(tmp: Path, n: int = 30_000) -> dict:
    """Recorder through the bus: one publisher process blasts LegCommands, the recorder writes."""
    b = Bench(tmp)
    out = tmp / "blast.mcap"
    try:
        rec = b.start("recorder", "phasmid.services", "--nodes", "recorder", "--out", str(out))
        time.sleep(2.0)
        cfg = b.config()
        keys = Keys(cfg.bus.robot)
        from phasmid.shared.runtime.bus import TypedPublisher

        with open_session(cfg.bus) as s:
            pubs = [TypedPublisher(s, keys.key(f"legs/{i}/command")) for i in range(6)]
            time.sleep(0.5)
            for tick in range(n // 6):
                for i, p in enumerate(pubs):
                    p.put(m.LegCommand(tick=tick, stamp=tick * 0.01, leg=i, q=list(R.STANDING_POSE)))
            time.sleep(0.5)
        rec.terminate()
        wait_exit(rec, 30)
    finally:
        b.close()
    with RecordingReader(out) as r:
        times = [t for _s, _m, t in r.messages(*[f"legs/{i}/command" for i in range(6)])]
    span = (times[-1] - times[0]) / 1e9
    return {"messages_per_s": round(len(times) / span), "recorded": len(times), "sent": n // 6 * 6}


def bench_motor_network(seconds: float = 3.0) -> dict:
    """The whole 6-leg motor network (12 primitives; its LIF neurons counted on the built model), 1 ms steps per second:
    the fast executor and nengo.Simulator on the same built model, same inputs, one run."""
    import numpy as np

    from phasmid.services.legs.motor.executor import FastExecutor, NengoExecutor, build_model
    from phasmid.services.legs.motor.network import describe
    from phasmid.services.legs.motor.params import MotorParams as MotorConfig
    from phasmid.shared.settings.config import GaitConfig

    motor, gait = MotorConfig(), GaitConfig()
    legs = tuple(range(6))
    rng = np.random.default_rng(0)
    inputs = [(rng.uniform(0, 1, 12), rng.integers(0, 2, 12).astype(float), rng.uniform(-1, 1, 6)) for _ in range(400)]

    def measure(make) -> tuple[float, int]:
        mn = describe(legs, motor, gait, seed=1)
        ex = make(mn)
        ex.run(10)
        steps, t0, k = 0, time.perf_counter(), 0
        while time.perf_counter() - t0 < seconds:
            u, inh, sw = inputs[k % len(inputs)]
            mn.u[:], mn.inhibition[:], mn.step_width[:] = u, inh, sw
            ex.run(10)
            ex.take_counts()
            steps += 10
            k += 1
        return steps / (time.perf_counter() - t0), sum(p.population(n).n_neurons for p in mn.primitives
                                                      for n in ("u", "f", "plus", "minus", "lift"))

    fast, neurons = measure(lambda mn: FastExecutor(mn, 0.001, motor.tau_rc, motor.tau_ref, motor.synapse,
                                                    model=build_model(mn, 0.001)))
    ref, _ = measure(lambda mn: NengoExecutor(mn, 0.001))
    return {"neurons": neurons, "fast_steps_per_s": round(fast), "nengo_steps_per_s": round(ref),
            "speedup": round(fast / ref, 1), "fast_real_time_factor": round(fast / 1000, 1),
            "nengo_real_time_factor": round(ref / 1000, 2)}


def bench_ground_sensors(frames: int = 20, reads: int = 300) -> dict:
    """The two ways to sense the ground ahead (docs/ground.md): the antennae's rays per tick, and
    the head camera's depth (its Position picture) per frame; where each sees the ground, from
    the body's centre, standing on flat ground: the camera level (as the Braitenberg vehicle
    needs it) and tilted down to its joint limit."""

    from phasmid.services.sim.simulation import Simulation
    from phasmid.shared.settings.config import build_config
    from phasmid.shared.world import robot as R
    from phasmid.shared.world.antennae import antenna_rays
    from phasmid.shared.world.world import load_world

    cfg = build_config(overrides=["sim.camera.enabled=true"])
    sim = Simulation(cfg, load_world(cfg.sim.world), lambda *_a: None)
    for _ in range(50):
        sim.step()
    t0 = time.perf_counter()
    for _ in range(reads):
        ranges = sim.antenna_ranges().range
    antennae_ms = (time.perf_counter() - t0) / reads * 1e3
    origins, directions, _ = antenna_rays(cfg.sim.antennae)
    touched = [float((o + r * d)[0]) for o, d, r in zip(origins, directions, ranges, strict=True) if r >= 0]
    out: dict = {"antennae_ms_per_tick": round(antennae_ms, 3), "antennae_rays": len(ranges),
                 "antennae_ground_from_m": round(min(touched), 2), "antennae_ground_to_m": round(max(touched), 2)}
    if sim.camera is None:
        return {**out, "camera": "no render device"}
    cam, body_x = sim.camera, float(sim.robot.root_pose().p[0])
    for name, tilt in (("level", 0.0), ("tilted", R.HEAD_LIMITS["head_tilt"][1])):
        sim.apply([None] * R.LEG_COUNT, head=[0.0, tilt])
        for _ in range(100):
            sim.step()
        t0 = time.perf_counter()
        for _ in range(frames):
            sim.scene.scene.update_render()
            cam.camera.take_picture()
            pos = cam.camera.get_picture("Position")
        ms = (time.perf_counter() - t0) / frames * 1e3
        model = cam.camera.get_model_matrix()
        pts = pos[..., :3][pos[..., 3] < 1]
        world = pts @ model[:3, :3].T + model[:3, 3]
        ground = world[world[:, 2] < 0.02, 0] - body_x
        out[f"camera_{name}_ms_per_frame"] = round(ms, 2)
        out[f"camera_{name}_ground_from_m"] = round(float(ground.min()), 2) if len(ground) else None
    return out


def bench_wakeup(n: int = 5000) -> dict:
    """What one cross-process hand-over costs: a pipe ping-pong between two processes on
    different cores, with the launcher's CPU wake-up latency request (cli/orchestration/cpu_latency.py) held
    and not, side by side."""
    import os

    from phasmid.cli.orchestration.cpu_latency import CpuLatencyHold

    def ping_pong() -> tuple[float, float]:
        r1, w1 = os.pipe()
        r2, w2 = os.pipe()
        pid = os.fork()
        if pid == 0:  # the pong side, on the other core
            with contextlib.suppress(OSError):
                os.sched_setaffinity(0, {1})
            for _ in range(n):
                os.read(r1, 1)
                os.write(w2, b"x")
            os._exit(0)
        with contextlib.suppress(OSError):
            os.sched_setaffinity(0, {0})
        c0, t0 = time.process_time(), time.perf_counter()
        for _ in range(n):
            os.write(w1, b"x")
            os.read(r2, 1)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        os.waitpid(pid, 0)
        os.sched_setaffinity(0, set(range(os.cpu_count() or 1)))
        for fd in (r1, w1, r2, w2):
            os.close(fd)
        return wall / n * 1e6, cpu / n * 1e6

    plain = ping_pong()
    with CpuLatencyHold(0) as hold:
        held = ping_pong() if hold.held else (float("nan"), float("nan"))
    return {"round_trip_us": round(plain[0], 1), "cpu_us_per_round_trip": round(plain[1], 1),
            "held_round_trip_us": round(held[0], 1), "held_cpu_us_per_round_trip": round(held[1], 1),
            "round_trip_ratio": round(plain[0] / held[0], 2), "hold": hold.status}


def cpu_probe(steps: int = 10_000_000, tries: int = 3) -> float:
    """Seconds for a fixed pure-Python loop (best of ``tries``): printed beside the figures so
    that two days' figures can be compared (the machine's speed drifts by up to 30 % in a day)."""
    best = float("inf")
    for _ in range(tries):
        t0 = time.perf_counter()
        x = 0
        for i in range(steps):
            x += i
        best = min(best, time.perf_counter() - t0)
    return round(best, 3)


# What counts as work in a run's time sections: the nodes' own steps (node:<name>, their CPU time)
# and the recorder's recording; the rest of a process's CPU is plumbing (bus, encoding, waiting).
WORK_SECTIONS = ("node:", "recording")


def work_share(usage: dict) -> float:
    """The nodes' own time over all CPU of the run's processes (router included), from cpu.json."""
    work = sum(ms for sections in usage.get("ms_per_tick_by_process", {}).values()
               for name, ms in sections.items() if name.startswith(WORK_SECTIONS))
    cpu = sum(usage["cpu_s_by_process"].values()) / max(usage["ticks"], 1) * 1e3
    return round(work / cpu, 3) if cpu else 0.0


def bench_walking_loop(tmp: Path, camera: bool, latency_hold: bool = True, tag: str = "",
                       python: str = sys.executable, sets: tuple[str, ...] = (), deployment: str | None = None,
                       experiment: str = "forward", extra: tuple[str, ...] = ()) -> dict:
    """The full lockstep walking loop (sim, legs-local, legs-motor, patterns, control, experiment
    runner, recorder): `phasmid run forward`, real-time factor from the sim's own tick count.
    ``python``: the interpreter of the installation to run (a reference revision's);
    ``deployment``: how the nodes are packed into processes (default: one per layer)."""
    import subprocess

    run_dir = tmp / (("walk_cam" if camera else "walk_nocam") + tag)  # the run picks its own bus port
    t0 = time.monotonic()
    r = subprocess.run([python, "-m", "phasmid.cli.main", "run", experiment, "--run-dir", str(run_dir),
                        "--set", f"sim.camera.enabled={'true' if camera else 'false'}",
                        "--set", f"run.cpu_latency_us={0 if latency_hold else -1}",
                        *(["--deployment", deployment] if deployment else []),
                        *(x for kv in sets for x in ("--set", kv)), *extra],
                       capture_output=True, text=True, timeout=900)
    command_to_verdict = time.monotonic() - t0
    result = json.loads((run_dir / "metrics.json").read_text())
    rtf = result["metrics"]["real_time_factor"]  # the sim's own count (the recorder's receive times lag under load)
    cpu = [line for line in r.stderr.splitlines() if line.startswith("cpu:")]
    up = [line for line in r.stderr.splitlines() if " processes up in " in line]
    usage = json.loads((run_dir / "cpu.json").read_text())
    per_process = {k: round(v / max(usage["ticks"], 1) * 1e3, 3) for k, v in usage["cpu_s_by_process"].items()}
    return {"real_time_factor": round(rtf, 2), "ticks": usage["ticks"], "camera": camera, "passed": result["pass"],
            "command_to_verdict_s": round(command_to_verdict, 2),
            "all_up_s": float(up[0].split(" up in ")[1].split(" s")[0]) if up else None,
            "distance_m": round(result["metrics"].get("distance", 0.0), 2), "cpu": cpu[0] if cpu else "",
            "cpu_ms_per_tick": round(sum(per_process.values()), 3),
            "cpu_ms_per_tick_by_process": per_process, "work_share": work_share(usage),
            "memory_pss_mb": round(sum(usage.get("pss_peak_mb_by_process", {}).values())),
            "memory_rss_mb": round(sum(usage.get("rss_peak_mb_by_process", {}).values())),
            "memory_pss_mb_by_process": usage.get("pss_peak_mb_by_process", {}),
            "ms_per_tick_by_section": usage.get("ms_per_tick_by_process", {})}


def bench_deployments(tmp: Path, rounds: int = 3) -> dict:
    """One process per layer against the packed deployment, alternated ``rounds`` times in one run
    so drifting machine load hits both alike: the walking loop (`phasmid run forward`, camera on,
    latency hold on) and the Braitenberg loop (`phasmid run braitenberg`); real-time factors,
    command to verdict, all processes up, CPU per tick per process, work share, memory; medians
    and the packed / per-layer ratios, with the CPU probe before and after."""
    probe = [cpu_probe()]
    runs: dict[str, dict[str, list]] = {"layers": {}, "packed": {}}
    for i in range(rounds):
        for name in runs:
            walk = bench_walking_loop(tmp, camera=True, tag=f"_{name}{i}", deployment=name)
            brait = bench_walking_loop(tmp, camera=True, tag=f"_brait_{name}{i}", deployment=name,
                                       experiment="braitenberg")
            for key in ("real_time_factor", "command_to_verdict_s", "all_up_s", "cpu_ms_per_tick", "work_share",
                        "memory_pss_mb"):
                runs[name].setdefault(key, []).append(walk[key])
            runs[name].setdefault("cpu_ms_per_tick_by_process", []).append(walk["cpu_ms_per_tick_by_process"])
            runs[name].setdefault("passed", []).append(walk["passed"] and brait["passed"])
            runs[name].setdefault("braitenberg_real_time_factor", []).append(brait["real_time_factor"])
    probe.append(cpu_probe())
    med = statistics.median
    out: dict = {"rounds": rounds, "cpu_probe_s": probe}
    for name, r in runs.items():
        out[name] = {k: v for k, v in r.items()}
        for key in ("real_time_factor", "command_to_verdict_s", "all_up_s", "cpu_ms_per_tick", "work_share",
                    "memory_pss_mb", "braitenberg_real_time_factor"):
            out[name][f"{key}_median"] = med([x for x in r[key] if x is not None] or [0.0])
    for key in ("real_time_factor", "braitenberg_real_time_factor", "cpu_ms_per_tick"):
        out[f"{key}_ratio"] = round(out["packed"][f"{key}_median"] / out["layers"][f"{key}_median"], 2)
    return out


def bench_sweep_throughput(tmp: Path, runs: int = 4, workers: int = 2) -> dict:
    """`phasmid sweep forward` over ``runs`` seeds on ``workers`` workers, per layer and packed,
    one after the other: runs per hour of each, and whether every run passed."""
    import subprocess

    out: dict = {"runs": runs, "workers": workers}
    for name in ("layers", "packed"):
        folder = tmp / f"sweep_{name}"
        t0 = time.monotonic()
        subprocess.run([sys.executable, "-m", "phasmid.cli.main", "sweep", "forward",
                        "--seeds", ",".join(map(str, range(runs))), "--workers", str(workers),
                        "--deployment", name, "--out", str(folder)], capture_output=True, text=True, timeout=3600)
        wall = time.monotonic() - t0
        rows = json.loads((folder / "results.json").read_text())
        out[name] = {"wall_s": round(wall, 1), "runs_per_hour": round(len(rows) / wall * 3600, 1),
                     "passed": sum(r["pass"] for r in rows), "deployment": sorted({r.get("deployment", "") for r in rows})}
    out["runs_per_hour_ratio"] = round(out["packed"]["runs_per_hour"] / out["layers"]["runs_per_hour"], 2)
    return out


def bench_walking_latency_hold(tmp: Path, pairs: int = 2) -> dict:
    """The walking loop with the CPU wake-up latency request held (the default) and not,
    alternated in one run so drifting machine load hits both alike; medians and their ratio."""
    held, plain = [], []
    for i in range(pairs):
        plain.append(bench_walking_loop(tmp, camera=True, latency_hold=False, tag=f"_plain{i}")["real_time_factor"])
        held.append(bench_walking_loop(tmp, camera=True, latency_hold=True, tag=f"_held{i}")["real_time_factor"])
    return {"held_real_time_factors": held, "not_held_real_time_factors": plain,
            "held_median": statistics.median(held), "not_held_median": statistics.median(plain),
            "ratio": round(statistics.median(held) / statistics.median(plain), 2)}


def bench_walking_bus_modes(tmp: Path, pairs: int = 2, deployment: str | None = None) -> dict:
    """The walking loop on its own bus in mode client (every message through the router) and peer
    (direct links; run.own_bus_mode), alternated in one run, one process per layer or in
    ``deployment``; medians and their ratio."""
    rtf: dict[str, list[float]] = {"client": [], "peer": []}
    for i in range(pairs):
        for mode in rtf:
            rtf[mode].append(bench_walking_loop(tmp, camera=True, tag=f"_{mode}{i}{deployment or ''}", deployment=deployment,
                                                sets=(f"run.own_bus_mode={mode}",))["real_time_factor"])
    med = {mode: statistics.median(v) for mode, v in rtf.items()}
    return {"client_real_time_factors": rtf["client"], "peer_real_time_factors": rtf["peer"],
            "client_median": med["client"], "peer_median": med["peer"], "ratio": round(med["client"] / med["peer"], 2)}


def bench_startup(tmp: Path, pairs: int = 2) -> dict:
    """`phasmid run forward --duration 1`: seconds until all processes are up and from command to
    verdict, warm (motor cache, flat camera shader: the defaults) and as before them (the motor
    network built every time, the lit shader), alternated in one run; medians and ratios."""
    import subprocess

    kinds = {"warm": [], "before": ["--set", "motor.cache=false", "--set", "sim.camera.shader=minimal"]}
    up: dict[str, list[float]] = {k: [] for k in kinds}
    total: dict[str, list[float]] = {k: [] for k in kinds}
    for i in range(pairs):
        for kind, extra in kinds.items():
            run_dir = tmp / f"startup_{kind}{i}"
            t0 = time.monotonic()
            r = subprocess.run([sys.executable, "-m", "phasmid.cli.main", "run", "forward", "--duration", "1",
                                "--run-dir", str(run_dir), *extra], capture_output=True, text=True, timeout=600)
            total[kind].append(round(time.monotonic() - t0, 2))
            line = next(x for x in r.stderr.splitlines() if " processes up in " in x)
            up[kind].append(float(line.split(" up in ")[1].split(" s")[0]))
    med = {k: (statistics.median(up[k]), statistics.median(total[k])) for k in kinds}
    return {"all_up_s": up, "command_to_verdict_s": total,
            "warm_all_up_median_s": med["warm"][0], "before_all_up_median_s": med["before"][0],
            "all_up_ratio": round(med["before"][0] / med["warm"][0], 1),
            "warm_command_to_verdict_median_s": med["warm"][1], "before_command_to_verdict_median_s": med["before"][1]}


def bench_forward_end_to_end(tmp: Path, runs: int = 3) -> dict:
    """`phasmid run forward` as a user runs it (30 s simulated, camera on): seconds from the
    command to its verdict, and the parts (all processes up, the loop, the rest: stopping the
    processes, evaluating the recording); medians."""
    import subprocess

    total, up, loop = [], [], []
    for i in range(runs):
        run_dir = tmp / f"forward_e2e{i}"
        t0 = time.monotonic()
        r = subprocess.run([sys.executable, "-m", "phasmid.cli.main", "run", "forward", "--run-dir", str(run_dir)],
                           capture_output=True, text=True, timeout=900)
        total.append(round(time.monotonic() - t0, 2))
        line = next(x for x in r.stderr.splitlines() if " processes up in " in x)
        up.append(float(line.split(" up in ")[1].split(" s")[0]))
        loop.append(round(json.loads((run_dir / "cpu.json").read_text())["wall_s"], 2))
    med = statistics.median
    return {"command_to_verdict_s": total, "all_up_s": up, "loop_s": loop,
            "command_to_verdict_median_s": med(total), "all_up_median_s": med(up), "loop_median_s": med(loop),
            "rest_median_s": round(med(total) - med(up) - med(loop), 2)}


def bench_recorder_viz(tmp: Path, pairs: int = 2) -> dict:
    """The walking loop packed (camera on) with the recorder deriving the Foxglove 3D channels
    (viz/*) at the segment's close (``recorder.viz_at=close``), while they come (``live``) and not
    at all (``recorder.viz=false``), alternated in one run: real-time factors, the recorder's CPU
    per tick (the run's cpu.json, start-up excluded) and command to verdict (the close's
    derivation is in it); medians and their ratios to no viz."""
    kinds = {"close": ("recorder.viz_at=close",), "live": ("recorder.viz_at=live",), "no_viz": ("recorder.viz=false",)}
    rtf: dict[str, list[float]] = {k: [] for k in kinds}
    rec_ms: dict[str, list[float]] = {k: [] for k in kinds}
    verdict_s: dict[str, list[float]] = {k: [] for k in kinds}
    for i in range(pairs):
        for kind, sets in kinds.items():
            tag = f"_{kind}{i}"
            r = bench_walking_loop(tmp, camera=True, tag=tag, sets=sets, deployment="packed")
            cpu = json.loads((tmp / f"walk_cam{tag}" / "cpu.json").read_text())
            rtf[kind].append(r["real_time_factor"])
            rec_ms[kind].append(round(cpu["cpu_s_by_process"]["recorder"] / cpu["ticks"] * 1e3, 3))
            verdict_s[kind].append(r["command_to_verdict_s"])
    med = {k: statistics.median(v) for k, v in rtf.items()}
    ms = {k: statistics.median(v) for k, v in rec_ms.items()}
    cv = {k: statistics.median(v) for k, v in verdict_s.items()}
    return {"real_time_factors": rtf, "recorder_ms_per_tick": rec_ms, "command_to_verdict_s": verdict_s,
            "medians": med, "recorder_ms_per_tick_medians": ms, "command_to_verdict_s_medians": cv,
            "rtf_ratio_close": round(med["close"] / med["no_viz"], 2), "rtf_ratio_live": round(med["live"] / med["no_viz"], 2),
            "verdict_s_close_minus_live": round(cv["close"] - cv["live"], 2),
            "recorder_ms_per_tick_close": ms["close"], "recorder_ms_per_tick_live": ms["live"],
            "recorder_ms_per_tick_no_viz": ms["no_viz"]}


def _ros2_listener(port: int, stop: threading.Event, counts: dict[str, int]) -> None:
    """A ROS 2 side subscribed to every topic of domain 0 on the run's router (retried until the
    run's router is up): counts the samples."""
    import zenoh

    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([f"tcp/127.0.0.1:{port}"]))
    while not stop.is_set():
        try:
            session = zenoh.open(conf)
            break
        except zenoh.ZError:
            time.sleep(0.2)
    else:
        return
    sub = session.declare_subscriber("0/**", lambda _s: counts.__setitem__("samples", counts["samples"] + 1))
    stop.wait()
    sub.undeclare()
    session.close()


def bench_ros2_cost(tmp: Path, pairs: int = 2) -> dict:
    """The walking loop packed (camera on) without the ros2 node, with it and nobody subscribed
    (each topic converted only when a subscriber matches) and with it and a ROS 2 side subscribed
    to every topic (all converted to CDR and published in rmw_zenoh's format), alternated in one
    run: real-time factors, the ros2 process's CPU per tick and the whole run's; medians."""
    from phasmid.cli.orchestration.launcher import free_port

    kinds = ("off", "on", "subscribed")
    rtf: dict[str, list[float]] = {k: [] for k in kinds}
    total: dict[str, list[float]] = {k: [] for k in kinds}
    node_ms: dict[str, list[float]] = {"on": [], "subscribed": []}
    samples: list[int] = []
    for i in range(pairs):
        for kind in kinds:
            port = free_port()
            stop, counts = threading.Event(), {"samples": 0}
            listener = threading.Thread(target=_ros2_listener, args=(port, stop, counts), daemon=True)
            if kind == "subscribed":
                listener.start()
            r = bench_walking_loop(tmp, camera=True, tag=f"_ros2_{kind}{i}", deployment="packed",
                                   extra=(("--ros2",) if kind != "off" else ()) + ("--listen", f"tcp/127.0.0.1:{port}"))
            stop.set()
            if kind == "subscribed":
                listener.join(timeout=10)
                samples.append(counts["samples"])
            rtf[kind].append(r["real_time_factor"])
            total[kind].append(r["cpu_ms_per_tick"])
            if kind != "off":
                node_ms[kind].append(r["cpu_ms_per_tick_by_process"].get("ros2", 0.0))
    med = {k: statistics.median(v) for k, v in rtf.items()}
    cpu = {k: statistics.median(v) for k, v in total.items()}
    return {"real_time_factors": rtf, "cpu_ms_per_tick": total, "ros2_ms_per_tick": node_ms,
            "ros2_samples_received": samples,
            "rtf_ratio_on_off": round(med["on"] / med["off"], 2),
            "rtf_ratio_subscribed_off": round(med["subscribed"] / med["off"], 2),
            "ros2_ms_per_tick_on": statistics.median(node_ms["on"]),
            "ros2_ms_per_tick_subscribed": statistics.median(node_ms["subscribed"]),
            "cpu_ratio_on_off": round(cpu["on"] / cpu["off"], 2),
            "cpu_ratio_subscribed_off": round(cpu["subscribed"] / cpu["off"], 2)}


def _foxglove_client(url: str, topics: set[str], stop: threading.Event, counts: dict[str, int]) -> None:
    """A minimal Foxglove WebSocket client (the published protocol): subscribe to ``topics``, count messages."""
    import asyncio

    import websockets

    async def session() -> None:
        subscribed: dict[int, str] = {}
        async with websockets.connect(url, subprotocols=["foxglove.sdk.v1", "foxglove.websocket.v1"], max_size=None,
                                      proxy=None) as ws:
            while not stop.is_set():
                try:
                    frame = await asyncio.wait_for(ws.recv(), timeout=0.5)
                except TimeoutError:
                    continue
                if isinstance(frame, str):
                    msg = json.loads(frame)
                    if msg.get("op") == "advertise":
                        subs = []
                        for ch in msg["channels"]:
                            if ch["topic"] in topics and ch["topic"] not in subscribed.values():
                                subscribed[len(subscribed) + 1] = ch["topic"]
                                subs.append({"id": len(subscribed), "channelId": ch["id"]})
                        if subs:
                            await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                elif frame[0] == 1:
                    topic = subscribed.get(int.from_bytes(frame[1:5], "little"), "?")
                    counts[topic] = counts.get(topic, 0) + 1

    for _ in range(60):  # until the view serves
        try:
            asyncio.run(session())
            return
        except websockets.ConnectionClosed:  # the view stopped: the bench is over
            return
        except OSError:
            time.sleep(0.5)


def bench_view_cost(tmp: Path, pairs: int = 2) -> dict:
    """The walking loop (`phasmid run forward` on a router of the bench's own) with nobody watching
    and with `phasmid view` serving a Foxglove client subscribed to the transforms, pose and camera,
    alternated in one run: real-time factors, their median ratio, the view's CPU per tick."""
    import subprocess

    from phasmid.cli.orchestration.launcher import free_port

    rtf: dict[str, list[float]] = {"alone": [], "watched": []}
    view_ms: list[float] = []
    delivered: list[dict[str, int]] = []
    for i in range(pairs):
        for kind in rtf:
            b = Bench(tmp / f"view_{kind}{i}")
            stop = threading.Event()
            client = view = None
            counts: dict[str, int] = {}
            try:
                if kind == "watched":
                    port = free_port()
                    view = subprocess.Popen([sys.executable, "-m", "phasmid.cli.main", "view", "--port", str(port),
                                             "--router", f"tcp/127.0.0.1:{b.port}"], stdout=subprocess.DEVNULL,
                                            stderr=subprocess.DEVNULL)
                    key = "phasmid/lauron/"
                    client = threading.Thread(target=_foxglove_client, daemon=True, args=(
                        f"ws://127.0.0.1:{port}", {key + "viz/transforms", key + "sim/pose", key + "sim/camera"},
                        stop, counts))
                    client.start()
                    time.sleep(3)
                run_dir = tmp / f"view_{kind}{i}" / "run"
                cpu0 = _cpu_seconds(view.pid) if view else 0.0
                subprocess.run([sys.executable, "-m", "phasmid.cli.main", "run", "forward", "--run-dir", str(run_dir),
                                "--router", f"tcp/127.0.0.1:{b.port}"], capture_output=True, text=True, timeout=900)
                result = json.loads((run_dir / "metrics.json").read_text())
                rtf[kind].append(result["metrics"]["real_time_factor"])
                if view:
                    ticks = json.loads((run_dir / "cpu.json").read_text())["ticks"]
                    view_ms.append(round((_cpu_seconds(view.pid) - cpu0) / ticks * 1e3, 3))
                    delivered.append(dict(counts))
            finally:
                stop.set()
                if view:
                    view.terminate()
                    view.wait(timeout=20)
                b.close()
    med = {k: statistics.median(v) for k, v in rtf.items()}
    return {"real_time_factors": rtf, "alone_median": med["alone"], "watched_median": med["watched"],
            "rtf_ratio": round(med["watched"] / med["alone"], 2), "view_ms_per_tick": view_ms,
            "client_received": delivered}


def _cpu_seconds(pid: int) -> float:
    """User + system CPU seconds of a process so far (/proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def bench_realtime(tmp: Path, seconds: float = 300.0, sets: tuple[str, ...] = (), tag: str = "") -> dict:
    """`phasmid up` at 100 Hz in realtime with camera and the Braitenberg vehicle (showcase world)
    for ``seconds``: the share of ticks with late inputs (a leg command that missed its tick),
    how far behind schedule ticks started (the sim's own `behind`), the tick intervals."""
    import signal
    import subprocess

    from phasmid.cli.orchestration.launcher import free_port

    port = free_port()
    run_dir = tmp / f"realtime{tag}"
    up = subprocess.Popen([sys.executable, "-m", "phasmid.cli.main", "up", "--run-dir", str(run_dir),
                           "--services", "sim,legs-local,legs-motor,patterns,control,braitenberg,recorder",
                           "--world", "showcase", "--listen", f"tcp/127.0.0.1:{port}", "--set", "sim.camera.enabled=true",
                           *(x for kv in sets for x in ("--set", kv))],
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    for line in up.stdout:
        if "Ctrl-C stops" in line:
            break
    time.sleep(seconds)
    up.send_signal(signal.SIGINT)
    up.communicate(timeout=120)
    late_prev, late_ticks, behind, n = 0, 0, [], 0
    stamps: list[int] = []
    with RecordingReader(run_dir / "run.mcap") as rec:
        for _s, msg, t_ns in rec.messages("sim/clock"):
            n += 1
            late_ticks += msg.late_inputs > late_prev
            late_prev = msg.late_inputs
            behind.append(msg.behind)
            stamps.append(t_ns)
    gaps = sorted((b - a) / 1e6 for a, b in itertools.pairwise(stamps))
    return {"seconds": seconds, "ticks": n, "late_tick_share_pct": round(100 * late_ticks / max(n, 1), 2),
            "late_ticks": late_ticks, "behind_max_ms": round(max(behind, default=0) * 1e3, 1),
            "behind_p99_ms": round(sorted(behind)[int(0.99 * (len(behind) - 1))] * 1e3, 2) if behind else 0.0,
            "ticks_behind_over_5ms": sum(b > 0.005 for b in behind),
            "tick_interval_max_ms": round(gaps[-1], 1) if gaps else 0.0}


def bench_realtime_grace(tmp: Path, seconds: float = 120.0) -> dict:
    """The realtime run without the sim's grace for late commands (time.realtime_grace=0) and with
    it (the default), one after the other in one bench run."""
    return {"without_grace": bench_realtime(tmp, seconds, ("time.realtime_grace=0",), "_nograce"),
            "with_grace": bench_realtime(tmp, seconds, (), "_grace")}


def reference_python(rev: str) -> str:
    """An installation of revision ``rev`` beside this one (a git worktree with its own venv, made
    once under .bench-ref/), so a comparison runs the old code on the same machine in one run."""
    import subprocess

    root = Path(__file__).resolve().parent.parent
    sha = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", rev], capture_output=True, text=True,
                         check=True).stdout.strip()
    tree = root / ".bench-ref" / sha
    if not tree.exists():
        subprocess.run(["git", "-C", str(root), "worktree", "add", "--detach", str(tree), sha], check=True,
                       capture_output=True)
    python = tree / ".venv" / "bin" / "python"
    if not python.exists():
        subprocess.run(["bash", str(tree / "scripts" / "setup.sh")], check=True, env={**os.environ, "PHASMID_SKIP_SYSTEM": "1"})
    return str(python)


def bench_walking_vs_reference(tmp: Path, rev: str, rounds: int = 3) -> dict:
    """This revision and ``rev`` alternated ``rounds`` times in one run, each first in every other
    round, so drifting machine load hits both alike: the walking loop (camera on, latency hold on; `phasmid run forward`, so also
    its command-to-verdict time, memory and CPU per tick, all processes' and the legs-local
    layer's) and the Braitenberg loop (`phasmid run braitenberg`); medians and ratios."""
    ref = reference_python(rev)
    runs: dict[str, dict[str, list[float]]] = {"new": {}, "ref": {}}

    def note(side: str, name: str, value: float) -> None:
        runs[side].setdefault(name, []).append(value)

    for i in range(rounds):
        order = (("ref", ref), ("new", sys.executable))
        # each side first in every other round: a machine slowing (or speeding up) within a round
        # would otherwise always favour the same side
        for side, python in (order if i % 2 == 0 else order[::-1]):
            walk = bench_walking_loop(tmp, camera=True, tag=f"_{side}{i}", python=python)
            note(side, "real_time_factor", walk["real_time_factor"])
            note(side, "command_to_verdict_s", walk["command_to_verdict_s"])
            note(side, "memory_pss_mb", walk["memory_pss_mb"])
            # CPU per tick, all processes and the legs-local layer's: what a change costs, less
            # scattered by the scheduling than the real-time factor
            note(side, "cpu_ms_per_tick", walk["cpu_ms_per_tick"])
            note(side, "legs_local_cpu_ms_per_tick", walk["cpu_ms_per_tick_by_process"].get("legs-local", 0.0))
            note(side, "braitenberg_real_time_factor",
                 braitenberg_loop(tmp, tag=f"_{side}{i}", python=python)["real_time_factor"])
    med = statistics.median
    out: dict = {"reference": rev, "rounds": rounds}
    for name in runs["new"]:
        new, old = runs["new"][name], runs["ref"][name]
        out[name] = {"this": new, "reference": old, "median": med(new), "reference_median": med(old),
                     "ratio": round(med(new) / med(old), 2)}
    # the names earlier results used
    out.update(real_time_factors=runs["new"]["real_time_factor"],
               reference_real_time_factors=runs["ref"]["real_time_factor"],
               median=out["real_time_factor"]["median"], reference_median=out["real_time_factor"]["reference_median"],
               ratio=out["real_time_factor"]["ratio"])
    return out


def braitenberg_loop(tmp: Path, tag: str = "", python: str = sys.executable) -> dict:
    """One `phasmid run braitenberg` (lockstep, camera on) of the installation of ``python``: the
    loop's real-time factor, whether it passed, and the processes' CPU seconds."""
    import subprocess

    run_dir = tmp / f"brait{tag}"
    subprocess.run([python, "-m", "phasmid.cli.main", "run", "braitenberg", "--run-dir", str(run_dir)],
                   capture_output=True, text=True, timeout=900)
    usage = json.loads((run_dir / "cpu.json").read_text())
    metrics = json.loads((run_dir / "metrics.json").read_text())
    return {"real_time_factor": round(metrics["metrics"]["real_time_factor"], 2), "passed": metrics["pass"],
            "ticks": usage["ticks"], "cpu_s_by_process": usage["cpu_s_by_process"]}


def bench_braitenberg(tmp: Path) -> dict:
    """The Braitenberg service: cost per camera frame (red detection + the network for the ten
    10 ms ticks a frame lasts), in process; and in a `phasmid run braitenberg` (lockstep, camera
    on) the loop's real-time factor, its CPU per tick and the service's share of it (from the
    launcher's per-process CPU readings)."""

    import numpy as np

    from phasmid.services.braitenberg.circuit import BraitenbergCircuit
    from phasmid.services.braitenberg.params import BraitenbergParams as BraitenbergConfig
    from phasmid.services.braitenberg.vision import fractions

    rng = np.random.default_rng(0)
    img = rng.integers(0, 256, (48, 64, 3), dtype=np.uint8)
    img[10:30, 20:30] = [230, 10, 10]
    frame = m.CameraImage(tick=0, stamp=0.0, timestamp=m.Time(sec=0, nsec=0), width=64, height=48, step=192,
                          data=img.tobytes())
    circuit = BraitenbergCircuit(BraitenbergConfig(), seed=1)
    n = 100
    t0 = time.perf_counter()
    for _ in range(n):
        f = fractions(frame)
    t1 = time.perf_counter()
    for _ in range(n):
        circuit.set_input(f)
        for _tick in range(10):
            circuit.step(0.01)
    t2 = time.perf_counter()
    loop = braitenberg_loop(tmp)
    cpu = loop["cpu_s_by_process"]
    total = sum(v for k, v in cpu.items() if k != "router")
    return {"loop_real_time_factor": loop["real_time_factor"], "passed": loop["passed"],
            "loop_cpu_ms_per_tick": round(sum(cpu.values()) / max(loop["ticks"], 1) * 1e3, 2),
            "detection_ms_per_frame": round((t1 - t0) / n * 1e3, 3),
            "network_ms_per_frame": round((t2 - t1) / n * 1e3, 3),
            "network_real_time_factor": round(0.1 / ((t2 - t1) / n), 1),
            "share_of_loop_cpu": round(cpu.get("braitenberg", 0.0) / total, 3) if total else 0.0,
            "cpu_s_by_process": cpu}


def tile_recording(src: Path, dst: Path, minutes: float) -> int:
    """A long recording from a short one: its messages repeated with shifted ticks and stamps
    (and x positions, so the path goes on), until ``minutes`` of simulated time."""
    import re

    from mcap.records import Attachment, Channel, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader
    from mcap.writer import CompressionType, Writer

    head = re.compile(rb'^\{"tick":(\d+),"stamp":([0-9.e+-]+)')
    msgs, channels, schemas, extra = [], {}, {}, []
    with open(src, "rb") as f:
        for rec in StreamReader(f).records:
            if isinstance(rec, Schema):
                schemas[rec.id] = rec
            elif isinstance(rec, Channel):
                channels[rec.id] = rec
            elif isinstance(rec, Message):
                msgs.append(rec)
            elif isinstance(rec, Metadata | Attachment):
                extra.append(rec)
    span_ticks = max(int(head.match(m.data).group(1)) for m in msgs if head.match(m.data)) + 1
    copies = max(1, round(minutes * 60 / (span_ticks * 0.01)))
    n = 0
    with open(dst, "wb") as out:
        w = Writer(out, compression=CompressionType.ZSTD, chunk_size=256 * 1024)
        w.start()
        sid = {k: w.register_schema(v.name, v.encoding, v.data) for k, v in schemas.items()}
        cid = {k: w.register_channel(v.topic, v.message_encoding, sid.get(v.schema_id, 0), v.metadata)
               for k, v in channels.items()}
        for e in extra:
            if isinstance(e, Metadata):
                w.add_metadata(e.name, e.metadata)
        for c in range(copies):
            dt_ns = c * span_ticks * 10_000_000
            for rec in msgs:
                data = rec.data
                h = head.match(data)
                if h:
                    tick = int(h.group(1)) + c * span_ticks
                    data = b'{"tick":%d,"stamp":%s' % (tick, repr(round(tick * 0.01, 9)).encode()) + data[h.end():]
                w.add_message(cid[rec.channel_id], rec.log_time + dt_ns, data, rec.publish_time + dt_ns, rec.sequence)
                n += 1
        w.finish()
    return n


def bench_eval_30min(tmp: Path) -> dict:
    """`phasmid eval` of a 30-minute recording (a 60 s walking run tiled): wall time and peak memory."""
    import resource
    import subprocess

    src_dir = tmp / "eval_src"
    subprocess.run([sys.executable, "-m", "phasmid.cli.main", "run", "forward_long", "--run-dir", str(src_dir),
                    "--set", "sim.camera.enabled=false"],
                   capture_output=True, text=True, timeout=900)
    big = tmp / "thirty_minutes.mcap"
    n = tile_recording(src_dir / "run.mcap", big, 30.0)
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "phasmid.cli.main", "eval", str(big), "--out", str(tmp / "eval_out")],
                       capture_output=True, text=True, timeout=900)
    wall = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    return {"messages": n, "file_mb": round(big.stat().st_size / 1e6, 1), "eval_wall_s": round(wall, 1),
            "eval_peak_rss_mb": round(max(peak, before) / 1024, 1), "ok": r.returncode == 0}


def bench_render(tmp: Path, runs: int = 2) -> dict:
    """`phasmid render` of a 30 s forward walk (camera off in the run) at 640x360, 20 frames/s (the defaults), as
    a user runs it: wall time from the command to the written MP4, against the 30 s walked;
    medians of ``runs`` renders of one recording."""
    import subprocess

    src_dir = tmp / "render_src"
    subprocess.run([sys.executable, "-m", "phasmid.cli.main", "run", "forward", "--run-dir", str(src_dir),
                    "--deployment", "packed", "--set", "sim.camera.enabled=false"],
                   capture_output=True, text=True, timeout=900)
    walls = []
    for i in range(runs):
        out = tmp / f"render{i}.mp4"
        t0 = time.perf_counter()
        r = subprocess.run([sys.executable, "-m", "phasmid.cli.main", "render", str(src_dir), "--out", str(out),
                            "--size", "640x360", "--rate", "20"], capture_output=True, text=True, timeout=900)
        walls.append(round(time.perf_counter() - t0, 2))
        if r.returncode != 0:
            return {"ok": False, "error": r.stderr[-500:]}
    walked = 30.0
    wall = statistics.median(walls)
    return {"ok": True, "walked_s": walked, "render_wall_s": walls, "render_wall_median_s": wall,
            "render_vs_walked": round(wall / walked, 2), "video_mb": round(out.stat().st_size / 1e6, 2)}


# Each benchmark's function, by the name `--only` takes (its docstring says how it measures).
BENCH_FUNCTIONS: dict[str, Callable[..., dict]] = {
    "stand_loop_camera": bench_stand_loop, "stand_loop_no_camera": bench_stand_loop,
    "zenoh_latency_peer": bench_latency, "zenoh_latency_client": bench_latency,
    "recorder_write": bench_recorder_write, "recorder_compression": bench_recorder_compression,
    "recorder_bus": bench_recorder_bus, "motor_network": bench_motor_network, "ground_sensors": bench_ground_sensors,
    "wakeup": bench_wakeup, "walking_loop_camera": bench_walking_loop, "walking_loop_no_camera": bench_walking_loop,
    "walking_loop_latency_hold": bench_walking_latency_hold, "walking_loop_bus_modes": bench_walking_bus_modes,
    "startup": bench_startup, "forward_end_to_end": bench_forward_end_to_end, "recorder_viz": bench_recorder_viz,
    "view_cost": bench_view_cost, "realtime": bench_realtime, "realtime_grace": bench_realtime_grace,
    "braitenberg": bench_braitenberg, "walking_loop_vs_reference": bench_walking_vs_reference,
    "deployments": bench_deployments, "packed_bus_modes": bench_walking_bus_modes,
    "sweep_throughput": bench_sweep_throughput, "eval_30min": bench_eval_30min, "render": bench_render,
    "ros2_cost": bench_ros2_cost,
}


def main() -> int:
    p = argparse.ArgumentParser(description="phasmid benchmarks")
    p.add_argument("--only", help="comma-separated benchmark names")
    p.add_argument("--reference", help="a git revision to compare the walking loop with, side by side")
    a = p.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="phasmid-bench-"))
    benches: dict[str, Callable[[], dict]] = {
        "stand_loop_camera": lambda: bench_stand_loop(tmp / "stand_cam", camera=True),
        "stand_loop_no_camera": lambda: bench_stand_loop(tmp / "stand_nocam", camera=False),
        "zenoh_latency_peer": lambda: bench_latency(tmp / "lat_peer", "peer"),
        "zenoh_latency_client": lambda: bench_latency(tmp / "lat_client", "client"),
        "recorder_write": bench_recorder_write,
        "recorder_compression": bench_recorder_compression,
        "recorder_bus": lambda: bench_recorder_bus(tmp / "rec_bus"),
        "motor_network": bench_motor_network,
        "ground_sensors": bench_ground_sensors,
        "wakeup": bench_wakeup,
        "walking_loop_camera": lambda: bench_walking_loop(tmp, camera=True),
        "walking_loop_no_camera": lambda: bench_walking_loop(tmp, camera=False),
        "walking_loop_latency_hold": lambda: bench_walking_latency_hold(tmp),
        "walking_loop_bus_modes": lambda: bench_walking_bus_modes(tmp),
        "startup": lambda: bench_startup(tmp),
        "forward_end_to_end": lambda: bench_forward_end_to_end(tmp),
        "recorder_viz": lambda: bench_recorder_viz(tmp),
        "view_cost": lambda: bench_view_cost(tmp),
        "realtime": lambda: bench_realtime(tmp, float(os.environ.get("PHASMID_BENCH_REALTIME_S", "300"))),
        "realtime_grace": lambda: bench_realtime_grace(tmp),
        "braitenberg": lambda: bench_braitenberg(tmp),
        "walking_loop_vs_reference": lambda: bench_walking_vs_reference(tmp, a.reference),
        "deployments": lambda: bench_deployments(tmp),
        "packed_bus_modes": lambda: bench_walking_bus_modes(tmp, deployment="packed"),
        "sweep_throughput": lambda: bench_sweep_throughput(tmp),
        "eval_30min": lambda: bench_eval_30min(tmp),
        "render": lambda: bench_render(tmp),
        "ros2_cost": lambda: bench_ros2_cost(tmp),
    }
    only = set(a.only.split(",")) if a.only else set(benches)
    if not a.reference:
        only.discard("walking_loop_vs_reference")
    results = json.loads(RESULTS.read_text()) if RESULTS.exists() and a.only else {}
    results["machine"] = {"python": platform.python_version(), "cpu": platform.processor() or platform.machine(),
                          "date": time.strftime("%Y-%m-%d"), "cpu_probe_s": cpu_probe()}
    for name, fn in benches.items():
        if name not in only:
            continue
        print(f"running {name} ...", file=sys.stderr, flush=True)
        probe = cpu_probe()
        results[name] = {**fn(), "measured": {"date": time.strftime("%Y-%m-%d %H:%M"), "cpu_probe_s": probe}}
        print(f"  {name}: {json.dumps(results[name])}", flush=True)
        RESULTS.write_text(json.dumps(results, indent=2) + "\n")  # after each: an interrupted bench keeps what it has
    RESULTS.write_text(json.dumps(results, indent=2) + "\n")
    from report import bench_docs, write

    print(f"results written to {RESULTS}; {write(bench_docs(BENCH_FUNCTIONS))}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
