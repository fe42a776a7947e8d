"""The camera figure of ``losavoid run --camera``: frames, detections, misses, bearings.

Top row: up to four of the kept frames, spread over the run (the ones nearest the
closest approach first), each with its detection (a cross at the centre, a tag's outline)
or "miss". Bottom: over time, the true body-frame bearing of
the nearest obstacle, the bearing the supervisor read (the filter's, held for the hold
time after the last detection), the pan angle, and a strip of frames: detected, missed,
dropped.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure


def plot_camera(log, run) -> Figure:
    """The figure (not saved, not shown) of a camera run's ``CameraLog`` and ``Run``."""
    import matplotlib.pyplot as plt

    traj = run.trajectory
    fig = plt.figure(figsize=(14, 7.5), constrained_layout=True)
    grid = fig.add_gridspec(3, 4, height_ratios=[1.2, 1.0, 0.25])
    kept = [f for f in log.frames if f.image is not None]
    if kept:
        t_min = run.summary.get("time_of_min_distance") or 0.0
        order = sorted(kept, key=lambda f: abs(f.t - t_min))
        chosen = sorted(order[:1] + _spread([f for f in kept if f is not order[0]], 3),
                        key=lambda f: f.t)  # fmt: skip
    else:
        chosen = []
    for n in range(4):
        ax = fig.add_subplot(grid[0, n])
        ax.set_axis_off()
        if n >= len(chosen):
            continue
        f = chosen[n]
        ax.imshow(f.image[..., ::-1])
        d = f.detection
        if d is None:
            ax.set_title(f"t = {f.t:.2f} s: miss", fontsize=9, color="tab:red")
        else:
            u, v = d.center
            h, w = f.image.shape[:2]
            ax.plot([u], [v], "+", color="yellow", ms=12)
            if d.corners is not None:
                c = np.vstack((d.corners, d.corners[:1]))
                ax.plot(c[:, 0], c[:, 1], color="yellow", lw=1.0)
            ax.set_title(
                f"t = {f.t:.2f} s: bearing {np.degrees(d.bearing):+.1f} deg, "
                f"size {np.degrees(d.size):.1f} deg", fontsize=9,
            )  # fmt: skip
            ax.set_xlim(0, w)
            ax.set_ylim(h, 0)
    t = traj["t"].to_numpy()
    true_b = np.degrees(np.remainder(traj["lambda"] - traj["heading"] + np.pi, 2 * np.pi) - np.pi)
    ax = fig.add_subplot(grid[1, :])
    ax.plot(t, true_b, color="k", lw=1.0, label="true bearing of the nearest obstacle")
    ax.plot(t, np.degrees(traj["camera_bearing"]), color="tab:blue", lw=1.2,
            label="bearing the supervisor read (filter)")  # fmt: skip
    ax.plot(t, np.degrees(traj["pan"]), color="tab:green", lw=1.0, ls="--", label="pan angle")
    on = traj["active"].to_numpy()
    if on.any():
        ax.fill_between(t, 0, 1, where=on, transform=ax.get_xaxis_transform(), color="tab:orange",
                        alpha=0.15, label="avoidance on")  # fmt: skip
    ax.set_ylabel("deg (left positive)")
    ax.legend(loc="best", fontsize=8)
    strip = fig.add_subplot(grid[2, :], sharex=ax)
    for kind, color, y in (("detected", "tab:green", 2), ("missed", "tab:red", 1),
                           ("dropped", "tab:gray", 0)):  # fmt: skip
        ts = [f.t for f in log.frames if _kind(f) == kind]
        strip.plot(ts, [y] * len(ts), "|", color=color, ms=8, label=f"{kind} ({len(ts)})")
    strip.set_yticks([0, 1, 2], ["dropped", "missed", "detected"], fontsize=8)
    strip.set_xlabel("t (s)")
    strip.set_ylim(-0.7, 2.7)
    fig.suptitle(f"{run.scenario.name}: the camera (frames, detections, bearings)")
    return fig


def _kind(frame) -> str:
    if frame.dropped:
        return "dropped"
    return "missed" if frame.detection is None else "detected"


def _spread(frames: list, n: int) -> list:
    if len(frames) <= n:
        return frames
    idx = np.linspace(0, len(frames) - 1, n).round().astype(int)
    return [frames[i] for i in idx]


__all__ = ["plot_camera"]
