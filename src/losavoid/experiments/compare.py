"""``losavoid compare``: every method over one encounter suite, per cell, paired on the same trials.

For each cell of the suite (one encounter at one speed ratio,
:mod:`losavoid.experiments.suite`) and each method, the cell's sweep file is
planned with the sweep machinery (``trials.load_plan``: the same trials, seeds
and noise for every method) and computed chunk by chunk; each chunk is one
batched call of the engine (methods compiled there) or of the baseline harness,
with every trajectory recorded, and the metrics below are computed from those
trajectories by one function for every method.

Output rules (those of ``run`` and ``sweep``): the target folder is checked
before any work and locked for the whole call; chunks are written atomically
(``chunks.ChunkStore``), so an interrupted comparison resumes where it stopped;
each finished part ``OUT/parts/<cell>--<method>.parquet`` carries the digest of
its sweep (suite, cell, method and every setting) and is used on resume only
if that digest matches: a part of another suite or settings, a copied or a
damaged part is reported in one line and recomputed. Then
``OUT/results.parquet`` (one row per trial and method, only this suite's),
``OUT/table.md`` and the pictures are written, all atomically.

Per-trial metrics (SI units):

* ``safety_violation``: minimum separation ``< safety_distance``; ``contact``:
  minimum separation ``<= 0``;
* ``min_distance`` (m): minimum separation, robot centre to obstacle surface;
* ``not_back_on_path``: not within the rejoin tolerance of the path, or still
  avoiding, at the end of the run;
* ``time_lost`` (s): (progress of ``none`` in the same trial - progress) / cruise speed;
* ``avoidance_time`` (s): time with avoidance on;
* ``extra_path``: path length travelled / along-track progress - 1;
* ``max_path_deviation`` (m): largest cross-track deviation;
* ``turn_effort`` (rad): integral of the commanded ``|turn rate|``.

Statistics: Wilson 95 % intervals per cell; pairwise exact McNemar tests
(``statsmodels``) between a focus method and each other method on the same
trials of a cell, Holm-corrected across the cells of the table.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa

from losavoid.experiments.chunks import ChunkStore, read_sweep_metadata
from losavoid.experiments.compare_stats import cell_rates, mcnemar_pairs, wilson_interval
from losavoid.experiments.overrides import build_scenario
from losavoid.experiments.suite import (
    ACCEL_LIMIT,
    ALL_ROUND_DEG,
    DETECTION_RADIUS,
    DT,
    ROBOT_SPEED,
    SAFETY_DISTANCE,
    TURN_ACCEL_LIMIT,
    SuiteError,
    SuiteSpec,
    suite_from_name_or_file,
    write_suite,
)
from losavoid.experiments.trials import load_plan, trial_parameters, trial_seeding
from losavoid.io.atomic import write_bytes, write_text
from losavoid.io.outputs import check_folder_target, output_lock
from losavoid.methods import get_method

REFERENCE = "none"
CHUNK = 400  # trials per compare chunk
FOCUS = "los-ttc"  # the method the pairwise tests compare with every other one
SEPARATION_LEVELS = (0.3, 0.2, 0.1, 0.0)  # m: the margin sweep (share of trials below each)
KINDS = {
    "nothing": "reference",
    "bearing": "camera only",
    "bearing+size": "camera only",
    "position+velocity": "oracle (true state)",
}
CAMERA_FED = ("orca-cam", "vo-cam", "cbf-cam")


def method_kind(name: str) -> str:
    """What a method's row is: camera only, camera-fed baseline, oracle (true state), reference."""
    if name in CAMERA_FED:
        return "camera-fed baseline"
    return KINDS[get_method(name).senses]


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
    """One chunk of one (cell, method) plan: index columns, axes, metrics."""
    from losavoid.experiments.baselines.harness import simulate_scenarios
    from losavoid.scenario import Scenario

    a, b = plan.chunk_bounds(c)
    trials = np.arange(a, b, dtype=np.int64)
    keys, gens = trial_seeding(plan.spec.seed, trials, generators=bool(plan.random_axes))
    columns, overrides = trial_parameters(plan, trials, gens)
    base = Scenario.model_validate(plan.base)
    scenarios = [build_scenario(base, o) for o in overrides]
    res = simulate_scenarios(scenarios, keys, record=True)
    s0 = scenarios[0]
    extra = trajectory_metrics(res.traj, s0.path.heading, s0.robot.speed, s0.dt)
    data = {"trial": pa.array(trials), "seed": pa.array(keys)}
    for ax in plan.axes:
        data[ax.name] = pa.array(np.asarray(columns[ax.name], dtype=float))
    for name in sorted(res.metrics):
        data[name] = pa.array(np.asarray(res.metrics[name]))
    for name, v in extra.items():
        data[name] = pa.array(v)
    return pa.table(data)


