"""A sweep's scenario warnings: each grid point's (and the base's) lines, said once each.

A sweep runs many scenarios; a value that looks like a unit mistake, or an encounter the
law is known to lose (:func:`losavoid.scenario.scenario_warnings`), is reported per point
before the trials run, with the point's parameters, so a sweep of obstacle speeds says which
speeds the benchmark measured the law losing. Only the first trial of each point is built
(random axes take that trial's draw); a sweep of more than ``max_points`` points is sampled
evenly.
"""

from __future__ import annotations

import numpy as np

from losavoid.experiments.overrides import build_scenario
from losavoid.experiments.sweep_spec import SweepSpecError
from losavoid.experiments.trials import SweepPlan, trial_parameters
from losavoid.scenario import scenario_warnings

MAX_LINES = 8  # distinct warnings printed; the rest are counted


def sweep_warnings(plan: SweepPlan, max_points: int = 200) -> list[str]:
    """One line per distinct warning: ``N of M points (THEIR PARAMETERS): LINE``."""
    points = np.unique(np.linspace(0, plan.n_points - 1, min(plan.n_points, max_points)).round())
    trials = points.astype(np.int64) * plan.spec.trials
    _, overrides = trial_parameters(plan, trials)
    seen: dict[str, list[str]] = {}
    for ov in overrides:
        try:
            sc = build_scenario(plan.base, ov)
        except SweepSpecError:  # a bad point fails the sweep itself with its own line
            continue
        where = ", ".join(
            f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in ov.items()
        )
        for line in scenario_warnings(sc):
            seen.setdefault(line, []).append(where or "every point")
    out = []
    for line, at in list(seen.items())[:MAX_LINES]:
        shown = "; ".join(at[:4]) + (f"; and {len(at) - 4} more" if len(at) > 4 else "")
        out.append(f"{len(at)} of {len(overrides)} points ({shown}): {line}")
    if len(seen) > MAX_LINES:
        out.append(f"and {len(seen) - MAX_LINES} more distinct warnings at other points")
    return out
