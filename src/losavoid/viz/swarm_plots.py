"""The figure of one swarm world: every robot's path, its footprint at the end, walls, obstacles.

Readable at N = 200: paths are thin translucent lines coloured by the robot's
group (flow, side), footprints are drawn at their true radius (m, equal axes),
robots that touched anything are outlined red and deadlocked ones boxed, and
the title states the world's outcome.
"""

from __future__ import annotations

import numpy as np
from matplotlib.collections import EllipseCollection, LineCollection
from matplotlib.figure import Figure


def robot_colours(wa):
    """One colour per robot: by group (flow, side), or round a colour wheel for one group
    (a circle swap), so that neighbours are told apart."""
    groups = wa.layout.group
    colours = np.array(["tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown",
                        "tab:pink", "tab:olive", "tab:cyan"])  # fmt: skip
    if len(np.unique(groups)) > 1:
        return colours[groups % len(colours)]
    from matplotlib import colormaps

    return colormaps["twilight"](np.arange(wa.n) / max(wa.n, 1))


def world_figure(result, width: float = 8.0) -> Figure:
    """A ``Figure`` of a ``swarm.world.SwarmResult`` (recorded: ``run_world(record_every=...)``)."""
    wa, robots, s = result.arrays, result.robots, result.summary
    fig = Figure(figsize=(width, width), layout="constrained")
    ax = fig.add_subplot()
    ax.set_aspect("equal")
    col = robot_colours(wa)
    traj = result.traj
    if traj is not None and len(traj) > 1:
        segs = np.transpose(traj[:, :, :2], (1, 0, 2))  # (N, S, 2)
        lw, alpha = (1.2, 0.7) if wa.n <= 20 else ((0.7, 0.5) if wa.n <= 60 else (0.4, 0.35))
        ax.add_collection(LineCollection(list(segs), colors=col, linewidths=lw, alpha=alpha))
        end = traj[-1, :, :2]
    else:
        end = result.final_pose[:, :2]
    start, goal = wa.layout.start[:, :2], wa.goal
    ax.scatter(goal[:, 0], goal[:, 1], marker="x", s=12, c=col, linewidths=0.8, label="goal")
    ax.scatter(start[:, 0], start[:, 1], marker="o", s=8, facecolors="none", edgecolors=col,
               linewidths=0.6, label="start")  # fmt: skip
    r = np.maximum(wa.radius, 0.02)
    touched = (robots["rr_contact"] | robots["ro_contact"]).to_numpy()
    edge = np.where(touched, "red", "black")
    ax.add_collection(EllipseCollection(2 * r, 2 * r, 0.0, units="xy", offsets=end,
                                        offset_transform=ax.transData, facecolors=col,
                                        edgecolors=edge, linewidths=0.8, alpha=0.9))  # fmt: skip
    dead = robots["deadlock"].to_numpy()
    if dead.any():
        ax.scatter(end[dead, 0], end[dead, 1], marker="s", s=40, facecolors="none",
                   edgecolors="black", linewidths=1.0, label="deadlocked (stuck)")  # fmt: skip
    ob = wa.obstacles
    m = int(ob.n_obs[0])
    if m:
        d = 2 * np.maximum(ob.radius[0, :m], 0.02)
        ax.add_collection(EllipseCollection(d, d, 0.0, units="xy", offsets=ob.start[0, :m],
                                            offset_transform=ax.transData, facecolors="0.6",
                                            edgecolors="0.2"))  # fmt: skip
    if len(wa.walls):
        ax.add_collection(LineCollection(wa.walls.reshape(-1, 2, 2), colors="0.1", linewidths=2.5))
    pts = np.vstack([start, goal, end, wa.walls.reshape(-1, 2)])
    lo, hi = pts.min(axis=0) - 1.0, pts.max(axis=0) + 1.0
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    t_all = f"all by {s['time_all']:.1f} s" if s["all_arrived"] else "not all"
    ax.set_title(
        f"{s['world']} ({s['label']}, seed {s['seed']}): "
        f"{s['arrived']}/{s['robots']} arrived ({t_all}), {s['contact_robots']} touched "
        f"(red outline), {s['deadlocked_robots']} deadlocked",
        fontsize=9,
    )
    ax.legend(loc="upper right", fontsize=7, markerscale=1.5)
    return fig


__all__ = ["robot_colours", "world_figure"]
