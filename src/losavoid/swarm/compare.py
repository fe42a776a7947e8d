"""Methods x worlds x seeds on swarm worlds: per-trial rows and per-cell statistics.

A method is named as in a scenario (``los``, ``los-near``, ``orca``, ``cbf``, ...),
optionally with the selection rule of a line-of-sight method after ``@``
(``los@ttc``: the thesis's law reacting to the obstacle with the smallest time to
contact). Trial ``s`` of a world is the same layout and noise for every method
(pairs on the same trials). The statistics of a cell (one world, one method,
``n`` seeds): the fraction of trials with every robot arrived, with any contact,
with any safety violation, with any robot deadlocked at the end (Wilson 95 %
intervals); the mean fraction of robots arrived, in contact and stalled at some
time per trial, and the mean time until all arrived over the trials where all
did (Student-t 95 % intervals, fractions clipped to [0, 1], times to >= 0).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pandas as pd

from losavoid.swarm.spec import SWARM_METHODS, World, WorldError
from losavoid.swarm.world import LOS_METHODS, run_world

SELECTION_NAMES = ("nearest", "largest", "ttc")


def parse_methods(text: str) -> list[tuple[str, str | None]]:
    """``"los,los@ttc,orca"`` -> ``[("los", None), ("los", "ttc"), ("orca", None)]``.

    Raises :class:`WorldError` naming the bad entry.
    """
    out = []
    for item in (s.strip() for s in text.split(",")):
        if not item:
            continue
        name, _, rule = item.partition("@")
        if name not in SWARM_METHODS:
            raise WorldError(
                f"--methods: {name!r} does not run in swarm worlds (these do: "
                f"{', '.join(SWARM_METHODS)})"
            )
        if rule and rule not in SELECTION_NAMES:
            raise WorldError(
                f"--methods: {item!r}: selection rule {rule!r} is not one of "
                f"{', '.join(SELECTION_NAMES)}"
            )
        if rule and name not in LOS_METHODS:
            raise WorldError(f"--methods: {item!r}: only a line-of-sight method takes a rule")
        out.append((name, rule or None))
    if not out:
        raise WorldError("--methods: no method named (give a comma-separated list)")
    return list(dict.fromkeys(out))


def label(method: str, rule: str | None) -> str:
    """The table's name of a method and its rule (``los@ttc``)."""
    return f"{method}@{rule}" if rule else method


def world_for(
    world: World, method: str, rule: str | None, detection_radius: float | None = None
) -> World:
    """``world`` with ``method`` (its default parameters, the world's sensing range), its rule
    and, when given, every method's sensing range ``detection_radius`` (m)."""
    w = world if world.avoidance.method == method else world.with_method(method)
    data = w.model_dump()
    if rule:
        data["selection"] = rule
    if detection_radius is not None:
        data["avoidance"]["detection_radius"] = detection_radius
    if data != w.model_dump():
        from losavoid.swarm.spec import world_from_dict

        w = world_from_dict(data, f"{world.name}: {label(method, rule)}")
    return w


