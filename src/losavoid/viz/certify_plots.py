"""Pictures of the certificates (matplotlib, Agg; never opens a window).

Each function takes analysis results (``losavoid.certify.reach.ReachResult`` and optional
falsification minima) and writes a PNG; it returns the path.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

from losavoid.viz.figures import DEFAULT_DPI, save_figure

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np


def _save(fig, path: Path, dpi: int = DEFAULT_DPI) -> None:
    """Save atomically (temporary name, then rename; format from the suffix) and close it."""
    save_figure(fig, path, dpi=dpi)
    plt.close(fig)


def plot_attack(
    replayed: dict, path: str | Path, safety_distance: float, title: str, dpi: int = DEFAULT_DPI
) -> Path:
    """The falsifier's witness in the plane (robot, obstacle, closest pair) and d(t).

    ``replayed`` is :func:`losavoid.certify.adversary.replay`'s output (m, s, rad).
    """
    path = Path(path)
    t, rob, obs = replayed["t"], replayed["robot"], replayed["obstacle"]
    d = np.hypot(obs[:, 0] - rob[:, 0], obs[:, 1] - rob[:, 1])
    k = int(np.argmin(d))
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.6), constrained_layout=True)
    ax.plot(rob[:, 0], rob[:, 1], color="C0", lw=0.8, label="robot")
    ax.plot(obs[:, 0], obs[:, 1], color="C3", lw=1.2, label="obstacle")
    ax.plot(rob[0, 0], rob[0, 1], "o", color="C0", ms=4)
    ax.plot(obs[0, 0], obs[0, 1], "o", color="C3", ms=4, label="start")
    ax.plot([rob[k, 0], obs[k, 0]], [rob[k, 1], obs[k, 1]], "k-", lw=1.0, label="closest")
    ax.add_patch(
        plt.Circle((obs[k, 0], obs[k, 1]), safety_distance, fill=False, ls="--", color="k")
    )
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(fontsize=8, loc="best")
    bx.plot(t, d, color="C0")
    bx.axhline(safety_distance, color="k", ls="--", lw=0.8, label="dsf")
    bx.plot(t[k], d[k], "r.", ms=8, label=f"min {replayed['min_distance']:.4f} m")
    bx.set_xlabel("t (s)")
    bx.set_ylabel("separation d (m)")
    bx.legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    _save(fig, path, dpi)
    return path


def plot_value_heatmap(
    res, path: str | Path, title: str | None = None, dpi: int = DEFAULT_DPI
) -> Path:
    """Heatmap of the certified worst-case minimum separation (m) over (eta, d), dsf level set."""
    path = Path(path)
    fig, ax = plt.subplots(figsize=(8, 4.8), constrained_layout=True)
    mesh = ax.pcolormesh(
        res.eta_edges, res.d_edges, res.value, cmap="viridis", shading="flat", rasterized=True
    )
    fig.colorbar(mesh, ax=ax, label="guaranteed min separation (m)")
    ax.contour(
        res.eta_centers,
        res.d_centers,
        res.value,
        levels=[res.safety_distance],
        colors="white",
        linewidths=1.5,
    )
    ax.plot([], [], color="white", label=f"level dsf = {res.safety_distance:g} m")
    ax.axvline(0.5 * math.pi, color="red", lw=0.8, ls="--", label="head-on (eta = pi/2)")
    ax.set_xlabel("eta (rad)")
    ax.set_ylabel("d (m)")
    ax.set_title(
        title or f"certified value, k = {res.gain:.3g} 1/s, Vo_max = {res.obstacle_speed:.3g} m/s"
    )
    ax.legend(loc="lower left", fontsize=8)
    _save(fig, path, dpi)
    return path


def plot_entry_guarantee(
    res,
    path: str | Path,
    falsified_eta: np.ndarray | None = None,
    falsified_min: np.ndarray | None = None,
    title: str | None = None,
    dpi: int = DEFAULT_DPI,
) -> Path:
    """Guaranteed minimum separation (m) vs entry angle at d = R, optional simulated minima."""
    path = Path(path)
    fig, ax = plt.subplots(figsize=(8, 4), constrained_layout=True)
    ax.step(
        res.eta_edges[:-1],
        res.entry_value,
        where="post",
        label="certified, this encounter (until d > R)",
    )
    ax.axhline(
        res.entry_value.min(),
        color="C0",
        ls=":",
        lw=1.0,
        label="certified incl. re-detections (min over entry angles)",
    )
    ax.axhline(res.safety_distance, color="k", ls="--", lw=0.8, label="dsf")
    if falsified_eta is not None and falsified_min is not None:
        ax.plot(
            falsified_eta,
            falsified_min,
            "r.",
            ms=4,
            label="falsifier (simulated minimum over the whole run)",
        )
    ax.set_xlabel("entry angle eta0 (rad)")
    ax.set_ylabel("min separation (m)")
    ax.set_xlim(-math.pi, math.pi)
    ax.set_title(title or res.headline())
    ax.legend(fontsize=8)
    _save(fig, path, dpi)
    return path
