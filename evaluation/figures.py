"""The report's figures, each from ``RunData``; every axis is labelled with its unit."""

from __future__ import annotations

import itertools

import matplotlib

matplotlib.use("Agg")  # headless: figures are rendered to PNG for the report

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Rectangle

from phasmid.shared.world import robot as R

from .metrics import sensed_ground
from .rundata import POSTURE_NAMES, RunData

SWING_COLOUR, STANCE_COLOUR = "tab:orange", "tab:blue"
DETAIL_WINDOW = 8.0  # s of walking shown in the detail plots (behaviours, joints, spikes)
ANNOTATION_SPACING = 2.0  # s at least between two annotated direction changes on the trajectory
MAX_ANNOTATIONS = 15


def _finish_time_stack(fig: Figure, axes: np.ndarray, title: str, legend: bool = True) -> Figure:
    """The common end of a stack of time plots: legend on the top one, time axis at the bottom."""
    if legend:
        axes[0].legend(fontsize=8, loc="upper right")
    axes[-1].set_xlabel("time (s)")
    axes[0].set_title(title)
    fig.tight_layout()
    return fig


def _window(data: RunData) -> tuple[float, float]:
    """A few gait cycles from the start of walking."""
    s = data.series
    start = 0.0
    if len(s.phase_t) and s.walking.any():
        start = float(s.phase_t[np.argmax(s.walking)])
    end = float(s.t[-1]) if len(s.t) else start + DETAIL_WINDOW
    return start, min(end, start + DETAIL_WINDOW)


def trajectory(runs: list[tuple[str, RunData]]) -> Figure:
    """Body path from above: objects, start and end, commanded direction changes."""
    fig, ax = plt.subplots(figsize=(7, 6))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, (label, data) in enumerate(runs):
        s = data.series
        if not len(s.t):
            continue
        c = colours[k % len(colours)]
        ax.plot(s.xyz[:, 0], s.xyz[:, 1], color=c, lw=1.5, label=label)
        ax.plot(*s.xyz[0, :2], "o", color="green", ms=8, label="start" if k == 0 else None)
        ax.plot(*s.xyz[-1, :2], "s", color="red", ms=8, label="end" if k == 0 else None)
        if len(runs) == 1:
            shown, last_t, last_dir = 0, -1e9, ""
            for t, direction, source in data.drive_changes:
                if direction == last_dir or t - last_t < ANNOTATION_SPACING or shown >= MAX_ANNOTATIONS:
                    continue
                i = min(int(np.searchsorted(s.t, t)), len(s.t) - 1)
                ax.plot(*s.xyz[i, :2], ".", color="black", ms=4)
                ax.annotate(f"{t:.0f} s {direction} ({source})", s.xyz[i, :2], fontsize=7, xytext=(4, 4),
                            textcoords="offset points")
                shown, last_t, last_dir = shown + 1, t, direction
        if k == 0:
            for o in s.objects:
                colour = o.get("color", [0.5, 0.5, 0.5, 1.0])[:3]
                if o["shape"] == "box":
                    w, h = o["size"][0], o["size"][1]
                    ax.add_patch(Rectangle((o["position"][0] - w / 2, o["position"][1] - h / 2), w, h, color=colour, alpha=0.5))
                else:
                    ax.add_patch(Circle(o["position"][:2], o["size"][0], color=colour, alpha=0.6))
                ax.annotate(o["name"], o["position"][:2], fontsize=8)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    ax.set_title("Body trajectory (from above)")
    fig.tight_layout()
    return fig


def ground_profile(data: RunData) -> Figure:
    """The ground the sensing node reported (its confident bins of both sides, placed in the world
    by the true pose) over the ground that was there at the same points, along the walk."""
    s = data.series
    xy, sensed, true = sensed_ground(s)
    fig, ax = plt.subplots(figsize=(9, 3.4))
    if len(xy):
        order = np.argsort(xy[:, 0])
        ax.scatter(xy[order, 0], true[order], s=2, color="0.3", label="ground there (world)")
        ax.scatter(xy[:, 0], sensed, s=2, alpha=0.25, color="tab:green", label="sensed (confident bins)")
        ax.legend(loc="upper left", fontsize=8)
    ax.set_xlabel("world x (m)")
    ax.set_ylabel("ground height (m)")
    ax.set_title("Ground sensed ahead (ground/profile) and the ground met")
    fig.tight_layout()
    return fig


