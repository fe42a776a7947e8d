"""The animation of one swarm world: every robot moving, readable at N = 200.

Each robot is a disc at its true radius (m, equal axes; at least 2 cm so that small robots
stay visible), coloured as in the world figure (by group, or round a colour wheel for one
group), with a short heading tick, and outlined orange while its avoidance is on; goals are
small crosses, walls black segments, obstacles grey discs where they are at that time
(handed in: ``swarm.tracks.obstacle_track``). The title gives the time and how many robots
are avoiding. Written as GIF or MP4 through the run animation's writer
(``viz.animate.write_blitted``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import EllipseCollection, LineCollection
from matplotlib.figure import Figure

from losavoid.viz.animate import check_animation_format, write_blitted
from losavoid.viz.swarm_plots import robot_colours


def animate_world(
    result,
    obstacles: np.ndarray,
    path: Path,
    frames: int = 150,
    fps: int = 15,
    dpi: int = 80,
    progress: bool = False,
) -> Path:
    """Write the animation of a recorded ``SwarmResult`` to ``path`` (.gif or .mp4).

    ``obstacles``: (S, M, 2) the obstacles' positions (m) at the S recorded rows.
    """
    path = Path(path)
    check_animation_format(path)
    traj = result.traj
    if traj is None or len(traj) < 2:
        raise ValueError("animation: the run recorded no poses (run_world(record_every=...))")
    wa = result.arrays
    obs = np.asarray(obstacles, float).reshape(len(traj), -1, 2)
    rows = np.unique(np.linspace(0, len(traj) - 1, min(frames, len(traj))).round().astype(int))
    dt = wa.settings.dt * result.every
    col = robot_colours(wa)
    r = 2 * np.maximum(wa.radius, 0.02)
    tick = np.maximum(wa.radius, 0.1) * 1.6

    fig = Figure(figsize=(7, 7), dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    ax.set_aspect("equal")
    pts = np.vstack([traj[:, :, :2].reshape(-1, 2), wa.goal, wa.walls.reshape(-1, 2)])
    lo, hi = pts.min(axis=0) - 1.0, pts.max(axis=0) + 1.0
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(alpha=0.25)
    ax.scatter(wa.goal[:, 0], wa.goal[:, 1], marker="x", s=10, c=col, linewidths=0.6)
    if len(wa.walls):
        ax.add_collection(LineCollection(wa.walls.reshape(-1, 2, 2), colors="0.1", linewidths=2.5))
    m = obs.shape[1]
    discs = EllipseCollection(r, r, 0.0, units="xy", offsets=traj[0, :, :2],
                              offset_transform=ax.transData, facecolors=col,
                              edgecolors="none", linewidths=2.0)  # fmt: skip
    ax.add_collection(discs)
    ticks = LineCollection(np.zeros((wa.n, 2, 2)), colors="black", linewidths=0.6)
    ax.add_collection(ticks)
    animated = [discs, ticks]
    if m:
        od = 2 * np.maximum(wa.obstacles.radius[0, :m], 0.02)
        obstacle_discs = EllipseCollection(od, od, 0.0, units="xy", offsets=obs[0],
                                           offset_transform=ax.transData, facecolors="0.6",
                                           edgecolors="0.2")  # fmt: skip
        ax.add_collection(obstacle_discs)
        animated.append(obstacle_discs)
    title = ax.set_title("", fontsize=9)
    animated.append(title)
    name = result.summary.get("world", "")

    def update(n: int) -> None:
        s = rows[n]
        xy, heading, active = traj[s, :, :2], traj[s, :, 2], traj[s, :, 3] > 0.5
        discs.set_offsets(xy)
        discs.set_edgecolors(np.where(active[:, None], [[1.0, 0.55, 0.0, 1.0]], [[0, 0, 0, 0]]))
        tip = xy + tick[:, None] * np.column_stack([np.cos(heading), np.sin(heading)])
        ticks.set_segments(np.stack([xy, tip], axis=1))
        if m:
            obstacle_discs.set_offsets(obs[s])
        title.set_text(
            f"{name}: t = {s * dt:.1f} s, {int(active.sum())}/{wa.n} robots avoiding (orange)"
        )

    return write_blitted(fig, animated, update, len(rows), path, fps, progress)


__all__ = ["animate_world"]
