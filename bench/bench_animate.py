"""Animation cost: `run --animate` against a plain run, and against redrawing every frame.

Figures, all from one process on the same data (thesis-2, 120 frames, GIF at 80 dpi):

* plain run: what `losavoid run` does without --animate (simulate, save summary,
  trajectory and run.png);
* animation, artists moved (losavoid.viz.animate.animate_run: the scene is drawn once);
* animation, axes cleared and redrawn every frame (the baseline: how animate_run worked
  before, each frame a full `plot_snapshot`).

The target: the animation costs at most 3 x a plain run.
"""

import tempfile
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib import animation

from losavoid.runs import run_scenario, save_run
from losavoid.scenario import load_scenario
from losavoid.viz.animate import animate_run
from losavoid.viz.plots import plot_snapshot, scene_limits

FRAMES = 120


def redraw_every_frame(traj, scenario, path: Path) -> Path:
    """The baseline: clear the axes and draw the whole snapshot for every frame."""
    fig, ax = plt.subplots(figsize=(6, 6), constrained_layout=True)
    lim = scene_limits(traj, scenario)
    times = np.linspace(float(traj["t"].iloc[0]), float(traj["t"].iloc[-1]), FRAMES)

    def draw(n: int):
        ax.clear()
        plot_snapshot(ax, traj, scenario, float(times[n]), lim)
        return []

    animation.FuncAnimation(fig, draw, frames=FRAMES, blit=False).save(
        path, writer=animation.PillowWriter(fps=15), dpi=80
    )
    plt.close(fig)
    return path


def timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def main() -> None:
    sc = load_scenario("thesis-2")
    run_scenario(sc)  # compile / load the engine once
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        run = run_scenario(sc)
        plain, moved, redrawn = [], [], []
        for i in range(2):  # interleaved, so load changes hit all three alike
            p, m, r = tmp / f"p{i}", tmp / f"m{i}.gif", tmp / f"r{i}.gif"
            plain.append(timed(lambda p=p: save_run(run_scenario(sc), p)))
            moved.append(timed(lambda m=m: animate_run(run.trajectory, sc, m)))
            redrawn.append(timed(lambda r=r: redraw_every_frame(run.trajectory, sc, r)))
    p, m, r = min(plain), min(moved), min(redrawn)
    print(f"thesis-2, {FRAMES} frames, GIF 80 dpi (best of 2, seconds):")
    print(f"  plain run (simulate + files + run.png):  {p:6.2f} s")
    print(f"  animation, artists moved (animate_run):  {m:6.2f} s  = {m / p:4.2f} x plain run")
    print(f"  animation, redrawn every frame (before): {r:6.2f} s  = {r / p:4.2f} x plain run")
    print(f"  speed-up of the animation: {r / m:.1f} x; run --animate = {(p + m) / p:.2f} x run")


if __name__ == "__main__":
    main()