def footfall(data: RunData) -> Figure:
    """Gait diagram: stance as bars per leg over time."""
    s = data.series
    fig, ax = plt.subplots(figsize=(9, 3.2))
    if len(s.phase_t) > 1:
        dt = float(np.median(np.diff(s.phase_t)))
        for i in range(R.LEG_COUNT):
            stance = ~s.swing[:, i]
            edges = np.flatnonzero(np.diff(np.r_[0, stance.astype(int), 0]))
            bars = [(s.phase_t[a], (b - a) * dt) for a, b in zip(edges[::2], edges[1::2], strict=True)]
            ax.broken_barh(bars, (i - 0.4, 0.8), color=STANCE_COLOUR)
    ax.set_yticks(range(R.LEG_COUNT), [f"{i} {n.replace('_', ' ')}" for i, n in enumerate(R.LEG_NAMES)])
    ax.set_xlabel("time (s)")
    ax.set_ylabel("leg (stance bars)")
    ax.set_title("Footfall diagram (stance = bar, swing = gap)")
    ax.invert_yaxis()
    fig.tight_layout()
    return fig


def behaviours(data: RunData) -> Figure:
    """The paper's behaviour plot: motivation, activity and reflection of swing and stance of
    the chosen leg, stacked, over the first gait cycles; below, over the whole run, the posture
    behaviours (activity solid, reflection dashed) and the posture height each leg is given."""
    posture = len(data.posture_t) > 0
    rows = 5 if posture else 3
    fig = plt.figure(figsize=(9, 9.0 if posture else 5.5))
    grid = fig.add_gridspec(rows, 1, height_ratios=[1.0] * rows)
    top = fig.add_subplot(grid[0])
    axes = [top] + [fig.add_subplot(grid[k], sharex=top) for k in (1, 2)]
    lt = data.legs.get(data.leg)
    a, b = _window(data)
    for row, (ax, name) in enumerate(zip(axes, ("motivation", "activity", "reflection"), strict=True)):
        if lt is not None:
            sel = (lt.t >= a) & (lt.t <= b)
            ax.plot(lt.t[sel], lt.swing[sel, row], color=SWING_COLOUR, label="swing")
            ax.plot(lt.t[sel], lt.stance[sel, row], color=STANCE_COLOUR, label="stance")
        ax.set_ylabel(f"{name} (0-1)")
        ax.set_ylim(-0.05, 1.05)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="upper right")
    axes[2].set_xlabel("time (s)")
    axes[0].set_title(f"Leg {data.leg} swing and stance behaviours" + (", and the posture behaviours" if posture else ""))
    if posture:
        pa = fig.add_subplot(grid[3])
        colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
        for k, name in enumerate(POSTURE_NAMES):
            pa.plot(data.posture_t, data.posture[:, k], color=colours[k + 2], lw=1, label=f"{name} activity")
            pa.plot(data.posture_t, data.posture[:, 3 + k], color=colours[k + 2], lw=1, ls="--", label=f"{name} reflection")
        pa.set_ylabel("posture (0-1)")
        pa.set_ylim(-0.05, 1.05)
        pa.grid(alpha=0.3)
        pa.legend(fontsize=7, loc="upper right", ncol=3)
        ha = fig.add_subplot(grid[4], sharex=pa)
        for leg in range(data.heights.shape[1]):
            ha.plot(data.heights_t, data.heights[:, leg] * R.LIFT_UNIT_M * 100, lw=1, label=f"leg {leg}")
        ha.set_ylabel("leg height (cm)")
        ha.set_xlabel("time (s), whole run")
        ha.grid(alpha=0.3)
        ha.legend(fontsize=7, loc="upper right", ncol=6)
        plt.setp(pa.get_xticklabels(), visible=False)
    for ax in axes[:2]:
        plt.setp(ax.get_xticklabels(), visible=False)
    fig.tight_layout()
    return fig