def _part_ok(part: Path, plan, note: Callable[[str], None]) -> bool:
    """Whether a finished part is this plan's (its sweep digest); else say why, drop it."""
    if not part.exists():
        return False
    why = None
    try:
        meta = read_sweep_metadata(part)
    except (OSError, pa.ArrowException, ValueError):
        why = "is not a readable result file"
    else:
        if not meta or meta.get("digest") != plan.digest:
            why = "was made by another suite, method or settings"
    if why is None:
        return True
    note(f"{part.name} {why}: recomputed")
    part.unlink()
    return False


def run_compare(
    suite: SuiteSpec | str,
    methods: list[str],
    out: str | Path,
    progress: bool = False,
    chunk_size: int = CHUNK,
    workers: int | None = None,
    scheduler: str | None = None,
    note: Callable[[str], None] | None = None,
) -> pd.DataFrame:
    """Run ``methods`` (``none`` is added: it is the reference) over ``suite`` into ``out``.

    ``suite``: a :class:`SuiteSpec`, a named suite or a suite file. Returns the
    results (one row per trial and method) and writes ``results.parquet``,
    ``table.md`` and the pictures. Resumes from parts and chunks already written
    by an interrupted call with the same suite and settings. ``workers`` (a Dask
    LocalCluster) or ``scheduler`` (an existing cluster's address) compute the
    chunks on Dask; this process writes every file. ``note`` receives one line
    per part or chunk dropped and recomputed. Raises ``SuiteError`` or
    ``OutputError`` (one line) before any work on a bad suite or target.
    """
    note = note or (lambda message: None)
    if isinstance(suite, str):
        suite = suite_from_name_or_file(suite)
    for m in methods:
        get_method(m)
    run_methods = list(dict.fromkeys([*methods, REFERENCE]))
    _check_settings(suite, run_methods)
    out = Path(out)
    check_folder_target(out)
    with output_lock(out):
        files = write_suite(suite, run_methods, out / "suite")
        plans = {}
        for key, path in files.items():
            plans[key] = dataclasses.replace(load_plan(path), chunk_size=chunk_size)
        stores, pending = {}, []
        for (cell, method), plan in plans.items():
            part = out / "parts" / f"{cell.name}--{method}.parquet"
            part.parent.mkdir(parents=True, exist_ok=True)
            store = ChunkStore(part, plan, note)
            stores[(cell, method)] = (part, store)
            if store.dir.exists() or not _part_ok(part, plan, note):
                done = store.prepare(resume=True)
                pending += [(cell, method, c) for c in range(plan.n_chunks) if c not in done]
        total = sum(p.n_trials for p in plans.values())
        left = sum(np.subtract(*plans[(ce, m)].chunk_bounds(c)[::-1]) for ce, m, c in pending)
        with _progress(progress, total, total - left) as advance, _chunks(
            plans, pending, workers, scheduler
        ) as source:  # fmt: skip
            for cell, method, c, table in source:
                stores[(cell, method)][1].write(c, table, None)
                advance(table.num_rows)
        frames = []
        for (cell, method), (part, store) in stores.items():
            if store.dir.exists():
                store.assemble()
            df = pd.read_parquet(part)
            df.insert(0, "method", method)
            df.insert(1, "family", cell.family)
            df.insert(2, "encounter", cell.encounter)
            df.insert(3, "speed_ratio", cell.ratio)
            frames.append(df)
        res = pd.concat(frames, ignore_index=True)
        res = _derive(res)
        buf = io.BytesIO()
        res.to_parquet(buf, index=False)
        write_bytes(out / "results.parquet", buf.getvalue())
        shown = res[res.method.isin(methods)] if methods else res
        write_report(shown, out, suite)
    return res


