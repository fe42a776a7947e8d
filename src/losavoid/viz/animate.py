"""Animation of a run: GIF with Pillow, MP4 when imageio-ffmpeg is installed."""

from __future__ import annotations

from pathlib import Path

import matplotlib

if matplotlib.get_backend().lower() != "agg":
    matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib import animation

from losavoid.scenario import Scenario
from losavoid.viz.plots import plot_snapshot, scene_limits


def _ffmpeg_writer(fps: int) -> animation.AbstractMovieWriter:
    try:
        import imageio_ffmpeg
    except ImportError as err:
        raise RuntimeError(
            "MP4 output needs imageio-ffmpeg: pip install 'losavoid[video]'"
        ) from err
    matplotlib.rcParams["animation.ffmpeg_path"] = imageio_ffmpeg.get_ffmpeg_exe()
    return animation.FFMpegWriter(fps=fps)


def animate_run(
    traj: pd.DataFrame, scenario: Scenario, path: Path, frames: int = 120, fps: int = 15
) -> Path:
    """Write an animation of the run to ``path`` (.gif or .mp4) and return it.

    ``frames`` frames evenly spaced in time; each shows the snapshot at that time.
    """
    path = Path(path)
    if path.suffix == ".mp4":
        writer = _ffmpeg_writer(fps)
    elif path.suffix == ".gif":
        writer = animation.PillowWriter(fps=fps)
    else:
        raise ValueError(f"animation path: unknown format {path.suffix!r} (use .gif or .mp4)")
    fig, ax = plt.subplots(figsize=(6, 6), constrained_layout=True)
    lim = scene_limits(traj, scenario)
    times = np.linspace(float(traj["t"].iloc[0]), float(traj["t"].iloc[-1]), frames)

    def draw(n: int):
        ax.clear()
        plot_snapshot(ax, traj, scenario, float(times[n]), lim)
        return []

    anim = animation.FuncAnimation(fig, draw, frames=frames, blit=False)
    anim.save(path, writer=writer, dpi=80)
    plt.close(fig)
    return path
