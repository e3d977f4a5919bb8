"""The Foxglove layout for one robot, built with foxglove-sdk's typed layout API (``foxglove.layouts``).

``phasmid layout [--robot R] [--out FILE]`` writes it; ``foxglove/phasmid-layout.json`` is this
for the default robot (a test keeps it current). The same layout serves a recording and the
live view (``phasmid view``): both name their channels ``phasmid/<robot>/<topic>``.

Plot paths follow Foxglove's message-path syntax: the topic, then fields, each with at most one
index or filter. Our topic names do not start with ``/``, so they are quoted, which the syntax
allows for any topic name.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from phasmid.shared.schema.keys import ROOT
from phasmid.shared.settings.config import Config
from phasmid.shared.world import robot as R

from ..options import command

SHIPPED = Path(__file__).resolve().parents[2] / "foxglove" / "phasmid-layout.json"
PLOTTED_LEG = 0  # the leg whose joints, behaviours and spikes the plots show (edit in Foxglove for others)


def path(robot: str, suffix: str, fields: str) -> str:
    """A message path on a topic of ``robot``: ``"phasmid/<robot>/<suffix>".<fields>``."""
    return f'"{ROOT}/{robot}/{suffix}".{fields}'


def plot_paths(robot: str) -> dict[str, list[tuple[str, str]]]:
    """Per plot title: (message path, label). The layout's plots and the test read these."""
    leg = PLOTTED_LEG
    joints = [(path(robot, f"legs/{leg}/command", f"q[{j}]"), f"{name} commanded")
              for j, name in enumerate(R.JOINT_NAMES) if name in ("delta", "beta")]
    joints += [(path(robot, "viz/joints", f"measured[{leg}].{name}"), f"{name} measured") for name in ("delta", "beta")]
    behaviour = [(path(robot, f"legs/{leg}/behaviour", f"{b}.{v}"), f"{b} {v}")
                 for b in ("swing", "stance") for v in ("activity", "reflection")]
    behaviour.append((path(robot, f"legs/{leg}/behaviour", "stroke"), "stroke (sensed, -1 PEP .. +1 AEP)"))
    spikes = [(path(robot, f"legs/{leg}/spikes", f'populations[:]{{name=="{kind}.u"}}.rate'), f"{kind} u rate (Hz)")
              for kind in ("swing", "stance")]
    body = [(path(robot, "sim/pose", f"pose.position.{c}"), f"body {c} (m)") for c in ("x", "y", "z")]
    return {
        f"Leg {leg} joints: commanded vs measured (rad)": joints,
        f"Leg {leg} swing / stance: activity and reflection": behaviour,
        f"Leg {leg} motor primitives: spike rates": spikes,
        "Body position in the world (m)": body,
    }


def build(robot: str) -> Any:
    """The layout (a ``foxglove.layouts.Layout``); ImportError without foxglove-sdk."""
    import foxglove.layouts as fl

    key = f"{ROOT}/{robot}"
    three_d = fl.ThreeDeePanel(
        title="Robot in 3D",
        config=fl.ThreeDeeConfig(
            follow_tf="base", follow_mode="follow-position",
            topics={
                f"{key}/viz/robot": fl.BaseRendererSceneUpdateTopicSettings(visible=True),
                f"{key}/viz/world": fl.BaseRendererSceneUpdateTopicSettings(visible=True),
            },
            layers={"grid": fl.BaseRendererGridLayerSettings(visible=True, instance_id="grid", layer_id="foxglove.Grid",
                                                             label="Grid", frame_id="world", size=20, divisions=40)},
            camera_state=fl.ThreeDeeCameraState(distance=3.0, phi=60.0, theta_offset=45.0, perspective=True),
        ),
    )
    image = fl.ImagePanel(title="Head camera", config=fl.ImageConfig(image_mode=fl.ImageModeConfig(
        image_topic=f"{key}/sim/camera")))
    plots = [fl.PlotPanel(title=title, config=fl.PlotConfig(paths=[fl.PlotSeries(value=p, label=label)
                                                                   for p, label in series]))
             for title, series in plot_paths(robot).items()]
    log = fl.LogPanel(title="Log", config=fl.LogConfig(topic_to_render=f"{key}/viz/log"))
    right = fl.SplitContainer(direction="column", items=[fl.SplitItem(proportion=1, content=c) for c in [image, *plots]])
    left = fl.SplitContainer(direction="column", items=[fl.SplitItem(proportion=3, content=three_d),
                                                        fl.SplitItem(proportion=1, content=log)])
    return fl.Layout(content=fl.SplitContainer(direction="row", items=[fl.SplitItem(proportion=3, content=left),
                                                                       fl.SplitItem(proportion=2, content=right)]))


def layout_json(robot: str) -> str:
    """The layout as the JSON Foxglove imports (Layout > Import from file), indented for review."""
    return json.dumps(json.loads(build(robot).to_json()), indent=1) + "\n"


def main_layout(robot: str, out: str | None) -> int:
    """``phasmid layout``: print the layout, or write it to ``out``."""
    try:
        text = layout_json(robot)
    except ImportError as e:
        print(f"phasmid layout needs the foxglove-sdk package (pip install 'phasmid[view]'): {e}")
        return 2
    if out:
        Path(out).write_text(text)
        print(f"wrote {out}: import it in Foxglove (Layout > Import from file)")
    else:
        print(text, end="")
    return 0


def register(sub: Any) -> None:
    """The ``layout`` command and its options."""
    ly = command(sub, "layout", lambda _cfg, a: main_layout(a.robot or Config().bus.robot, a.out),
                 "the Foxglove layout for a robot (import it in Foxglove)", config=False)
    ly.add_argument("--robot", default=None, help="robot id (default: the configuration's, lauron)")
    ly.add_argument("--out", help="write it here instead of printing it")
