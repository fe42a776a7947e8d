"""Summaries of sweep results: a metric's mean (or rate) per parameter value, with intervals.

Booleans (``safety_violation``, ``contact``) are summarised as a rate with the Wilson score
interval; numbers as a mean with the Student-t interval (NaN values, e.g.
``time_to_rejoin`` of a robot that never rejoined, are left out and counted in
``n_missing``). Plotting lives in :mod:`losavoid.viz.sweep_plots`.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy import stats

MAX_LEVELS = 40  # more distinct values than this are binned
DEFAULT_BINS = 12


def wilson_interval(successes, n, level: float = 0.95):
    """Wilson score interval (lo, hi) for ``successes`` out of ``n`` (arrays broadcast).

    ``n = 0`` gives (nan, nan).
    """
    k = np.asarray(successes, dtype=float)
    n = np.asarray(n, dtype=float)
    z = stats.norm.ppf(0.5 + level / 2.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        p = k / n
        denom = 1.0 + z * z / n
        centre = (p + z * z / (2.0 * n)) / denom
        half = z * np.sqrt(p * (1.0 - p) / n + z * z / (4.0 * n * n)) / denom
    lo = np.where(n > 0, np.maximum(centre - half, 0.0), np.nan)
    lo = np.where((n > 0) & (k == 0), 0.0, lo)  # exactly 0, not a rounding residue
    hi = np.where(n > 0, np.minimum(centre + half, 1.0), np.nan)
    return lo, hi


def mean_interval(mean, std, n, level: float = 0.95):
    """Student-t interval (lo, hi) for a mean of ``n`` samples with sample std ``std``."""
    mean, std, n = (np.asarray(a, dtype=float) for a in (mean, std, n))
    with np.errstate(invalid="ignore", divide="ignore"):
        t = stats.t.ppf(0.5 + level / 2.0, np.maximum(n - 1.0, 1.0))
        half = np.where(n > 1, t * std / np.sqrt(n), np.nan)
    return mean - half, mean + half


def _levels(values: pd.Series, bins: int | None) -> pd.Series:
    """The grouping key of a parameter column: itself, or bin centres when asked or too many."""
    n_unique = values.nunique(dropna=True)
    numeric = pd.api.types.is_numeric_dtype(values) and not pd.api.types.is_bool_dtype(values)
    if numeric and (bins is not None or n_unique > MAX_LEVELS):
        cut = pd.cut(values, bins or DEFAULT_BINS)
        return cut.map(lambda iv: iv.mid).astype(float)
    return values


def summarize(
    df: pd.DataFrame,
    x: str,
    metric: str,
    y: str | None = None,
    level: float = 0.95,
    bins: int | None = None,
) -> pd.DataFrame:
    """Per value of ``x`` (and ``y``): ``n``, ``value`` (rate or mean), ``lo``, ``hi``.

    Also ``kind`` ("rate" or "mean"), ``n_missing`` (NaN metric values) and the
    interval ``level`` in ``df.attrs``. Sorted by ``x`` (then ``y``).
    """
    for col in (x, y, metric):
        if col is not None and col not in df.columns:
            raise KeyError(f"no column {col!r} in the results (columns: {', '.join(df.columns)})")
    keys = [x] if y is None else [x, y]
    frame = pd.DataFrame({k: _levels(df[k], bins) for k in keys})
    vals = df[metric]
    is_rate = pd.api.types.is_bool_dtype(vals)
    frame["_v"] = vals.astype(float)
    g = frame.groupby(keys, sort=True, observed=True)["_v"]
    out = pd.DataFrame(
        {
            "n": g.count(),
            "n_missing": g.size() - g.count(),
            "value": g.mean(),
            "_std": g.std(ddof=1),
            "_sum": g.sum(),
        }
    ).reset_index()
    if is_rate:
        out["lo"], out["hi"] = wilson_interval(out["_sum"], out["n"], level)
    else:
        out["lo"], out["hi"] = mean_interval(out["value"], out["_std"], out["n"], level)
    out["kind"] = "rate" if is_rate else "mean"
    out = out.drop(columns=["_std", "_sum"])
    out.attrs.update(level=level, metric=metric, x=x, y=y)
    return out
