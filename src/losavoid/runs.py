"""Run one scenario and save what docs/scenarios.md, "Outputs", names.

``run_scenario`` returns data; ``save_run`` writes ``summary.json``,
``trajectory.parquet`` and ``run.png`` (and ``run.gif`` when asked) into a
folder. Every figure can be redrawn from the saved files.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from losavoid.scenario import Scenario, scenario_warnings
from losavoid.sim.engine import simulate


@dataclass
class Run:
    """One simulated scenario: its trajectory (one row per step) and summary metrics."""

    scenario: Scenario
    trajectory: pd.DataFrame
    summary: dict


def run_scenario(scenario: Scenario, seed: int = 0) -> Run:
    """Simulate one scenario (a batch of one) and keep its trajectory."""
    result = simulate(scenario, seeds=seed, record=True)
    summary = {
        "name": scenario.name,
        "seed": seed,
        "safety_distance": scenario.safety_distance,
        "detection_radius": scenario.avoidance.detection_radius,
        **result.summary(0),
        "warnings": scenario_warnings(scenario),
    }
    return Run(scenario, result.trajectory(0), summary)


def save_run(
    run: Run,
    out: Path,
    animate: bool = False,
    video: str = "gif",
    fmt: str = "png",
    dpi: int = 100,
    progress: bool = False,
) -> list[Path]:
    """Write the run's files into ``out`` (created); returns the paths written.

    The figure is ``run.{fmt}`` (png, pdf or svg) at ``dpi``; ``animate`` adds
    ``run.{video}`` (gif or mp4), with a progress bar when ``progress``.
    """
    from losavoid.trajectory_io import write_trajectory
    from losavoid.viz.figures import save_figure
    from losavoid.viz.plots import plot_run

    if animate:
        from losavoid.viz.animate import check_animation_format

        check_animation_format(f"run.{video}")  # a missing writer fails before any file

    out.mkdir(parents=True, exist_ok=True)
    written = []
    summary_path = out / "summary.json"
    summary_path.write_text(json.dumps(run.summary, indent=2) + "\n")
    (out / "scenario.json").write_text(run.scenario.model_dump_json(indent=2) + "\n")
    traj_path = out / "trajectory.parquet"
    write_trajectory(run.trajectory, traj_path)
    fig = plot_run(run.trajectory, run.scenario, run.summary)
    picture = save_figure(fig, out / f"run.{fmt}", dpi=dpi)
    import matplotlib.pyplot as plt

    plt.close(fig)
    written += [summary_path, traj_path, picture]
    if animate:
        from losavoid.viz.animate import animate_run

        written.append(
            animate_run(run.trajectory, run.scenario, out / f"run.{video}", progress=progress)
        )
    return written
