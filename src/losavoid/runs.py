"""Run one scenario and save what docs/scenarios.md, "Outputs", names.

``run_scenario`` returns data; ``save_run`` writes ``summary.json``,
``trajectory.parquet`` and ``run.png`` (and ``run.gif`` when asked) into a
folder. Every figure can be redrawn from the saved files.

A run whose state becomes NaN or infinite (a pursuer at 1e300 m/s) raises
:class:`NonFiniteError` naming the first bad step. A run's folder is written
whole: under a staging name, swapped in when every file is there (see
:mod:`losavoid.io.outputs`), under a lock on the folder, so it never mixes two runs.
``summary.json`` is strict JSON: a value that is not finite is ``null``.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from losavoid.io.atomic import dumps_strict
from losavoid.io.outputs import check_folder_target, output_lock, staged_folder
from losavoid.scenario import Scenario, scenario_warnings
from losavoid.sim.engine import engine_methods, simulate

# what a run folder holds; anything else in it makes save_run refuse (it would be lost)
_PANELS = ("snapshot-1", "snapshot-2", "snapshot-3", "snapshot-4", "distance", "eta")
RUN_FILES = frozenset(
    {"summary.json", "scenario.json", "trajectory.parquet", "run.gif", "run.mp4"}
    | {f"{name}.{fmt}" for name in ("run", "camera") for fmt in ("png", "pdf", "svg")}
    | {f"run-{p}.{fmt}" for p in _PANELS for fmt in ("png", "pdf", "svg")}
)


class NonFiniteError(ArithmeticError):
    """The simulated state became NaN or infinite; the message is one line."""


@dataclass
class Run:
    """One simulated scenario: its trajectory (one row per step) and summary metrics."""

    scenario: Scenario
    trajectory: pd.DataFrame
    summary: dict


def first_non_finite(traj: pd.DataFrame) -> str | None:
    """``t = T s (step K): COLUMN = VALUE`` for the first non-finite value, or None."""
    cols = [c for c in traj.columns if traj[c].dtype.kind == "f"]
    values = traj[cols].to_numpy()
    bad = ~np.isfinite(values)
    if not bad.any():
        return None
    step = int(np.flatnonzero(bad.any(axis=1))[0])
    col = cols[int(np.flatnonzero(bad[step])[0])]
    t = traj["t"].iloc[step]
    return f"t = {t:.6g} s (step {step}): {col} = {values[step, cols.index(col)]}"


def run_scenario(scenario: Scenario, seed: int = 0) -> Run:
    """Simulate one scenario (a batch of one) and keep its trajectory.

    Raises :class:`NonFiniteError` if any recorded state is NaN or infinite.
    """
    if scenario.avoidance.method in engine_methods():
        result = simulate(scenario, seeds=seed, record=True)
    else:  # a position-based baseline: the harness, same robot and loop
        from losavoid.experiments.baselines.harness import simulate_scenarios

        result = simulate_scenarios([scenario], seeds=seed, record=True)
    traj = result.trajectory(0)
    where = first_non_finite(traj)
    if where:
        raise NonFiniteError(
            f"{scenario.name}: the simulation became non-finite at {where} "
            "(speeds or positions too large for float64?)"
        )
    summary = {
        "name": scenario.name,
        "seed": seed,
        "safety_distance": scenario.safety_distance,
        "detection_radius": scenario.avoidance.detection_radius,
        **result.summary(0),
        "warnings": scenario_warnings(scenario),
    }
    return Run(scenario, traj, summary)


def _short_thesis_2(avoidance: dict | None = None) -> Scenario:
    """Thesis case 2 cut to two steps (a warm-up), with ``avoidance`` replacing its law's."""
    from losavoid.scenario import load_scenario

    sc = load_scenario("thesis-2")
    d = {**sc.model_dump(mode="json"), "duration": 2 * sc.dt}
    if avoidance is not None:
        d["avoidance"] = avoidance
        d["obstacles"] = [{**o, "radius": 0.2} for o in d["obstacles"]]  # an apparent size
    return Scenario.model_validate(d)