def _check_settings(suite: SuiteSpec, methods: list[str]) -> None:
    """Every method's scenario of this suite validates (a bad method setting: one line)."""
    from pydantic import ValidationError

    from losavoid.experiments.suite import base_scenario, suite_cells
    from losavoid.scenario import Scenario

    cell = suite_cells(suite)[0]
    for m in methods:
        try:
            Scenario.model_validate(base_scenario(m, suite, cell))
        except ValidationError as err:
            e = err.errors()[0]
            loc = ".".join(str(p) for p in e["loc"] if p not in (m, "avoidance"))
            raise SuiteError(
                f"method_settings.{m}: {loc} = {e.get('input')!r}: {e['msg']}"[:200]
            ) from None


@contextlib.contextmanager
def _chunks(plans, pending, workers, scheduler):
    """Finished chunks ``(cell, method, c, table)``: in this process, or on Dask."""
    if not (workers or scheduler):
        yield ((ce, m, c, compute_compare_chunk(plans[(ce, m)], c, m)) for ce, m, c in pending)
        return
    from distributed import as_completed

    from losavoid.experiments.backends import dask_client

    with dask_client(workers, scheduler) as client:
        futures = {
            client.submit(compute_compare_chunk, plans[(ce, m)], c, m, pure=False): (ce, m, c)
            for ce, m, c in pending
        }

        def gen():
            try:
                for fut in as_completed(list(futures)):
                    ce, m, c = futures[fut]
                    table = fut.result()
                    fut.release()
                    yield ce, m, c, table
            finally:
                client.cancel([f for f in futures if not f.done()])

        yield gen()


def _derive(res: pd.DataFrame) -> pd.DataFrame:
    """Labels and the metrics that need the reference run (``time_lost``)."""
    ref = res[res.method == REFERENCE][["encounter", "speed_ratio", "trial", "progress"]]
    res = res.merge(
        ref.rename(columns={"progress": "progress_none"}), on=["encounter", "speed_ratio", "trial"]
    )
    res["time_lost"] = (res["progress_none"] - res["progress"]) / ROBOT_SPEED
    res["not_back_on_path"] = res["time_to_rejoin"].isna()
    res["senses"] = [get_method(m).senses_label for m in res["method"]]
    res["kind"] = [method_kind(m) for m in res["method"]]
    return res


# ----------------------------------------------------------------------------- tables


def _view(suite: SuiteSpec) -> str:
    fov = suite.field_of_view_deg
    return "all round" if fov >= ALL_ROUND_DEG else f"+-{fov:g} deg about the heading"


def caption(suite: SuiteSpec) -> str:
    """What every table was made with: robot, R, dsf, noise, dt, seed, version (and the stamp
    of the sources, which the parts' digests also carry), and any method's settings."""
    from losavoid import __version__
    from losavoid.sim.jitcache import package_source_stamp

    settings = "".join(
        f" `{m}` set to {', '.join(f'{k} = {v}' for k, v in sorted(kv.items()))}."
        for m, kv in sorted(suite.method_settings.items()) if kv
    )  # fmt: skip
    return (
        f"Suite `{suite.name}`: unicycle at {ROBOT_SPEED} m/s on a line (speed 0-0.7 m/s, turn "
        f"rate <= 2 rad/s, acceleration <= {ACCEL_LIMIT} m/s^2 and {TURN_ACCEL_LIMIT} rad/s^2), "
        f"one obstacle of radius {suite.obstacle_radius} m (camera size prior "
        f"{suite.size_prior} m), sensing range R = {DETECTION_RADIUS} m for every method, "
        f"dsf = {SAFETY_DISTANCE} m, bearing noise {suite.noise_deg} deg (size: sqrt(2) times "
        f"it), sensor delay {suite.delay} s, field of view {_view(suite)} for every method, "
        f"dt = {DT} s, {suite.trials} trials per cell, "
        f"seed {suite.seed}, losavoid {__version__} (sources {package_source_stamp()[:12]})."
        f"{settings}"
    )


