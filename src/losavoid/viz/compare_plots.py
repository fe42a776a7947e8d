"""The comparison's per-cell pictures: rates with their Wilson 95 % intervals and n.

One panel per encounter (static, head-on, each crossing, overtaking,
overtaken, pursuer): the speed ratio on x, a method's rate in that cell on y
with its interval as an error bar; the panel's title gives the trials per
method and cell. Nothing is pooled across cells.
"""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd


def plot_cells(
    res: pd.DataFrame, rates: dict[str, pd.DataFrame], out: Path, caption: str = ""
) -> list[Path]:
    """``compare-cells.png`` (violation of dsf) and ``compare-contact.png`` (contact).

    ``rates``: per metric (``safety_violation``, ``contact``) the cell table of
    ``losavoid.experiments.compare_stats.cell_rates`` (method, encounter, speed_ratio, n,
    rate, low, high); ``res`` gives the order of encounters and methods.
    """
    return [
        _panels(res, rates["safety_violation"], "separation < dsf",
                out / "compare-cells.png", caption),
        _panels(res, rates["contact"], "contact (separation <= 0)",
                out / "compare-contact.png", caption),
    ]  # fmt: skip


def _panels(res, rates, ylabel, path, caption) -> Path:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from losavoid.viz.figures import save_figure

    encounters = list(dict.fromkeys(res["encounter"]))
    methods = list(dict.fromkeys(res["method"]))
    cols = min(4, len(encounters))
    rows = math.ceil(len(encounters) / cols)
    fig, axes = plt.subplots(
        rows, cols, figsize=(3.2 * cols, 2.5 * rows + 0.9), squeeze=False, sharey=True
    )
    colours = plt.get_cmap("tab10" if len(methods) <= 10 else "tab20")
    width = 0.6 / max(len(methods), 1)
    for ax, enc in zip(axes.flat, encounters, strict=False):
        g = rates[rates.encounter == enc]
        ratios = sorted(g["speed_ratio"].unique())
        pos = {r: i for i, r in enumerate(ratios)}
        for j, m in enumerate(methods):
            h = g[g.method == m]
            if not len(h):
                continue
            x = [pos[r] + (j - (len(methods) - 1) / 2) * width for r in h["speed_ratio"]]
            err = [h["rate"] - h["low"], h["high"] - h["rate"]]
            ax.errorbar(x, h["rate"], yerr=err, fmt="o", ms=3, lw=1, capsize=1.5,
                        color=colours(j % 20), label=m)  # fmt: skip
        ax.set_xticks(range(len(ratios)), [f"{r:g}" for r in ratios])
        n = sorted(set(g["n"]))
        ax.set_title(f"{enc}  (n = {'/'.join(map(str, n))})", fontsize=8)
        ax.set_ylim(-0.03, 1.03)
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=7)
    for ax in list(axes.flat)[len(encounters) :]:
        ax.set_visible(False)
    for ax in axes[:, 0]:
        ax.set_ylabel(f"{ylabel}\n(share of trials)", fontsize=7)
    for ax in axes[-1, :]:
        ax.set_xlabel("obstacle speed / robot speed", fontsize=7)
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", ncol=min(len(methods), 7), fontsize=7)
    if caption:
        fig.text(0.01, 0.005, caption, fontsize=5, wrap=True)
    fig.tight_layout(rect=(0, 0.04, 1, 1 - 0.35 / rows))
    p = save_figure(fig, path, dpi=110)
    plt.close(fig)
    return p


__all__ = ["plot_cells"]
