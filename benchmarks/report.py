"""docs/performance.md from benchmarks/results.json: one current table of phasmid's figures.

``make bench`` writes it after every run (``benchmarks/run.py``); ``python benchmarks/report.py``
writes it again from the results as they are. Each figure names the benchmark that produced it
(``benchmarks/run.py --only NAME``), the day it was measured and the machine's CPU probe that day,
so that figures from two days can be compared; how each benchmark measures is its docstring.
"""

from __future__ import annotations

import inspect
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results.json"
PAGE = HERE.parent / "docs" / "performance.md"


def _get(result: dict[str, Any], path: str) -> Any:
    node: Any = result
    for part in path.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def _fmt(value: Any, unit: str) -> str:
    if value is None:
        return "—"
    if isinstance(value, list):
        return ", ".join(_fmt(v, "") for v in value) + (f" {unit}" if unit else "")
    if isinstance(value, float):
        value = f"{value:.3g}" if abs(value) < 100 else f"{value:.0f}"
    return f"{value} {unit}".strip()


# (benchmark, path in its result, what the figure is, unit)
FIGURES: list[tuple[str, str, str, str]] = [
    ("deployments", "layers.real_time_factor", "walking loop, one process per layer: real-time factor (3 runs)", "×"),
    ("deployments", "packed.real_time_factor", "walking loop, packed: real-time factor (3 runs)", "×"),
    ("deployments", "real_time_factor_ratio", "packed / per layer, walking loop (medians, alternated)", ""),
    ("deployments", "layers.braitenberg_real_time_factor", "Braitenberg loop, per layer: real-time factor", "×"),
    ("deployments", "packed.braitenberg_real_time_factor", "Braitenberg loop, packed: real-time factor", "×"),
    ("deployments", "braitenberg_real_time_factor_ratio", "packed / per layer, Braitenberg loop", ""),
    ("deployments", "layers.command_to_verdict_s_median", "`phasmid run forward`, per layer: command to verdict", "s"),
    ("deployments", "packed.command_to_verdict_s_median", "`phasmid run forward --deployment packed`: command to verdict", "s"),
    ("deployments", "layers.all_up_s_median", "per layer: all processes up (warm)", "s"),
    ("deployments", "packed.all_up_s_median", "packed: all processes up (warm)", "s"),
    ("deployments", "layers.cpu_ms_per_tick_median", "per layer: CPU per tick, all processes", "ms"),
    ("deployments", "packed.cpu_ms_per_tick_median", "packed: CPU per tick, all processes", "ms"),
    ("deployments", "layers.work_share_median", "per layer: work share (the nodes' own time / all CPU)", ""),
    ("deployments", "packed.work_share_median", "packed: work share", ""),
    ("deployments", "layers.memory_pss_mb_median", "per layer: memory of all processes (proportional)", "MB"),
    ("deployments", "packed.memory_pss_mb_median", "packed: memory of all processes", "MB"),
    ("deployments", "cpu_probe_s", "CPU probe before and after that comparison", "s"),
    ("walking_loop_bus_modes", "ratio", "walking loop per layer, bus in client mode / peer mode (medians, alternated)", ""),
    ("packed_bus_modes", "client_median", "packed, bus in client mode (the default): real-time factor", "×"),
    ("packed_bus_modes", "peer_median", "packed, bus in peer mode: real-time factor", "×"),
    ("walking_loop_vs_reference", "real_time_factor.ratio", "per layer against the reference revision (ratio)", ""),
    ("walking_loop_vs_reference", "cpu_ms_per_tick.ratio", "...its CPU per tick, all processes (ratio)", ""),
    ("walking_loop_vs_reference", "legs_local_cpu_ms_per_tick.ratio", "...its CPU per tick, the legs-local layer (ratio)", ""),
    ("walking_loop_vs_reference", "braitenberg_real_time_factor.ratio", "...the Braitenberg loop's real-time factor (ratio)", ""),
    ("walking_loop_vs_reference", "reference", "the reference revision", ""),
    ("sweep_throughput", "layers.runs_per_hour", "`phasmid sweep`, 2 workers, per layer: runs per hour", "/h"),
    ("sweep_throughput", "packed.runs_per_hour", "`phasmid sweep`, 2 workers, packed: runs per hour", "/h"),
    ("braitenberg", "network_real_time_factor", "Braitenberg network alone (NEST): real-time factor", "×"),
    ("motor_network", "fast_real_time_factor", "motor network, fast executor ({neurons:,} LIF): real-time factor", "×"),
    ("motor_network", "speedup", "fast executor / nengo.Simulator", "×"),
    ("ground_sensors", "antennae_ms_per_tick", "the antennae's {antennae_rays} rays, per tick", "ms"),
    ("ground_sensors", "antennae_ground_from_m", "...the nearest ground they touch, ahead of the body's centre", "m"),
    ("ground_sensors", "antennae_ground_to_m", "...the farthest", "m"),
    ("ground_sensors", "camera_level_ms_per_frame", "the head camera's depth picture, per frame", "ms"),
    ("ground_sensors", "camera_level_ground_from_m", "...the nearest ground it sees, level (as the Braitenberg vehicle looks)", "m"),
    ("ground_sensors", "camera_tilted_ground_from_m", "...tilted down to its joint limit (45°)", "m"),
    ("realtime", "late_tick_share_pct", "`phasmid up`, 5 min realtime: ticks with a late command", "%"),
    ("recorder_write", "messages_per_s", "recorder write path, in process", "msg/s"),
    ("recorder_viz", "rtf_ratio_close", "walking loop packed, viz/* derived at the close / no viz/*", "×"),
    ("recorder_viz", "rtf_ratio_live", "walking loop packed, viz/* derived live / no viz/*", "×"),
    ("recorder_viz", "recorder_ms_per_tick_close", "the recorder's CPU per tick, viz/* at the close", "ms"),
    ("recorder_viz", "recorder_ms_per_tick_live", "the recorder's CPU per tick, viz/* live", "ms"),
    ("recorder_viz", "verdict_s_close_minus_live", "command to verdict, viz/* at the close less live", "s"),
    ("recorder_compression", "zstd_cpu_vs_none", "recorder, zstd chunks: CPU per message against none", "×"),
    ("recorder_compression", "zstd_size_vs_none", "recorder, zstd chunks: bytes against none", "×"),
    ("recorder_compression", "lz4_cpu_vs_none", "recorder, lz4 chunks: CPU per message against none", "×"),
    ("zenoh_latency_client", "one_way_median_us", "one hop through the router, median", "µs"),
    ("wakeup", "round_trip_ratio", "cross-core hand-over, latency hold off / on", ""),
    ("walking_loop_latency_hold", "ratio", "walking loop, latency hold on / off (medians)", ""),
    ("eval_30min", "eval_wall_s", "`phasmid eval` of a 30-minute recording", "s"),
    ("render", "render_wall_median_s", "`phasmid render` of a 30 s walk, 640x360 at 20 frames/s", "s"),
    ("render", "render_vs_walked", "`phasmid render`: its wall time / the 30 s walked", "×"),
    ("ros2_cost", "ros2_ms_per_tick_on", "the ros2 node's CPU per tick, nobody subscribed (packed walking loop)", "ms"),
    ("ros2_cost", "ros2_ms_per_tick_subscribed", "the ros2 node's CPU per tick, every topic subscribed", "ms"),
    ("ros2_cost", "rtf_ratio_on_off", "walking loop with the ros2 node (nobody subscribed) / without", "×"),
    ("ros2_cost", "rtf_ratio_subscribed_off", "walking loop with the ros2 node, every topic subscribed / without", "×"),
]


