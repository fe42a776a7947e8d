"""The Foxglove layout shipped in ``docs/foxglove-layout.json``, built with ``foxglove.layouts``.

A 3D panel (fixed frame ``world``, every ``/scene/*`` topic on), and plots of
``/losavoid/state``: distance d (m) with the safety distance, eta (rad), the
commanded speed (m/s) and turn rate (rad/s), and avoidance active as a state
track. ``python -m losavoid.foxglove.layout FILE`` rewrites the file.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import foxglove.layouts as fl

from losavoid.foxglove.scene import SCENE_TOPICS, TOPIC_POSE, TOPIC_STATE, TOPIC_TF, WORLD
from losavoid.io import atomic


def _plot(title: str, fields: list[tuple[str, str]]) -> fl.PlotPanel:
    return fl.PlotPanel(
        title=title,
        config=fl.PlotConfig(
            paths=[fl.PlotSeries(value=f"{TOPIC_STATE}.{f}", label=label) for f, label in fields]
        ),
    )


def build_layout() -> fl.Layout:
    """The layout: 3D scene on the left, plots of the state channel on the right."""
    scene = fl.ThreeDeePanel(
        title="losavoid scene",
        config=fl.ThreeDeeConfig(
            fixed_frame=WORLD,
            follow_tf=WORLD,
            topics={
                **{t: fl.BaseRendererSceneUpdateTopicSettings(visible=True) for t in SCENE_TOPICS},
                TOPIC_POSE: fl.BaseRendererPoseTopicSettings(visible=False),
            },
        ),
    )
    plots = fl.SplitContainer(
        direction="column",
        items=[
            fl.SplitItem(content=_plot("d(t), m", [("d", "d: distance to the surface")])),
            fl.SplitItem(content=_plot("eta(t), rad", [("eta", "eta"), ("lambda", "lambda")])),
            fl.SplitItem(
                content=_plot(
                    "commands",
                    [("cmd_speed", "speed, m/s"), ("cmd_turn_rate", "turn rate, rad/s")],
                )
            ),
            fl.SplitItem(
                proportion=0.5,
                content=fl.StateTransitionsPanel(
                    title="avoidance active",
                    config=fl.StateTransitionsConfig(
                        paths=[fl.StateTransitionsSeries(value=f"{TOPIC_STATE}.active")]
                    ),
                ),
            ),
        ],
    )
    tree = fl.TransformTreePanel(title=f"transforms ({TOPIC_TF})")
    return fl.Layout(
        content=fl.SplitContainer(
            direction="row",
            items=[
                fl.SplitItem(
                    proportion=3,
                    content=fl.SplitContainer(
                        direction="column",
                        items=[
                            fl.SplitItem(proportion=4, content=scene),
                            fl.SplitItem(content=tree),
                        ],
                    ),
                ),
                fl.SplitItem(proportion=2, content=plots),
            ],
        )
    )


def layout_json() -> str:
    """The layout as the JSON text Foxglove imports (one trailing newline)."""
    return json.dumps(json.loads(build_layout().to_json()), indent=2) + "\n"


def main(argv: list[str] | None = None) -> None:  # pragma: no cover - maintenance helper
    """Write the layout to the file named on the command line."""
    args = sys.argv[1:] if argv is None else argv
    target = Path(args[0] if args else "docs/foxglove-layout.json")
    atomic.write_text(target, layout_json())


if __name__ == "__main__":  # pragma: no cover
    main()
