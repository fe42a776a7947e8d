"""Animation of a run: GIF with Pillow, MP4 when imageio-ffmpeg is installed.

The scene (path, limits, grid, labels, legend) is laid out and drawn once; each
frame restores that picture and draws only the moving artists on it (robot and
obstacle tracks, markers, circles, title), so a frame costs a fraction of a full
redraw. Frames go straight to Pillow (GIF) or imageio-ffmpeg (MP4). A rich
progress bar counts the frames.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from losavoid.io import atomic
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


class _GifSink:
    """Frames (RGB arrays) into a GIF with Pillow, all on one palette.

    The palette (256 colours, Pillow's fast octree) is taken from the ``prime`` frame,
    the last one, which holds every track and marker; each frame is then mapped to it
    without dithering as it arrives (a few ms per frame, where an adaptive palette per
    frame costs tens).
    """

    def __init__(self, path: Path, fps: int):
        self.path, self.fps, self.frames, self.palette = path, fps, [], None

    def prime(self, rgb: np.ndarray) -> None:
        from PIL import Image

        self.palette = Image.fromarray(rgb).quantize(256, method=Image.Quantize.FASTOCTREE)

    def add(self, rgb: np.ndarray) -> None:
        from PIL import Image

        frame = Image.fromarray(rgb)
        self.frames.append(frame.quantize(palette=self.palette, dither=Image.Dither.NONE))

    def close(self) -> None:
        first, *rest = self.frames
        first.save(
            self.path,
            format="GIF",
            save_all=True,
            append_images=rest,
            duration=round(1000 / self.fps),
            loop=0,
        )


class _Mp4Sink:
    """Frames (RGB arrays) into an H.264 MP4 through imageio-ffmpeg's frame writer."""

    def __init__(self, path: Path, fps: int, size: tuple[int, int]):
        import imageio_ffmpeg

        self.gen = imageio_ffmpeg.write_frames(str(path), size, fps=fps, macro_block_size=1)
        self.gen.send(None)

    def prime(self, rgb: np.ndarray) -> None:
        pass

    def add(self, rgb: np.ndarray) -> None:
        self.gen.send(np.ascontiguousarray(rgb).tobytes())

    def close(self) -> None:
        self.gen.close()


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
    check_animation_format(path)
    t = traj["t"].to_numpy()
    x, y, heading = (traj[c].to_numpy() for c in ("x", "y", "heading"))
    active = traj["active"].to_numpy().astype(bool)
    obstacles = [(traj[cx].to_numpy(), traj[cy].to_numpy()) for cx, cy in obstacle_columns(traj)]
    times = np.linspace(float(t[0]), float(t[-1]), frames)
    upto = np.searchsorted(t, times + 1e-9, side="right")  # rows shown in each frame

    fig = Figure(figsize=(6, 6), dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots()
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
            Circle(
                (0, 0), r + scenario.avoidance.detection_radius, fill=False, ls=":", color="gray"
            ),
            Circle((0, 0), r + scenario.safety_distance, color=OBSTACLE_COLOR, alpha=0.15),
        ]
        if r > 0:
            circles.append(Circle((0, 0), r, color=OBSTACLE_COLOR, alpha=0.5))
        for c in circles:
            ax.add_patch(c)
        moving.append((track, mark, circles))
    title = ax.set_title("t = 0.0 s  (avoiding)", fontsize=10)
    ax.set_aspect("equal")
    ax.set_xlim(lim[0], lim[1])
    ax.set_ylim(lim[2], lim[3])
    ax.grid(alpha=0.3)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(loc="upper right", fontsize=8)

    animated = [robot_track, robot_mark, title]
    for track, mark, circles in moving:
        animated += [track, mark, *circles]

    def update(n: int) -> None:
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

    return write_blitted(fig, animated, update, frames, path, fps, progress)


def write_blitted(
    fig: Figure, animated: list, update, frames: int, path: Path, fps: int, progress: bool
) -> Path:
    """Render ``frames`` frames of ``fig`` into ``path`` (.gif or .mp4), atomically.

    The static scene is laid out and drawn once; each frame calls ``update(n)``, restores that
    picture and draws only the ``animated`` artists on it. The file is written under a
    temporary name and renamed when complete; ``progress`` shows a rich bar on stderr.
    """
    # lay out and draw the static scene once, then blit the moving artists on a copy of it
    canvas = fig.canvas
    canvas.draw()
    fig.set_layout_engine("none")
    for a in animated:
        a.set_animated(True)
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    width, height = canvas.get_width_height()

    tmp = atomic.temp_name(path)  # renamed when complete
    sink = _GifSink(tmp, fps) if path.suffix == ".gif" else _Mp4Sink(tmp, fps, (width, height))
    bar = None

    def render(n: int) -> np.ndarray:
        update(n)
        canvas.restore_region(background)
        for a in animated:
            a.axes.draw_artist(a)
        return np.asarray(canvas.buffer_rgba())[..., :3]

    try:
        sink.prime(render(frames - 1))
        if progress:
            from rich.console import Console
            from rich.progress import Progress

            bar = Progress(console=Console(stderr=True), transient=True)
            bar.start()
            task = bar.add_task(f"animating {path.name}", total=frames)
        for n in range(frames):
            sink.add(render(n))
            if bar is not None:
                bar.update(task, completed=n + 1)
        sink.close()
        atomic.commit(tmp, path)
    finally:
        if bar is not None:
            bar.stop()
        tmp.unlink(missing_ok=True)
    return path
