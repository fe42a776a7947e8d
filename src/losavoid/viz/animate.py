"""Animation of a run: GIF with Pillow, MP4 when imageio-ffmpeg is installed.

The scene (path, limits, grid, labels) is drawn once; each frame only moves the
artists (robot and obstacle tracks, markers, circles, title), so a frame costs a
fraction of a full redraw. A rich progress bar counts the frames.
"""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib

if matplotlib.get_backend().lower() != "agg":
    matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib import animation

from losavoid.scenario import Scenario
from losavoid.viz.plots import (
    OBSTACLE_COLOR,
    ROBOT_COLOR,
    heading_marker,
    obstacle_columns,
    path_points,
    scene_limits,
)

VIDEO_HINT = "MP4 output needs imageio-ffmpeg: pip install 'losavoid[video]'"


def check_animation_format(path: str | Path) -> None:
    """Raise (ValueError: unknown suffix; RuntimeError: missing writer) before any work."""
    suffix = Path(path).suffix
    if suffix not in (".gif", ".mp4"):
        raise ValueError(f"animation path: unknown format {suffix!r} (use .gif or .mp4)")
    if suffix == ".mp4":
        try:
            import imageio_ffmpeg  # noqa: F401
        except ImportError:
            raise RuntimeError(VIDEO_HINT) from None


def _writer(path: Path, fps: int) -> animation.AbstractMovieWriter:
    check_animation_format(path)
    if path.suffix == ".gif":
        return animation.PillowWriter(fps=fps)
    import imageio_ffmpeg

    matplotlib.rcParams["animation.ffmpeg_path"] = imageio_ffmpeg.get_ffmpeg_exe()
    return animation.FFMpegWriter(fps=fps)


def animate_run(
    traj: pd.DataFrame,
    scenario: Scenario,
    path: Path,
    frames: int = 120,
    fps: int = 15,
    dpi: int = 80,
    progress: bool = False,
) -> Path:
    """Write an animation of the run to ``path`` (.gif or .mp4) and return it.

    ``frames`` frames evenly spaced in time (s); each shows everything up to its
    time, as :func:`losavoid.viz.plots.plot_snapshot` does. ``progress`` shows a
    rich progress bar on stderr.
    """
    path = Path(path)
    writer = _writer(path, fps)
    t = traj["t"].to_numpy()
    x, y, heading = (traj[c].to_numpy() for c in ("x", "y", "heading"))
    active = traj["active"].to_numpy().astype(bool)
    obstacles = [(traj[cx].to_numpy(), traj[cy].to_numpy()) for cx, cy in obstacle_columns(traj)]
    times = np.linspace(float(t[0]), float(t[-1]), frames)
    upto = np.searchsorted(t, times + 1e-9, side="right")  # rows shown in each frame

    fig, ax = plt.subplots(figsize=(6, 6), constrained_layout=True)
    lim = scene_limits(traj, scenario)
    pts = path_points(scenario, traj)
    if len(pts):
        ax.plot(pts[:, 0], pts[:, 1], "k--", lw=0.8, alpha=0.6, label="path")
    (robot_track,) = ax.plot([], [], color=ROBOT_COLOR, lw=1.5, label="robot")
    (robot_mark,) = ax.plot([], [], ls="none", color=ROBOT_COLOR, ms=12)
    moving = []
    for j, ob in enumerate(scenario.obstacles):
        (track,) = ax.plot(
            [], [], color=OBSTACLE_COLOR, lw=1.0, alpha=0.7, label="obstacle" if j == 0 else None
        )
        (mark,) = ax.plot([], [], "*", color=OBSTACLE_COLOR, ms=12)
        r = ob.radius
        circles = [
            plt.Circle(
                (0, 0), r + scenario.avoidance.detection_radius, fill=False, ls=":", color="gray"
            ),
            plt.Circle((0, 0), r + scenario.safety_distance, color=OBSTACLE_COLOR, alpha=0.15),
        ]
        if r > 0:
            circles.append(plt.Circle((0, 0), r, color=OBSTACLE_COLOR, alpha=0.5))
        for c in circles:
            ax.add_patch(c)
        moving.append((track, mark, circles))
    title = ax.set_title("", fontsize=10)
    ax.set_aspect("equal")
    ax.set_xlim(lim[0], lim[1])
    ax.set_ylim(lim[2], lim[3])
    ax.grid(alpha=0.3)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(loc="upper right", fontsize=8)

    def draw(n: int):
        k = max(int(upto[n]), 1)
        robot_track.set_data(x[:k], y[:k])
        robot_mark.set_data([x[k - 1]], [y[k - 1]])
        robot_mark.set_marker(heading_marker(float(heading[k - 1])))
        for (ox, oy), (track, mark, circles) in zip(obstacles, moving, strict=True):
            track.set_data(ox[:k], oy[:k])
            mark.set_data([ox[k - 1]], [oy[k - 1]])
            for c in circles:
                c.center = (ox[k - 1], oy[k - 1])
        title.set_text(f"t = {times[n]:.1f} s" + ("  (avoiding)" if active[k - 1] else ""))
        return []

    anim = animation.FuncAnimation(fig, draw, frames=frames, blit=False)
    tmp = path.with_name(f".{path.stem}.partial{path.suffix}")  # renamed when complete
    try:
        if progress:
            from rich.console import Console
            from rich.progress import Progress

            with Progress(console=Console(stderr=True), transient=True) as bar:
                task = bar.add_task(f"animating {path.name}", total=frames)
                anim.save(
                    tmp,
                    writer=writer,
                    dpi=dpi,
                    progress_callback=lambda i, n: bar.update(task, completed=i + 1),
                )
        else:
            anim.save(tmp, writer=writer, dpi=dpi)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
        plt.close(fig)
    return path
