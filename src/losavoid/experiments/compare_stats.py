"""The benchmark's statistics per cell: Wilson rates and paired McNemar tests (Holm).

A cell is one (encounter, speed ratio); ``res`` is the per-trial table of ``losavoid
compare`` (one row per method, cell and trial; methods paired on the same trials).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from losavoid.experiments.sweep_stats import wilson_interval


def mcnemar_pairs(res: pd.DataFrame, focus: str, metric: str = "safety_violation") -> pd.DataFrame:
    """Per cell and other method: discordant counts and exact McNemar p, Holm across cells.

    ``b``: trials where ``focus`` fails (``metric`` true) and the other does not;
    ``c``: the reverse. ``p``: the exact (binomial) McNemar test of ``b`` vs
    ``c``; ``p_holm``: Holm-adjusted across the cells, per other method.
    """
    from statsmodels.stats.contingency_tables import mcnemar
    from statsmodels.stats.multitest import multipletests

    keys = ["encounter", "speed_ratio", "trial"]
    f = res[res.method == focus].set_index(keys)[metric]
    rows = []
    for other in dict.fromkeys(res["method"]):
        if other == focus:
            continue
        o = res[res.method == other].set_index(keys)[metric]
        both = pd.concat([f.rename("f"), o.rename("o")], axis=1, join="inner")
        for (enc, ratio), g in both.groupby(level=[0, 1], sort=False):
            fa, oa = g["f"].to_numpy(bool), g["o"].to_numpy(bool)
            b, c = int(np.sum(fa & ~oa)), int(np.sum(~fa & oa))
            table = [[int(np.sum(fa & oa)), b], [c, int(np.sum(~fa & ~oa))]]
            p = float(mcnemar(table, exact=True).pvalue) if b + c else 1.0
            rows.append({"method": other, "encounter": enc, "speed_ratio": ratio, "n": len(g),
                         "b": b, "c": c, "p": p})  # fmt: skip
    out = pd.DataFrame(rows)
    if len(out):
        out["p_holm"] = np.nan
        for _m, idx in out.groupby("method").groups.items():
            out.loc[idx, "p_holm"] = multipletests(out.loc[idx, "p"], method="holm")[1]
    return out


def cell_rates(res: pd.DataFrame, metric: str = "safety_violation") -> pd.DataFrame:
    """Per method and cell: n, k, rate and Wilson 95 % interval of ``metric``."""
    rows = []
    for (m, enc, ratio), g in res.groupby(["method", "encounter", "speed_ratio"], sort=False):
        k, n = int(g[metric].sum()), len(g)
        lo, hi = (float(v) for v in wilson_interval(k, n))  # 95 %
        rows.append({"method": m, "encounter": enc, "speed_ratio": ratio, "n": n, "k": k,
                     "rate": k / n, "low": lo, "high": hi})  # fmt: skip
    return pd.DataFrame(rows)


__all__ = ["cell_rates", "mcnemar_pairs", "wilson_interval"]