def render(results: dict[str, Any], docs: dict[str, str]) -> str:
    """The page for these results; ``docs``: each benchmark's docstring (how it measures)."""
    machine = results.get("machine", {})
    lines = [
        "# Performance",
        "",
        "<!-- Generated by benchmarks/report.py from benchmarks/results.json (make bench writes both); do not edit. -->",
        "",
        "Every figure comes from `make bench` (`.venv/bin/python benchmarks/run.py`, or `--only NAME` for one",
        "benchmark). Timings vary by about ±10 % between runs and the machine's speed drifts by up to 2× in a",
        "day, so comparisons are made side by side in one run (alternated), and each figure comes with the",
        "day it was measured and the *CPU probe* of that run: the seconds a fixed pure-Python loop (10 million",
        "additions, best of 3) took, so that figures of two days can be compared. A row marked *undated* was",
        "measured before results kept their date; `--only NAME` measures it again. Timings never decide a test.",
        "",
        f"Machine of the latest run: Python {machine.get('python', '?')} on {machine.get('cpu', '?')}, "
        f"{machine.get('date', '?')}, CPU probe {_fmt(machine.get('cpu_probe_s'), 's')}.",
        "",
        "| figure | value | benchmark | date | CPU probe |",
        "|---|---|---|---|---|",
    ]
    for bench, path, label, unit in FIGURES:
        result = results.get(bench)
        if not isinstance(result, dict):
            continue
        measured = result.get("measured", {})
        label = label.format_map(result) if "{" in label else label  # a label may name its result's own figures
        lines.append(f"| {label} | {_fmt(_get(result, path), unit)} | `{bench}` | {measured.get('date', 'undated')} | "
                     f"{_fmt(measured.get('cpu_probe_s'), 's')} |")
    lines += ["", "## How each benchmark measures, and against what", ""]
    for bench in sorted({b for b, *_ in FIGURES} & set(results)):
        text = " ".join(docs.get(bench, "").split())
        lines += [f"* `{bench}`: {text}" if text else f"* `{bench}`"]
    lines += ["", "The whole of each result, every run and every process's figure, is in benchmarks/results.json.", ""]
    return "\n".join(lines)


def bench_docs(benches: dict[str, Callable[..., Any]]) -> dict[str, str]:
    """Each benchmark's docstring, by name."""
    return {name: inspect.getdoc(fn) or "" for name, fn in benches.items()}


def write(docs: dict[str, str]) -> Path:
    """Write docs/performance.md from the results file."""
    PAGE.write_text(render(json.loads(RESULTS.read_text()), docs))
    return PAGE


if __name__ == "__main__":
    sys.path.insert(0, str(HERE))
    from run import BENCH_FUNCTIONS

    print(f"wrote {write(bench_docs(BENCH_FUNCTIONS))}")
