"""One chunk of a sweep: its trials' parameters, one batched engine call, one Arrow table.

:func:`compute_chunk_full` is what every backend runs; a chunk's rows depend
only on ``(plan, chunk)``. The batch is set up column by column
(:mod:`losavoid.experiments.columns`) when every parameter allows it, else
from one validated scenario per trial (grid points: one per point, tiled);
both give the same arrays, bit for bit.
"""

from __future__ import annotations

import threading
from dataclasses import fields as dataclass_fields

import numpy as np
import pyarrow as pa

from losavoid.experiments.columns import BadTrialError, columnar_batch
from losavoid.experiments.overrides import build_scenario
from losavoid.experiments.sweep_spec import SweepSpecError, _obstacle_derived, split_path
from losavoid.experiments.trials import SweepPlan, trial_columns, trial_overrides, trial_seeding
from losavoid.io.arrow_columns import numpy_to_arrow
from losavoid.scenario import Scenario
from losavoid.sim.engine import Batch, engine_methods, simulate_batch

INDEX_COLUMNS = ("trial", "point", "replicate", "seed")
_ENGINE_LOCK = threading.Lock()  # one engine call per process at a time (it is parallel itself)


def _arrow_column(values, dtype: str) -> pa.Array:
    if dtype == "str":
        return pa.array(list(values), type=pa.string())
    return numpy_to_arrow(np.asarray(values, dtype=dtype))


def _trial_scenario(base, overrides: dict, trial: int):
    try:
        return build_scenario(base, overrides)
    except SweepSpecError as err:
        raise SweepSpecError(f"trial {trial}: {err}") from None


_BASES: dict[str, Scenario] = {}


def _base_scenario(plan: SweepPlan) -> Scenario:
    """The plan's base scenario, validated once per process."""
    if plan.digest not in _BASES:
        _BASES[plan.digest] = Scenario.model_validate(plan.base)
    return _BASES[plan.digest]


_COLUMNAR_BASES: dict[str, tuple | None] = {}


def _columnar_bases(plan: SweepPlan) -> tuple | None:
    """(base with ``fixed``, base with the plain ``fixed`` only, the derived ``fixed``), once.

    None if either base does not validate (the per-trial way then reports it).
    """
    if plan.digest not in _COLUMNAR_BASES:
        fixed = dict(plan.spec.fixed)
        derived = {k: v for k, v in fixed.items() if _obstacle_derived(split_path(k))}
        plain = {k: v for k, v in fixed.items() if k not in derived}
        try:
            bases = (build_scenario(plan.base, fixed), build_scenario(plan.base, plain), derived)
        except SweepSpecError:
            bases = None
        _COLUMNAR_BASES[plan.digest] = bases
    return _COLUMNAR_BASES[plan.digest]


def _columnar(plan: SweepPlan, columns: dict, n: int, first: int) -> Batch | None:
    """The chunk's batch set up column by column, or None where that does not apply."""
    bases = _columnar_bases(plan)
    if bases is None:
        return None

    def validate_row(j: int):  # that trial's own scenario names the field and value
        (over,) = trial_overrides(plan, columns, [j])
        return _trial_scenario(_base_scenario(plan), over, first + j)

    try:
        return columnar_batch(*bases, columns, n, validate_row)
    except BadTrialError as bad:
        validate_row(bad.index)
        return None  # a check stricter than the scenario's: build trial by trial


def _tiled_batch(runs: list[tuple[object, int]]) -> Batch:
    """One batch of ``n`` copies of each scenario, in order (``Batch.tile`` per scenario).

    The same arrays ``Batch.from_scenarios`` would build, without unpacking
    every trial; falls back to it when the scenarios' padded shapes differ.
    """
    parts = [Batch.tile(s, n) for s, n in runs]
    if len(parts) == 1:
        return parts[0]
    kw = {}
    try:
        for f in dataclass_fields(Batch):
            vals = [getattr(p, f.name) for p in parts]
            kw[f.name] = (
                (
                    [x for v in vals for x in v]
                    if isinstance(vals[0], list)
                    else np.concatenate(vals)
                )
                if not isinstance(vals[0], str)
                else vals[0]
            )
            if isinstance(vals[0], str) and len(set(vals)) != 1:
                raise ValueError(f"{f.name}: {sorted(set(vals))}")
    except ValueError:  # e.g. different numbers of obstacles: pad the general way
        return Batch.from_scenarios([s for s, n in runs for _ in range(n)])
    return Batch(**kw)