def _warm(group: str) -> list[tuple[str, float]]:
    """Compile (or load) one group of kernels; returns (what, seconds) per kernel.

    A group holds the specialisations of one compiled function: numba's index file is one
    per function, and two processes writing it at once could each drop the other's entry.
    """
    import time

    done = []

    def timed(what: str, job) -> None:
        t = time.perf_counter()
        job()
        done.append((what, time.perf_counter() - t))

    if group == "los":
        sc = _short_thesis_2()
        timed("engine kernel, with trajectory (run)", lambda: simulate(sc, record=True))
        timed("engine kernel, metrics only (sweep, compare)", lambda: simulate(sc, record=False))
    elif group == "los-ttc":
        sc = _short_thesis_2({"method": "los-ttc", "detection_radius": 2.0})
        timed("camera-only law los-ttc, metrics only (compare)", lambda: simulate(sc, record=False))
        timed("camera-only law los-ttc, with trajectory (run)", lambda: simulate(sc, record=True))
    elif group == "harness":
        from losavoid.experiments.baselines.harness import simulate_scenarios

        sc = _short_thesis_2({"method": "none"})
        timed(
            "baselines' compiled loop (none, apf, vo, cbf)",
            lambda: simulate_scenarios([sc], record=False),
        )
    else:
        raise ValueError(f"warm-cache group: {group!r} (los, los-ttc or harness)")
    return done


def warm_cache(harness: bool = True, jobs: int | None = None) -> list[tuple[str, float]]:
    """Compile the kernels a first run needs (or load them), so numba's disk cache holds them.

    The engine's line-of-sight kernel with a trajectory (``losavoid run``) and without one
    (sweeps, ``compare``), the camera-only law ``los-ttc``'s kernel both ways, and with
    ``harness`` the baselines' compiled loop, each on a two-step ``thesis-2``. The groups
    compile in ``jobs`` processes at once (default: one per core, numba compiles on one);
    numba writes each cache file to a temporary name and renames it, so a run that starts
    meanwhile reads a whole file or none. Returns (what, seconds) per kernel.
    """
    import os

    groups = ["los", "los-ttc"] + (["harness"] if harness else [])
    jobs = min(jobs or os.cpu_count() or 1, len(groups))
    if jobs <= 1:
        return [row for g in groups for row in _warm(g)]
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
        return [row for rows in pool.map(_warm, groups) for row in rows]


def save_run(
    run: Run,
    out: Path,
    animate: bool = False,
    video: str = "gif",
    fmt: str = "png",
    dpi: int = 100,
    progress: bool = False,
    *,
    locked: bool = False,
    extra=None,
    panels: bool = False,
) -> list[Path]:
    """Write the run's files into the folder ``out`` (replaced whole); returns the paths.

    The figure is ``run.{fmt}`` (png, pdf or svg) at ``dpi``; ``animate`` adds
    ``run.{video}`` (gif or mp4), with a progress bar when ``progress``.
    ``locked``: the caller already holds :func:`~losavoid.io.outputs.output_lock` on ``out``.
    ``extra``: a function of the staged folder that writes more files there (the camera
    figure of ``run --camera``) and returns their names.
    ``panels``: also each panel alone, ``run-snapshot-1.{fmt}`` ... ``run-distance.{fmt}``,
    ``run-eta.{fmt}`` (:func:`losavoid.viz.plots.plot_panels`). Every file written is returned,
    ``scenario.json`` included.
    Raises :class:`~losavoid.io.outputs.OutputError` (one line) when ``out`` cannot be written.
    """
    import matplotlib.pyplot as plt

    from losavoid.io.trajectory import write_trajectory
    from losavoid.viz.figures import save_figure
    from losavoid.viz.plots import plot_run

    if animate:
        from losavoid.viz.animate import animate_run, check_animation_format

        check_animation_format(f"run.{video}")  # a missing writer fails before any file

    out = Path(out)
    with contextlib.nullcontext() if locked else output_lock(out):
        check_folder_target(out, RUN_FILES)
        with staged_folder(out) as stage:
            (stage / "summary.json").write_text(dumps_strict(run.summary))
            (stage / "scenario.json").write_text(run.scenario.model_dump_json(indent=2) + "\n")
            write_trajectory(run.trajectory, stage / "trajectory.parquet")
            fig = plot_run(run.trajectory, run.scenario, run.summary)
            try:
                save_figure(fig, stage / f"run.{fmt}", dpi=dpi)
            finally:
                plt.close(fig)
            names = ["summary.json", "scenario.json", "trajectory.parquet", f"run.{fmt}"]
            if panels:
                from losavoid.viz.plots import plot_panels

                for name, panel in plot_panels(run.trajectory, run.scenario, run.summary).items():
                    try:
                        save_figure(panel, stage / f"run-{name}.{fmt}", dpi=dpi)
                    finally:
                        plt.close(panel)
                    names.append(f"run-{name}.{fmt}")
            if animate:
                animate_run(run.trajectory, run.scenario, stage / f"run.{video}", progress=progress)
                names.append(f"run.{video}")
            if extra is not None:
                names += extra(stage)
    return [out / n for n in names]