def pattern_timeline(data: RunData) -> Figure:
    """Activity of each coordination pattern over the run (the active one is the top trace)."""
    fig, ax = plt.subplots(figsize=(9, 2.6))
    for name, v in data.patterns.items():
        if len(v):
            ax.plot(data.patterns_t, v[:, 1], label=f"{name} activity")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("activity (0-1)")
    ax.set_ylim(-0.05, 1.05)
    ax.set_title("Coordination patterns")
    ax.legend(fontsize=8, loc="upper right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def joints(data: RunData) -> Figure:
    """Joint angles of the chosen leg: commanded (from its spiking primitives) and measured."""
    fig, axes = plt.subplots(4, 1, figsize=(9, 6.5), sharex=True)
    a, b = _window(data)
    for j, (ax, name) in enumerate(zip(axes, R.JOINT_NAMES, strict=True)):
        if len(data.commands):
            sel = (data.commands_t >= a) & (data.commands_t <= b)
            ax.plot(data.commands_t[sel], data.commands[sel, j], color="tab:red", lw=1, label="commanded")
        if len(data.joints):
            sel = (data.joints_t >= a) & (data.joints_t <= b)
            ax.plot(data.joints_t[sel], data.joints[sel, j], color="black", lw=1, ls="--", label="measured")
        ax.set_ylabel(f"{name} (rad)")
        ax.grid(alpha=0.3)
    return _finish_time_stack(fig, axes, f"Leg {data.leg} joints, commanded vs measured")


def motor_spikes(data: RunData) -> Figure:
    """Population rates of the chosen leg's motor primitives."""
    fig, axes = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    a, b = _window(data)
    sel = (data.spikes_t >= a) & (data.spikes_t <= b)
    for ax, kind in zip(axes, ("swing", "stance"), strict=True):
        for name, v in data.spikes.items():
            if name.startswith(kind + "."):
                ax.plot(data.spikes_t[sel], v[sel], lw=1, label=name.split(".", 1)[1])
        ax.set_ylabel(f"{kind} rate (Hz)")
        ax.legend(fontsize=7, loc="upper right", ncol=5)
        ax.grid(alpha=0.3)
    # each panel has its own legend (the populations differ)
    return _finish_time_stack(fig, axes, f"Leg {data.leg} motor primitives: mean population rates", legend=False)


def braitenberg(data: RunData) -> Figure:
    """The 8 Braitenberg neurons (spike raster) with the camera's red fractions above."""
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True, gridspec_kw={"height_ratios": [1, 2]})
    t = data.brait_t
    if len(t):
        top.plot(t, data.brait_red[:, 0], label="red, left half")
        top.plot(t, data.brait_red[:, 1], label="red, right half")
        top.legend(fontsize=8, loc="upper right")
        for n in range(8):
            ticks = t[data.brait_spikes[:, n] > 0]
            bottom.plot(ticks, np.full(len(ticks), n), "|", ms=6, color="black")
    top.set_ylabel("red fraction (0-1)")
    top.set_title("Braitenberg vehicle: camera input and spikes")
    top.grid(alpha=0.3)
    bottom.set_yticks(range(8), ["0 red L", "1 red R", "2 red L", "3 red R", "4 bias", "5 go-on", "6 out L", "7 out R"])
    bottom.set_ylabel("neuron (spikes)")
    bottom.set_xlabel("time (s)")
    fig.tight_layout()
    return fig


def phases(runs: list[tuple[str, dict]]) -> Figure:
    """Phase of each leg relative to leg 0 (fraction of its cycle), one bar group per run."""
    fig, ax = plt.subplots(figsize=(7, 3.2))
    width = 0.8 / max(1, len(runs))
    for k, (label, metrics) in enumerate(runs):
        values = [metrics.get(f"phase_{i}", np.nan) for i in range(1, R.LEG_COUNT)]
        ax.bar(np.arange(1, R.LEG_COUNT) + k * width, values, width=width, label=label)
    ax.set_xticks(np.arange(1, R.LEG_COUNT) + width * (len(runs) - 1) / 2, [f"leg {i}" for i in range(1, R.LEG_COUNT)])
    ax.set_ylabel("phase re. leg 0 (cycles)")
    ax.set_xlabel("leg (index)")
    ax.set_ylim(0, 1)
    ax.set_title("Inter-leg phases")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    return fig


def _swing_starts(sw: np.ndarray, t: np.ndarray, leg: int) -> np.ndarray:
    """Times (s) at which ``leg`` lifts off."""
    lifts = np.flatnonzero(np.diff(sw[:, leg].astype(int)) == 1) + 1
    return t[lifts]