def _per_trial_batch(plan: SweepPlan, columns: dict, trials: np.ndarray) -> Batch:
    """The chunk's batch from one validated scenario per trial (per grid point if no draws)."""
    a = int(trials[0])
    overrides = trial_overrides(plan, columns, range(len(trials)))
    base = _base_scenario(plan)
    if plan.random_axes:  # every trial its own scenario
        return Batch.from_scenarios(
            [_trial_scenario(base, o, a + j) for j, o in enumerate(overrides)]
        )
    points = (trials // plan.spec.trials).tolist()  # one scenario per grid point, tiled
    runs: list[tuple[object, int]] = []
    for j, p in enumerate(points):
        if j and p == points[j - 1]:
            runs[-1] = (runs[-1][0], runs[-1][1] + 1)
        else:
            runs.append((_trial_scenario(base, overrides[j], a + j), 1))
    return _tiled_batch(runs)


def compute_chunk(plan: SweepPlan, c: int, engine_threads: int | None = None) -> pa.Table:
    """Rows of chunk ``c`` (trials ``c*chunk_size ...``) as an Arrow table, in trial order."""
    return compute_chunk_full(plan, c, engine_threads)[0]


def compute_chunk_full(
    plan: SweepPlan, c: int, engine_threads: int | None = None
) -> tuple[pa.Table, pa.Table | None]:
    """Chunk ``c``'s rows, and the trajectories of its trials listed in ``spec.record``.

    The trajectory table has one row per step of each recorded trial (column
    ``trial`` first, then the engine's trajectory columns); None if none.
    """
    a, b = plan.chunk_bounds(c)
    trials = np.arange(a, b, dtype=np.int64)
    keys, gens = trial_seeding(plan.spec.seed, trials, generators=bool(plan.random_axes))
    columns = trial_columns(plan, trials, gens)
    wanted = [t - a for t in plan.spec.record if a <= t < b]
    (first,) = trial_overrides(plan, columns, [0])
    if _trial_scenario(_base_scenario(plan), first, a).avoidance.method not in engine_methods():
        from losavoid.experiments.baselines.harness import simulate_scenarios

        base = _base_scenario(plan)  # a position-based baseline: the harness, trial by trial
        overrides = trial_overrides(plan, columns, range(len(trials)))
        scenarios = [_trial_scenario(base, o, a + j) for j, o in enumerate(overrides)]
        res = simulate_scenarios(scenarios, keys, record=bool(wanted))
    else:
        batch = _columnar(plan, columns, len(trials), a)
        if batch is None:
            batch = _per_trial_batch(plan, columns, trials)
        with _ENGINE_LOCK:
            if engine_threads:
                import numba

                numba.set_num_threads(min(engine_threads, numba.config.NUMBA_NUM_THREADS))
            res = simulate_batch(batch, keys, record=wanted or False)
    traj = None
    if wanted:
        frames = []
        for j in wanted:
            df = res.trajectory(j)
            df.insert(0, "trial", np.int64(a + j))
            frames.append(df)
        import pandas as pd  # only for recorded trajectories: a plain sweep never imports it

        traj = pa.Table.from_pandas(pd.concat(frames, ignore_index=True), preserve_index=False)
    data = {
        "trial": numpy_to_arrow(trials),
        "point": numpy_to_arrow(trials // plan.spec.trials),
        "replicate": numpy_to_arrow(trials % plan.spec.trials),
        "seed": numpy_to_arrow(keys),
    }
    for ax in plan.axes:
        data[ax.name] = _arrow_column(columns[ax.name], ax.dtype)
    for name in sorted(res.metrics):
        data[name] = numpy_to_arrow(res.metrics[name])
    return pa.table(data), traj


__all__ = ["INDEX_COLUMNS", "compute_chunk", "compute_chunk_full"]