def _cell_label(enc: str, ratio: float) -> str:
    return f"{enc} @ {ratio:g}"


def _fmt_rate(r) -> str:
    return f"{r.rate:.3f} [{r.low:.3f}, {r.high:.3f}]"


def _pivot(df: pd.DataFrame, value: Callable, methods: list[str]) -> pd.DataFrame:
    cells = list(dict.fromkeys(zip(df["encounter"], df["speed_ratio"], strict=True)))
    out = pd.DataFrame(index=[_cell_label(*c) for c in cells], columns=methods, dtype=object)
    n = pd.Series(0, index=out.index)
    for r in df.itertuples():
        out.loc[_cell_label(r.encounter, r.speed_ratio), r.method] = value(r)
        n[_cell_label(r.encounter, r.speed_ratio)] = r.n
    out.insert(0, "n per method", n)
    out.index.name = "cell (encounter @ speed ratio)"
    return out.reset_index().fillna("-")


def _md(df: pd.DataFrame) -> str:
    cols = [str(c) for c in df.columns]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for row in df.itertuples(index=False):
        lines.append("| " + " | ".join(str(v) for v in row) + " |")
    return "\n".join(lines)


def violation_table(res: pd.DataFrame, metric: str = "safety_violation") -> pd.DataFrame:
    """Cells (rows) x methods: ``rate [95 % interval]`` of ``metric``."""
    methods = list(dict.fromkeys(res["method"]))
    return _pivot(cell_rates(res, metric), _fmt_rate, methods)


def separation_table(res: pd.DataFrame) -> pd.DataFrame:
    """Per method: the worst cell's share of trials below each separation level (m)."""
    rows = []
    for m, g in res.groupby("method", sort=False):
        row = {"method": m, "kind": method_kind(m), "cells": g.groupby(["encounter",
               "speed_ratio"]).ngroups}  # fmt: skip
        by_cell = g.groupby(["encounter", "speed_ratio"])["min_distance"]
        for level in SEPARATION_LEVELS:
            op = (lambda d, lv=level: (d <= lv).mean()) if level == 0 else (
                lambda d, lv=level: (d < lv).mean())  # fmt: skip
            rates = by_cell.apply(op)
            name = "contact (<= 0 m)" if level == 0 else f"< {level:g} m"
            row[f"worst cell: {name}"] = _worst(rates)
        q = by_cell.quantile(0.05)
        row["worst cell: p5 min separation (m)"] = f"{q.min():.3f} ({_cell_label(*q.idxmin())})"
        rows.append(row)
    return pd.DataFrame(rows)


def _worst(rates: pd.Series) -> str:
    """The largest of per-cell rates and its cell (just ``0.000`` when every cell is 0)."""
    top = rates.max()
    return f"{top:.3f} ({_cell_label(*rates.idxmax())})" if top > 0 else "0.000"


def mission_table(res: pd.DataFrame) -> pd.DataFrame:
    """Per method: not back on the path by the end, time lost (mean, p90), time avoiding."""
    rows = []
    for m, g in res.groupby("method", sort=False):
        by_cell = g.groupby(["encounter", "speed_ratio"])
        nb = by_cell["not_back_on_path"].mean()
        lost = g["time_lost"]
        rows.append(
            {
                "method": m,
                "kind": method_kind(m),
                "senses": get_method(m).senses_label,
                "not back on path: all cells": f"{g['not_back_on_path'].mean():.3f}",
                "not back on path: worst cell": _worst(nb),
                "time lost mean (s)": f"{lost.mean():.2f}",
                "time lost p90 (s)": f"{lost.quantile(0.9):.2f}",
                "time avoiding mean (s)": f"{g['avoidance_time'].mean():.2f}",
                "max deviation median (m)": f"{g['max_path_deviation'].median():.2f}",
            }
        )
    return pd.DataFrame(rows)


