"""Figures of sweep summaries (data from :func:`losavoid.experiments.sweep_stats.summarize`).

* one parameter: the metric's mean (or rate) against it, with its interval band;
* two parameters, ``kind="heatmap"``: a cell per (x, y) coloured by the value,
  annotated with the value and its interval;
* two parameters, ``kind="lines"``: one line (and band) per value of ``y``.
"""

from __future__ import annotations

import matplotlib
import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from losavoid.units import parameter_name_unit

_LABELS = {
    "safety_violation": "safety-violation rate (d < dsf)",
    "contact": "contact rate (d <= 0)",
    "min_distance": "min separation (m)",
    "time_of_min_distance": "time of min separation (s)",
    "avoidance_time": "avoidance time (s)",
    "detection_time": "detection time (s)",
    "max_path_deviation": "max path deviation (m)",
    "final_path_deviation": "final path deviation (m)",
    "time_to_rejoin": "time to rejoin (s)",
}


def parameter_label(path: str) -> str:
    """Axis label of a sweep parameter: its name and unit, e.g. ``avoidance gain k (1/s)``.

    Unknown paths are returned as they are.
    """
    known = parameter_name_unit(path)
    if known is None:
        return path
    name, unit = known
    return name if unit == "-" else f"{name} ({unit})"


def _label(metric: str, kind: str) -> str:
    base = _LABELS.get(metric, metric)
    return base if kind == "mean" or "rate" in base else f"{base} rate"


def _fmt(v) -> str:
    return f"{v:g}" if isinstance(v, float | np.floating) else str(v)


def plot_sweep_summary(
    summary: pd.DataFrame,
    kind: str = "auto",
    title: str | None = None,
    pooled: list[str] | None = None,
    safety_distance: float | None = None,
):
    """Draw a summary; returns a matplotlib Figure (``fig.savefig(path)`` to save it).

    ``pooled``: the sweep's other parameters, averaged over in each point (named under the
    title). ``safety_distance`` (m): drawn as a line on a min-distance plot.
    """
    if pooled:
        note = "pooled over " + ", ".join(parameter_label(p) for p in pooled)
        title = f"{title}\n{note}" if title else note
    x, y, metric = summary.attrs["x"], summary.attrs.get("y"), summary.attrs["metric"]
    level = summary.attrs.get("level", 0.95)
    stat = summary["kind"].iloc[0] if len(summary) else "mean"
    what = _label(metric, stat)
    band = f"{level:.0%} {'Wilson' if stat == 'rate' else 't'} interval"
    if y is not None and kind == "auto":
        kind = "heatmap"
    if y is None or kind == "lines":
        fig = Figure(figsize=(6.4, 4.2), layout="constrained")
        ax = fig.subplots()
        groups = [(None, summary)] if y is None else list(summary.groupby(y, sort=True))
        cmap = matplotlib.colormaps["viridis"]
        for j, (gval, part) in enumerate(groups):
            color = cmap(j / max(1, len(groups) - 1)) if y is not None else "C0"
            label = None if y is None else f"{_fmt(gval)}"
            xs = part[x].to_numpy()
            ax.plot(xs, part["value"], "o-", color=color, label=label, ms=4)
            ax.fill_between(xs, part["lo"], part["hi"], color=color, alpha=0.18, lw=0)
        ax.set_xlabel(parameter_label(x))
        ax.set_ylabel(what)
        if stat == "rate":
            ax.set_ylim(-0.02, 1.02)
        if safety_distance is not None and metric == "min_distance":
            ax.axhline(safety_distance, color="tab:red", ls="--", lw=1.0)
            ax.annotate(
                f"dsf {safety_distance:g} m", (0.01, safety_distance), color="tab:red",
                xycoords=("axes fraction", "data"), fontsize=8, va="bottom",
            )  # fmt: skip
        ax.grid(alpha=0.3)
        if y is not None:  # beside the axes, never over a line
            ax.legend(
                fontsize=8, title=f"{parameter_label(y)}; bands: {band}", title_fontsize=8,
                loc="upper left", bbox_to_anchor=(1.01, 1.0),
            )  # fmt: skip
        else:
            ax.set_title(f"bands: {band}", fontsize=9)
    elif kind == "heatmap":
        xs = sorted(summary[x].unique())
        ys = sorted(summary[y].unique())
        grid = np.full((len(ys), len(xs)), np.nan)
        lo = np.full_like(grid, np.nan)
        hi = np.full_like(grid, np.nan)
        ix = {v: i for i, v in enumerate(xs)}
        iy = {v: i for i, v in enumerate(ys)}
        cols = (summary[c].tolist() for c in (x, y, "value", "lo", "hi"))
        for xv, yv, val, lv, hv in zip(*cols, strict=True):
            i, j = iy[yv], ix[xv]
            grid[i, j], lo[i, j], hi[i, j] = val, lv, hv
        fig = Figure(
            figsize=(max(5.0, 1.1 * len(xs) + 2), max(3.5, 0.7 * len(ys) + 1.8)),
            layout="constrained",
        )
        ax = fig.subplots()
        vmin, vmax = (0.0, 1.0) if stat == "rate" else (np.nanmin(grid), np.nanmax(grid))
        im = ax.imshow(grid, origin="lower", aspect="auto", cmap="magma_r", vmin=vmin, vmax=vmax)
        span = (vmax - vmin) or 1.0
        for i in range(len(ys)):
            for j in range(len(xs)):
                if np.isnan(grid[i, j]):
                    continue
                dark = (grid[i, j] - vmin) / span > 0.55
                ax.text(
                    j,
                    i,
                    f"{grid[i, j]:.2f}\n[{lo[i, j]:.2f}, {hi[i, j]:.2f}]",
                    ha="center",
                    va="center",
                    fontsize=7,
                    color="white" if dark else "black",
                )
        ax.set_xticks(range(len(xs)), [_fmt(v) for v in xs])
        ax.set_yticks(range(len(ys)), [_fmt(v) for v in ys])
        ax.set_xlabel(parameter_label(x))
        ax.set_ylabel(parameter_label(y))
        fig.colorbar(im, ax=ax, label=what)
        ax.set_title(f"cells: value [{band}]", fontsize=9)
    else:
        raise ValueError(f"kind: expected auto, lines or heatmap, got {kind!r}")
    if title:
        fig.suptitle(title, fontsize=11)
    return fig


__all__ = ["parameter_label", "plot_sweep_summary"]