def relative_phases(sw: np.ndarray, t: np.ndarray, reference: int, other: int) -> np.ndarray:
    """For every step cycle of ``reference`` (one lift-off to the next), where in it (0 … 1) the
    lift-offs of ``other`` fall."""
    ref, oth = _swing_starts(sw, t, reference), _swing_starts(sw, t, other)
    out = [(x - a) / (b - a) for a, b in itertools.pairwise(ref) for x in oth if a <= x < b and b > a]
    return np.asarray(out)


def coupled_pair(disabled: list[int]) -> tuple[int, int] | None:
    """The two remaining legs on the side of a lost leg: front and hind around a lost middle leg
    (the amputee's direct coupling), else the two that remain."""
    if not disabled:
        return None
    lost = disabled[0]
    side = [i for i in range(lost % 2, R.LEG_COUNT, 2) if i not in disabled]
    return (side[0], side[1]) if len(side) == 2 else None


def coordination(data: RunData, metrics: dict) -> Figure:
    """Legs in stance over time, duty factor per leg, the coordination strengths, and with a leg
    lost the phase of the two remaining legs of its side relative to each other."""
    s = data.series
    pair = coupled_pair(s.disabled)
    fig, axes = plt.subplots(1, 3 if pair else 2, figsize=(12 if pair else 9, 3.2),
                             gridspec_kw={"width_ratios": [2, 1, 1] if pair else [2, 1]})
    ax = axes[0]
    walking = s.walking if len(s.walking) else np.zeros(0, dtype=bool)
    if walking.any():
        sw, t = s.swing[walking], s.phase_t[walking]
        legs = [i for i in range(R.LEG_COUNT) if i not in s.disabled]
        standing = (~sw[:, legs]).sum(axis=1)
        ax.plot(t, standing, color=STANCE_COLOUR, lw=0.8)
        ax.axhline(float(standing.mean()), color="k", ls="--", lw=0.8, label=f"mean {standing.mean():.2f}")
        ax.legend(fontsize=8, loc="lower right")
    ax.set_ylim(0, R.LEG_COUNT + 0.5)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("legs in stance (count)")
    ax.set_title(f"tripod {metrics.get('tripod_coordination', float('nan')):.2f}, "
                 f"tetrapod {metrics.get('tetrapod_coordination', float('nan')):.2f}")
    ax = axes[1]
    duty = [metrics.get(f"duty_factor_{i}", np.nan) for i in range(R.LEG_COUNT)]
    ax.bar(range(R.LEG_COUNT), duty, color=STANCE_COLOUR)
    ax.set_xticks(range(R.LEG_COUNT))
    ax.set_xlabel("leg (index)")
    ax.set_ylabel("duty factor (fraction)")
    ax.set_ylim(0, 1)
    ax.set_title(f"mean {metrics.get('duty_factor_mean', float('nan')):.2f}")
    if pair and walking.any():
        ax = axes[2]
        ph = relative_phases(s.swing[walking], s.phase_t[walking], *pair)
        ax.hist(ph, bins=20, range=(0, 1), color=SWING_COLOUR)
        strength = float(abs(np.exp(2j * np.pi * ph).mean())) if len(ph) else 0.0
        ax.set_xlabel(f"lift-off of leg {pair[1]} in leg {pair[0]}'s cycle (fraction)")
        ax.set_ylabel("steps (count)")
        ax.set_title(f"coupling around lost leg {s.disabled[0]}: R = {strength:.2f}")
    fig.tight_layout()
    return fig


def coordination_compare(runs: list[tuple[str, dict]]) -> Figure:
    """Mean legs in stance, duty factor and coordination strengths of several runs side by side."""
    names = ("legs_in_stance_mean", "duty_factor_mean", "tripod_coordination", "tetrapod_coordination")
    fig, axes = plt.subplots(1, len(names), figsize=(12, 3))
    for ax, name in zip(axes, names, strict=True):
        values = [metrics.get(name, np.nan) for _label, metrics in runs]
        ax.bar(range(len(runs)), values, color=[f"C{k}" for k in range(len(runs))])
        ax.set_xticks(range(len(runs)), [label for label, _m in runs], fontsize=7)
        ax.set_title(name.replace("_", " "), fontsize=9)
        legs = name == "legs_in_stance_mean"
        ax.set_ylim(0, R.LEG_COUNT if legs else 1)
        ax.set_ylabel("legs (count)" if legs else "strength (fraction)")
        ax.set_xlabel("run (name)")
    fig.tight_layout()
    return fig