def mcnemar_table(res: pd.DataFrame, focus: str) -> pd.DataFrame:
    """Cells x other methods: ``b:c p_holm`` of the focus method's violations."""
    pairs = mcnemar_pairs(res, focus)
    if not len(pairs):
        return pd.DataFrame()
    others = list(dict.fromkeys(pairs["method"]))

    def show(r):
        return f"{r.b}:{r.c} p={r.p_holm:.2g}"

    return _pivot(pairs, show, others)


def table_markdown(res: pd.DataFrame, suite: SuiteSpec, focus: str | None = None) -> str:
    """Every table of a comparison as Markdown, each with the suite's caption."""
    cap = caption(suite)
    escape = res[res.family == "pursuer"]
    enc = res[res.family != "pursuer"]
    methods = list(dict.fromkeys(res["method"]))
    focus = focus or (FOCUS if FOCUS in methods else methods[0])
    kinds = pd.DataFrame(
        {
            "method": methods,
            "kind": [method_kind(m) for m in methods],
            "senses": [get_method(m).senses_label for m in methods],
        }
    )
    parts = [
        f"{cap}\n\nMethods:\n\n{_md(kinds)}",
        "Safety-distance violation rate (share of trials with minimum separation < dsf) "
        "[Wilson 95 % interval], per cell:\n\n" + _md(violation_table(enc))
        if len(enc)
        else "",
        "Contact rate (minimum separation <= 0 m) [Wilson 95 % interval], per cell:\n\n"
        + _md(violation_table(enc, "contact"))
        if len(enc)
        else "",
        "Margin sweep: per method, the worst cell's share of trials below each separation "
        "(m), and the worst cell's 5th percentile of the minimum separation:\n\n"
        + _md(separation_table(enc))
        if len(enc)
        else "",
        "Mission (encounter cells): not back on the path (within the rejoin tolerance, "
        "avoidance off) at the end of the run; time lost against `none` on the same trial; "
        "time with avoidance on:\n\n" + _md(mission_table(enc))
        if len(enc)
        else "",
        "Not back on the path by the end [Wilson 95 % interval], per cell:\n\n"
        + _md(violation_table(enc, "not_back_on_path"))
        if len(enc)
        else "",
    ]
    if len(enc) and focus in methods and len(methods) > 1:
        mc = mcnemar_table(enc, focus)
        parts.append(
            f"Pairs on the same trials: `{focus}` against each method, per cell. `b:c` = trials "
            f"where `{focus}` violates dsf and the other does not : the reverse; p = exact "
            "McNemar test, Holm-corrected across this table's cells (per column):\n\n" + _md(mc)
        )
    if len(escape):
        parts.append(
            "Escape test (pursuer: pure pursuit from 8 m ahead; only speed escapes it): "
            "violation rate [Wilson 95 % interval]:\n\n" + _md(violation_table(escape))
        )
    return "\n\n".join(p for p in parts if p) + "\n"


def write_report(res: pd.DataFrame, out: Path, suite: SuiteSpec) -> list[Path]:
    """``table.md`` and the per-cell pictures."""
    out = Path(out)
    head = f"# Encounter benchmark: suite `{suite.name}`\n\n"
    paths = [write_text(out / "table.md", head + table_markdown(res, suite))]
    from losavoid.experiments.compare_stats import cell_rates
    from losavoid.viz.compare_plots import plot_cells

    rates = {m: cell_rates(res, m) for m in ("safety_violation", "contact")}
    paths += plot_cells(res, rates, out, caption(suite))
    return paths


@contextlib.contextmanager
def _progress(enabled: bool, total: int, done: int = 0):
    if not enabled:
        yield lambda n: None
        return
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(
        TextColumn("compare"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn()
    ) as prog:
        task = prog.add_task("compare", total=total, completed=done)
        yield lambda n: prog.advance(task, n)


__all__ = [
    "cell_rates",
    "compute_compare_chunk",
    "mcnemar_pairs",
    "mission_table",
    "run_compare",
    "separation_table",
    "table_markdown",
    "trajectory_metrics",
    "violation_table",
    "wilson_interval",
    "write_report",
]