def run_trials(
    worlds: list[World],
    methods: list[tuple[str, str | None]],
    seeds: int,
    note: Callable[[str], None] | None = None,
    detection_radius: float | None = None,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Every world x method x seed ``0..seeds-1``: (robot rows, trial rows).

    ``detection_radius`` (m) replaces every world's sensing range for every method.
    """
    robots, trials = [], []
    for world in worlds:
        for method, rule in methods:
            w = world_for(world, method, rule, detection_radius)
            name = label(method, rule)
            for seed in range(seeds):
                r = run_world(w, seed)
                rows = r.robots.assign(world=world.name, method=name, seed=seed)
                robots.append(rows)
                trials.append({**r.summary, "method": name,
                               "detection_radius": w.avoidance.detection_radius})  # fmt: skip
            if note:
                done = pd.DataFrame(trials[-seeds:])
                note(
                    f"{world.name} {name}: all arrived in {int(done['all_arrived'].sum())}/"
                    f"{seeds}, contacts in {int((done['contact_robots'] > 0).sum())}/{seeds}"
                )
    return pd.concat(robots, ignore_index=True), pd.DataFrame(trials)


def _t_interval(x: np.ndarray) -> tuple[float, float, float]:
    """Mean and Student-t 95 % interval of the finite values of ``x`` (nan where undefined)."""
    from losavoid.experiments.sweep_stats import mean_interval

    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    if len(x) == 0:
        return math.nan, math.nan, math.nan
    m = float(x.mean())
    std = float(x.std(ddof=1)) if len(x) > 1 else math.nan
    lo, hi = mean_interval(m, std, len(x))
    return m, float(lo), float(hi)


def summarise(trials: pd.DataFrame) -> pd.DataFrame:
    """One row per (world, method): the cell's statistics (see the module docstring)."""
    from losavoid.experiments.sweep_stats import wilson_interval

    rows = []
    for (world, method), g in trials.groupby(["world", "method"], sort=False):
        n = len(g)
        row = {"world": world, "method": method, "n": n, "robots": int(g["robots"].iloc[0])}
        flags = {
            "all_arrived": g["all_arrived"],
            "any_contact": g["contact_robots"] > 0,
            "any_violation": (g["rr_violation_robots"] + g["ro_violation_robots"]) > 0,
            "any_deadlock": g["deadlocked_robots"] > 0,
        }
        for key, f in flags.items():
            k = int(f.sum())
            lo, hi = (float(v) for v in wilson_interval(k, n))
            row[key], row[f"{key}_lo"], row[f"{key}_hi"] = k / n, lo, hi
        for key, x in {
            "arrived_frac": g["arrived"] / g["robots"],
            "contact_frac": g["contact_robots"] / g["robots"],
            "stalled_frac": g["stalled_robots"] / g["robots"],
            "time_all": g["time_all"],
        }.items():
            m, lo, hi = _t_interval(x.to_numpy())
            top = math.inf if key == "time_all" else 1.0
            row[key], row[f"{key}_lo"], row[f"{key}_hi"] = m, max(lo, 0.0), min(hi, top)
        row["time_all_n"] = int(np.isfinite(g["time_all"]).sum())
        row["contact_events"] = float(g["contact_events"].mean())
        row["rr_min"] = float(g["rr_min"].min())
        row["ro_min"] = float(g["ro_min"].min())
        rows.append(row)
    return pd.DataFrame(rows)


def _pct(v: float, lo: float, hi: float) -> str:
    if not np.isfinite(v):
        return "-"
    return f"{100 * v:.0f} % [{100 * lo:.0f}, {100 * hi:.0f}]"


def table_markdown(summary: pd.DataFrame) -> str:
    """The cells as a Markdown table (percentages of trials or robots, 95 % intervals)."""
    head = (
        "| world | method | n | all arrived | any contact | any violation | any deadlock "
        "| robots arrived | robots in contact | robots stalled | time to all (s) |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|\n"
    )
    lines = []
    for _, r in summary.iterrows():
        t_all = (
            f"{r['time_all']:.1f} [{r['time_all_lo']:.1f}, {r['time_all_hi']:.1f}] "
            f"(n = {r['time_all_n']})"
            if r["time_all_n"] >= 2
            else (f"{r['time_all']:.1f} (n = 1)" if r["time_all_n"] == 1 else "-")
        )
        lines.append(
            f"| {r['world']} ({r['robots']}) | {r['method']} | {r['n']} "
            f"| {_pct(r['all_arrived'], r['all_arrived_lo'], r['all_arrived_hi'])} "
            f"| {_pct(r['any_contact'], r['any_contact_lo'], r['any_contact_hi'])} "
            f"| {_pct(r['any_violation'], r['any_violation_lo'], r['any_violation_hi'])} "
            f"| {_pct(r['any_deadlock'], r['any_deadlock_lo'], r['any_deadlock_hi'])} "
            f"| {_pct(r['arrived_frac'], r['arrived_frac_lo'], r['arrived_frac_hi'])} "
            f"| {_pct(r['contact_frac'], r['contact_frac_lo'], r['contact_frac_hi'])} "
            f"| {_pct(r['stalled_frac'], r['stalled_frac_lo'], r['stalled_frac_hi'])} "
            f"| {t_all} |"
        )
    return head + "\n".join(lines) + "\n"


__all__ = ["label", "parse_methods", "run_trials", "summarise", "table_markdown", "world_for"]
