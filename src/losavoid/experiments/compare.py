"""``losavoid compare``: every method over one encounter suite, one table, two pictures.

For each family of the suite and each method, the sweep file written by
:func:`losavoid.experiments.suite.write_suite` is planned with the sweep
machinery (``trials.load_plan``: the same trials, seeds and noise for every
method) and computed chunk by chunk; each chunk is one batched call of the
engine (methods compiled there) or of the baseline harness, with every
trajectory recorded, and the metrics below are computed from those
trajectories by one function for every method. Chunks are written atomically
(``chunks.ChunkStore``), so an interrupted comparison resumes where it
stopped. Then ``OUT/results.parquet`` (one row per trial and method),
``OUT/table.md`` and the pictures are written, all atomically.

Per-trial metrics (SI units):

* ``safety_violation``: minimum separation ``< safety_distance``;
* ``min_distance`` (m): minimum separation, robot centre to obstacle surface;
* ``extra_path``: path length travelled / along-track progress - 1;
* ``time_lost`` (s): (progress of ``none`` in the same trial - progress) / cruise speed;
* ``max_path_deviation`` (m): largest cross-track deviation;
* ``turn_effort`` (rad): integral of the commanded ``|turn rate|``;
* ``step_cost_us``: the chunk's compute time per robot-step (microseconds): for
  engine methods the whole compiled closed-loop step, for harness methods the
  method's own step (the numpy/pyrvo/OSQP call), the harness's loop excluded.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa

from losavoid.atomic import write_bytes, write_text
from losavoid.experiments.chunks import ChunkStore
from losavoid.experiments.overrides import build_scenario
from losavoid.experiments.suite import FAMILIES, ROBOT_SPEED, encounter_label, write_suite
from losavoid.experiments.trials import load_plan, trial_parameters, trial_seeding
from losavoid.methods import get_method

REFERENCE = "none"
CHUNK = 400  # trials per compare chunk


def trajectory_metrics(traj: np.ndarray, line_heading: float, cruise: float, dt: float) -> dict:
    """Path length (m), along-track progress (m) and turn effort (rad) from recorded trajectories.

    ``traj`` is (B, T, columns) in the engine's ``TRAJ_COLUMNS`` layout; the
    path is a line of direction ``line_heading`` (rad).
    """
    x, y, turn = traj[:, :, 1], traj[:, :, 2], traj[:, :, 5]
    length = np.sum(np.hypot(np.diff(x, axis=1), np.diff(y, axis=1)), axis=1)
    progress = (x[:, -1] - x[:, 0]) * math.cos(line_heading) + (y[:, -1] - y[:, 0]) * math.sin(
        line_heading
    )
    effort = np.sum(np.abs(turn[:, :-1]), axis=1) * dt
    with np.errstate(divide="ignore", invalid="ignore"):
        extra = np.where(progress > 1e-9, length / progress - 1.0, np.inf)
    return {"path_length": length, "progress": progress, "extra_path": extra, "turn_effort": effort}


def compute_compare_chunk(plan, c: int, method: str) -> pa.Table:
    """One chunk of one (family, method) plan: index columns, axes, metrics, step cost."""
    from losavoid.experiments.baselines.harness import simulate_scenarios
    from losavoid.scenario import Scenario

    a, b = plan.chunk_bounds(c)
    trials = np.arange(a, b, dtype=np.int64)
    keys, gens = trial_seeding(plan.spec.seed, trials, generators=bool(plan.random_axes))
    columns, overrides = trial_parameters(plan, trials, gens)
    base = Scenario.model_validate(plan.base)
    scenarios = [build_scenario(base, o) for o in overrides]
    timing: dict = {}
    res = simulate_scenarios(scenarios, keys, record=True, timing=timing)
    s0 = scenarios[0]
    extra = trajectory_metrics(res.traj, s0.path.heading, s0.robot.speed, s0.dt)
    data = {
        "trial": pa.array(trials),
        "point": pa.array(trials // plan.spec.trials),
        "seed": pa.array(keys),
    }
    for ax in plan.axes:
        data[ax.name] = pa.array(np.asarray(columns[ax.name], dtype=float))
    for name in sorted(res.metrics):
        data[name] = pa.array(np.asarray(res.metrics[name]))
    for name, v in extra.items():
        data[name] = pa.array(v)
    cost = 1e6 * timing["method_seconds"] / max(timing["robot_steps"], 1)
    data["step_cost_us"] = pa.array(np.full(len(trials), cost))
    return pa.table(data)


def run_compare(
    suite: str,
    methods: list[str],
    out: str | Path,
    progress: bool = False,
    chunk_size: int = CHUNK,
) -> pd.DataFrame:
    """Run ``methods`` (``none`` is added: it is the reference) over ``suite`` into ``out``.

    Returns the results (one row per trial and method) and writes
    ``results.parquet``, ``table.md`` and the pictures. Resumes from chunks
    already written by an interrupted call with the same suite.
    """
    for m in methods:
        get_method(m)
    run_methods = list(dict.fromkeys([*methods, REFERENCE]))
    out = Path(out)
    files = write_suite(suite, run_methods, out / "suite")
    plans = {}
    for key, path in files.items():
        plan = load_plan(path)
        plans[key] = dataclasses.replace(plan, chunk_size=chunk_size)
    total = sum(p.n_trials for p in plans.values())
    frames = []
    with _progress(progress, total) as advance:
        for (fam, method), plan in plans.items():
            part = out / "parts" / f"{fam}--{method}.parquet"
            part.parent.mkdir(parents=True, exist_ok=True)
            store = ChunkStore(part, plan)
            if part.is_file() and not store.dir.exists():
                advance(plan.n_trials)
            else:
                done = store.prepare(resume=True)
                advance(sum(b - a for a, b in map(plan.chunk_bounds, done)))
                for c in range(plan.n_chunks):
                    if c in done:
                        continue
                    store.write(c, compute_compare_chunk(plan, c, method), None)
                    advance(plan.chunk_bounds(c)[1] - plan.chunk_bounds(c)[0])
                store.assemble()
            df = pd.read_parquet(part)
            df.insert(0, "method", method)
            df.insert(1, "family", fam)
            frames.append(df)
    res = pd.concat(frames, ignore_index=True)
    res = _label(res)
    ref = res[res.method == REFERENCE][["family", "trial", "progress"]]
    res = res.merge(ref.rename(columns={"progress": "progress_none"}), on=["family", "trial"])
    res["time_lost"] = (res["progress_none"] - res["progress"]) / ROBOT_SPEED
    res = res[res.method.isin(run_methods)].reset_index(drop=True)
    buf = io.BytesIO()
    res.to_parquet(buf, index=False)
    write_bytes(out / "results.parquet", buf.getvalue())
    shown = res[res.method.isin(list(dict.fromkeys([*methods])))] if methods else res
    write_report(shown, out, title=f"suite `{suite}`")
    return res


def _label(res: pd.DataFrame) -> pd.DataFrame:
    heading = res.get("obstacles.0.heading", pd.Series(np.nan, index=res.index))
    labels = [
        encounter_label(f, None if pd.isna(h) else float(h))
        for f, h in zip(res["family"], heading, strict=True)
    ]
    res["encounter"] = labels
    res["speed_ratio"] = res.get("obstacles.0.speed_ratio", pd.Series(0.0, index=res.index))
    res["speed_ratio"] = res["speed_ratio"].fillna(0.0)
    res["senses"] = [get_method(m).senses_label for m in res["method"]]
    return res


def wilson_interval(k: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """Wilson score 95% interval of a binomial proportion ``k / n``."""
    if n == 0:
        return (math.nan, math.nan)
    p = k / n
    den = 1.0 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return (max(0.0, mid - half), min(1.0, mid + half))


def method_table(res: pd.DataFrame) -> pd.DataFrame:
    """One row per method: collision rate with its Wilson interval, separations, path, cost."""
    rows = []
    for m, g in res.groupby("method", sort=False):
        k, n = int(g["safety_violation"].sum()), len(g)
        lo, hi = wilson_interval(k, n)
        rows.append(
            {
                "method": m,
                "trials": n,
                "collision rate": k / n,
                "95% CI low": lo,
                "95% CI high": hi,
                "median min sep (m)": g["min_distance"].median(),
                "p5 min sep (m)": g["min_distance"].quantile(0.05),
                "median extra path": g["extra_path"].replace(np.inf, np.nan).median(),
                "median time lost (s)": g["time_lost"].median(),
                "median max deviation (m)": g["max_path_deviation"].median(),
                "median turn effort (rad)": g["turn_effort"].median(),
                "senses": get_method(m).senses_label,
                "step cost (us)": g["step_cost_us"].median(),
            }
        )
    return pd.DataFrame(rows)


def encounter_table(res: pd.DataFrame) -> pd.DataFrame:
    """Collision rate per encounter type (rows) and method (columns)."""
    order = _encounter_order(res["encounter"].unique())
    t = res.pivot_table(
        index="encounter", columns="method", values="safety_violation", aggfunc="mean"
    )
    return t.reindex(index=order, columns=list(dict.fromkeys(res["method"])))


GROUPS = {
    "crossing from the left": lambda e: e.str.startswith("crossing-left"),
    "crossing from the right": lambda e: e.str.startswith("crossing-right"),
    "head-on": lambda e: e == "head-on",
    "static": lambda e: e == "static",
    "overtaking": lambda e: e == "overtaking",
    "overtaken": lambda e: e == "overtaken",
    "pursuer": lambda e: e == "pursuer",
}


def group_table(res: pd.DataFrame) -> pd.DataFrame:
    """Per method and encounter group: trials, collision rate and its Wilson 95% interval,
    median minimum separation (m) and median max deviation (m)."""
    rows = []
    for m, g in res.groupby("method", sort=False):
        for name, sel in GROUPS.items():
            h = g[sel(g["encounter"])]
            if not len(h):
                continue
            k, n = int(h["safety_violation"].sum()), len(h)
            lo, hi = wilson_interval(k, n)
            rows.append(
                {
                    "method": m,
                    "group": name,
                    "trials": n,
                    "collision rate [95% CI]": f"{k / n:.3f} [{lo:.3f}, {hi:.3f}]",
                    "median min sep (m)": h["min_distance"].median(),
                    "median max deviation (m)": h["max_path_deviation"].median(),
                }
            )
    return pd.DataFrame(rows)


def _encounter_order(labels) -> list[str]:
    def key(s: str):
        fam = next(
            (
                i
                for i, f in enumerate(FAMILIES)
                if s.startswith(f) or (f == "crossing" and s == "head-on")
            ),
            9,
        )
        side = 0 if "left" in s else 1
        num = int(s.rsplit("-", 1)[1]) if s[-1].isdigit() else 0
        return (fam, s != "head-on", side, num)

    return sorted(labels, key=key)


def _md_table(df: pd.DataFrame, fmt: dict) -> str:
    cols = list(df.columns)
    lines = ["| " + " | ".join(str(c) for c in cols) + " |", "|" + "---|" * len(cols)]
    for _, r in df.iterrows():
        cells = []
        for c in cols:
            v = r[c]
            f = fmt.get(c)
            cells.append("-" if isinstance(v, float) and math.isnan(v) else f.format(v) if f else
                         str(v))  # fmt: skip
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def table_markdown(res: pd.DataFrame) -> str:
    """The method table and the per-encounter collision-rate table as Markdown."""
    t = method_table(res)
    t["collision rate [95% CI]"] = [
        f"{r:.3f} [{lo:.3f}, {hi:.3f}]"
        for r, lo, hi in zip(t["collision rate"], t["95% CI low"], t["95% CI high"], strict=True)
    ]
    t = t.drop(columns=["collision rate", "95% CI low", "95% CI high"])
    cols = ["method", "trials", "collision rate [95% CI]"] + [
        c for c in t.columns if c not in ("method", "trials", "collision rate [95% CI]")
    ]
    t = t[cols]
    f2 = "{:.3f}"
    fmt = {
        "median min sep (m)": f2,
        "p5 min sep (m)": f2,
        "median extra path": "{:.4f}",
        "median time lost (s)": "{:.2f}",
        "median max deviation (m)": "{:.2f}",
        "median turn effort (rad)": "{:.2f}",
        "step cost (us)": "{:.2f}",
    }
    e = encounter_table(res).reset_index()
    efmt = {c: "{:.2f}" for c in e.columns if c != "encounter"}
    g = group_table(res)
    gfmt = {"median min sep (m)": f2, "median max deviation (m)": "{:.2f}"}
    return (
        _md_table(t, fmt)
        + "\n\nCollision rate by encounter type (share of trials with separation < dsf):\n\n"
        + _md_table(e, efmt)
        + "\n\nBy encounter group:\n\n"
        + _md_table(g, gfmt)
        + "\n"
    )


def write_report(res: pd.DataFrame, out: Path, title: str = "") -> list[Path]:
    """``table.md``, ``collision-vs-speed-ratio.png`` and ``collision-by-encounter.png``."""
    out = Path(out)
    head = f"# Encounter benchmark{': ' + title if title else ''}\n\n"
    paths = [write_text(out / "table.md", head + table_markdown(res))]
    paths += plot_report(res, out)
    return paths


def plot_report(res: pd.DataFrame, out: Path) -> list[Path]:
    """The two pictures (matplotlib imported here, not at module import)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from losavoid.viz.figures import save_figure

    methods = list(dict.fromkeys(res["method"]))
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for m in methods:
        g = res[res.method == m].groupby("speed_ratio")["safety_violation"].mean()
        ax.plot(g.index, g.values, marker="o", label=m)
    ax.set_xlabel("obstacle speed / robot speed")
    ax.set_ylabel("collision rate (separation < dsf)")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, ncol=2)
    fig.tight_layout()
    p1 = save_figure(fig, out / "collision-vs-speed-ratio.png", dpi=110)
    plt.close(fig)
    t = encounter_table(res)
    fig, ax = plt.subplots(figsize=(1.0 + 0.75 * len(methods), 0.9 + 0.32 * len(t)))
    im = ax.imshow(t.to_numpy(float), vmin=0, vmax=1, cmap="Reds", aspect="auto")
    ax.set_xticks(range(len(t.columns)), t.columns, rotation=45, ha="right")
    ax.set_yticks(range(len(t.index)), t.index)
    for (i, j), v in np.ndenumerate(t.to_numpy(float)):
        if not math.isnan(v):
            ax.text(j, i, f"{v:.2f}", ha="center", va="center", fontsize=7,
                    color="white" if v > 0.6 else "black")  # fmt: skip
    fig.colorbar(im, ax=ax, label="collision rate")
    fig.tight_layout()
    p2 = save_figure(fig, out / "collision-by-encounter.png", dpi=110)
    plt.close(fig)
    return [p1, p2]


@contextlib.contextmanager
def _progress(enabled: bool, total: int):
    if not enabled:
        yield lambda n: None
        return
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(
        TextColumn("compare"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn()
    ) as prog:
        task = prog.add_task("compare", total=total)
        yield lambda n: prog.advance(task, n)


__all__ = [
    "compute_compare_chunk",
    "encounter_table",
    "method_table",
    "run_compare",
    "table_markdown",
    "trajectory_metrics",
    "wilson_interval",
    "write_report",
]
