"""The layout of a sweep's trials: the frozen plan, per-trial seeds and parameters.

:func:`make_plan` checks a :class:`~losavoid.experiments.sweep_spec.SweepSpec`
against its base scenario and freezes it into a :class:`SweepPlan` (axes,
grid shape, trial count, chunking). Trial ``i`` lies at grid point
``i // spec.trials``, is seeded by ``SeedSequence(spec.seed, spawn_key=(i,))``,
and draws its random axes from that seed (:func:`trial_seeding`,
:func:`trial_parameters`), so a trial's parameters depend only on ``(spec, i)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from losavoid.experiments import seeding
from losavoid.experiments.overrides import build_scenario
from losavoid.experiments.sweep_spec import (
    SweepSpec,
    SweepSpecError,
    _obstacle_derived,
    check_parameter_path,
    column_dtype,
    read_spec_file,
    spec_digest,
    split_path,
)
from losavoid.io.yamlio import shown_path
from losavoid.scenario import load_scenario

# ----------------------------------------------------------------------------- seeds


def trial_seed(root_seed: int, trial: int) -> np.random.SeedSequence:
    """Trial ``trial``'s SeedSequence: ``SeedSequence(root_seed, spawn_key=(trial,))``."""
    return np.random.SeedSequence(root_seed, spawn_key=(int(trial),))


def engine_key(seq: np.random.SeedSequence) -> np.uint64:
    """The engine's noise key for a SeedSequence (the engine's own rule)."""
    return seq.generate_state(1, np.uint64)[0]


# ----------------------------------------------------------------------------- plan


@dataclass(frozen=True)
class AxisPlan:
    name: str
    kind: str  # grid | uniform | normal | choice
    dtype: str  # bool | int64 | float64 | str
    values: tuple = ()  # grid values, or choice values
    params: tuple = ()  # (low, high) | (mean, std) | (p or None,)


@dataclass(frozen=True)
class SweepPlan:
    """Everything a worker needs to compute any chunk (plain data, picklable)."""

    spec: SweepSpec
    base: dict  # the base scenario as a JSON-like mapping (``fixed`` is applied per trial)
    axes: tuple[AxisPlan, ...]
    digest: str
    n_points: int
    n_trials: int
    chunk_size: int
    grid_shape: tuple[int, ...] = field(default=())

    @property
    def n_chunks(self) -> int:
        return -(-self.n_trials // self.chunk_size)

    def chunk_bounds(self, c: int) -> tuple[int, int]:
        a = c * self.chunk_size
        return a, min(a + self.chunk_size, self.n_trials)

    @property
    def grid_axes(self) -> list[AxisPlan]:
        return [a for a in self.axes if a.kind == "grid"]

    @property
    def random_axes(self) -> list[AxisPlan]:
        return [a for a in self.axes if a.kind != "grid"]


def _resolve_base(base: str, base_dir: Path | None, source: str):
    candidate = Path(base)
    if base_dir is not None and not candidate.is_absolute():
        candidate = base_dir / candidate
    target = str(candidate) if candidate.suffix in (".yaml", ".yml") else base
    try:
        return load_scenario(target)
    except SweepSpecError:
        raise
    except Exception as err:  # the loader's own error, on one line
        msg = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise SweepSpecError(f"{source}: base: cannot load scenario {base!r}: {msg}") from None


def make_plan(
    spec: SweepSpec, base_dir: str | Path | None = None, source: str = "sweep"
) -> SweepPlan:
    """Check a spec against its base scenario and freeze it into a :class:`SweepPlan`.

    Every parameter path is checked, every grid value is validated in a
    scenario, and errors are one line naming the field (``SweepSpecError``).
    """
    base_dir = Path(base_dir) if base_dir is not None else None
    scenario = _resolve_base(spec.base, base_dir, source)
    tree = scenario.model_dump(mode="json")

    def fail(msg: str):
        raise SweepSpecError(f"{source}: {msg}")

    for path in spec.fixed:
        try:
            check_parameter_path(tree, path)
        except ValueError as err:
            fail(f"fixed.{shown_path(path)}: {err}")
    for path in spec.axes:
        try:
            check_parameter_path(tree, path)
        except ValueError as err:
            fail(f"axes.{shown_path(path)}: {err}")
    names = set(spec.fixed) | set(spec.axes)
    for path in names:
        d = _obstacle_derived(split_path(path))
        if d and d[1] == "speed" and f"obstacles.{d[0]}.speed_ratio" in names:
            fail(f"axes.{path}: give obstacles.{d[0]}.speed or .speed_ratio, not both")
    try:
        fixed_scenario = build_scenario(tree, dict(spec.fixed))
    except SweepSpecError as err:
        fail(f"fixed: {err}")
    fixed_tree = fixed_scenario.model_dump(mode="json")
    for path in spec.axes:
        d = _obstacle_derived(split_path(path))
        if d and d[1] in ("speed", "speed_ratio"):
            ob = fixed_tree["obstacles"][d[0]]
            still = ob["kind"] == "constant" and ob["velocity"]["x"] == ob["velocity"]["y"] == 0
            if still and f"obstacles.{d[0]}.heading" not in names:
                fail(
                    f"axes.{path}: obstacle {d[0]} does not move in the base scenario, so it has "
                    f"no heading to keep; add obstacles.{d[0]}.heading to fixed or axes"
                )

    axes: list[AxisPlan] = []
    for path, axis in spec.axes.items():
        kind = axis.kind
        try:
            if kind == "grid":
                values = tuple(axis.grid_values())
                dtype = column_dtype(list(values))
                plan = AxisPlan(path, kind, dtype, values=values)
            elif kind == "choice":
                values = tuple(axis.choice.values)
                dtype = column_dtype(list(values))
                p = tuple(axis.choice.p) if axis.choice.p is not None else None
                plan = AxisPlan(path, kind, dtype, values=values, params=(p,))
            elif kind == "uniform":
                plan = AxisPlan(path, kind, "float64", params=(axis.uniform.low, axis.uniform.high))
            else:
                plan = AxisPlan(path, kind, "float64", params=(axis.normal.mean, axis.normal.std))
        except ValueError as err:
            fail(f"axes.{path}: values {err}")
        for v in plan.values:  # each grid/choice value must make a valid scenario on its own
            try:
                build_scenario(tree, {**spec.fixed, path: v})
            except SweepSpecError as err:
                fail(f"axes.{path}: value {v!r} is invalid: {err}")
        axes.append(plan)

    grid_shape = tuple(len(a.values) for a in axes if a.kind == "grid")
    n_points = int(np.prod(grid_shape)) if grid_shape else 1
    plan = SweepPlan(
        spec=spec,
        base=tree,
        axes=tuple(axes),
        digest=spec_digest(spec, tree),
        n_points=n_points,
        n_trials=n_points * spec.trials,
        chunk_size=spec.chunk_size,
        grid_shape=grid_shape,
    )
    _, overrides = trial_parameters(plan, np.array([0]))  # all axes together, as trial 0
    try:
        build_scenario(tree, overrides[0])
    except SweepSpecError as err:
        fail(f"trial 0: {err}")
    beyond = [t for t in spec.record if t >= plan.n_trials]
    if beyond:
        fail(f"record: trial {beyond[0]} does not exist (the sweep has {plan.n_trials} trials)")
    return plan


def load_plan(path: str | Path) -> SweepPlan:
    """Read a sweep file and make its plan (errors: one line, SweepSpecError)."""
    spec, folder = read_spec_file(path)
    return make_plan(spec, folder, source=str(path))


# ----------------------------------------------------------------------------- trials


def _draw(axis: AxisPlan, rng: np.random.Generator):
    if axis.kind == "uniform":
        return rng.uniform(*axis.params)
    if axis.kind == "normal":
        return rng.normal(*axis.params)
    p = axis.params[0]
    return axis.values[int(rng.choice(len(axis.values), p=p))]


def trial_seeding(root: int, trials, generators: bool = True):
    """Engine keys (uint64 array) and parameter generators of the given trials.

    ``generators[j]`` is ``default_rng(trial_seed(root, trials[j]))`` (used at
    once: the vectorised path reuses one generator). Vectorised by
    :mod:`losavoid.experiments.seeding` when a sample checks out against
    numpy's own objects, else made one by one with numpy.
    """
    trials = np.asarray(trials, dtype=np.int64)
    if seeding.check_against_numpy(root, trials):
        keys = seeding.trial_keys(root, trials)
        gens = seeding.TrialGenerators(root, trials) if generators else None
        return keys, gens
    seqs = [trial_seed(root, t) for t in trials]
    keys = np.array([engine_key(q) for q in seqs], dtype=np.uint64)
    return keys, ([np.random.default_rng(q) for q in seqs] if generators else None)


def trial_columns(plan: SweepPlan, trials: np.ndarray, gens=None) -> dict[str, list | np.ndarray]:
    """Every axis's values for the given trial indices, one column per axis (axis order).

    ``gens``: the trials' generators, if already made (see :func:`trial_seeding`).
    When every drawn axis is ``uniform`` and the generators are the vectorised
    ones, the draws are made for all trials at once
    (:func:`losavoid.experiments.seeding.uniform_doubles`, the same numbers).
    """
    trials = np.asarray(trials, dtype=np.int64)
    points = trials // plan.spec.trials
    columns: dict[str, list | np.ndarray] = {a.name: [] for a in plan.axes}
    if plan.grid_shape:
        sub = np.unravel_index(points, plan.grid_shape)
        for a, idx in zip(plan.grid_axes, sub, strict=True):
            columns[a.name] = [a.values[i] for i in idx.tolist()]
    randoms = plan.random_axes
    if randoms and gens is None:
        _, gens = trial_seeding(plan.spec.seed, trials)
    vectorised = isinstance(gens, seeding.TrialGenerators)
    if randoms and vectorised and all(a.kind == "uniform" for a in randoms):
        u = seeding.uniform_doubles(gens.states, len(randoms))
        for k, a in enumerate(randoms):  # Generator.uniform: low + (high - low) * random()
            low, high = a.params
            columns[a.name] = low + (high - low) * u[:, k]
        return columns
    for j in range(len(trials)) if randoms else ():
        rng = gens[j]
        for a in randoms:  # axis order, one draw each
            columns[a.name].append(_draw(a, rng))
    return columns


def trial_overrides(plan: SweepPlan, columns: dict, rows) -> list[dict]:
    """The override mappings (``fixed`` and every axis) of the given rows of ``columns``."""
    names = [a.name for a in plan.axes]
    fixed = dict(plan.spec.fixed)
    return [{**fixed, **{n: columns[n][j] for n in names}} for j in rows]


def trial_parameters(plan: SweepPlan, trials: np.ndarray, gens=None) -> tuple[dict, list[dict]]:
    """Parameter columns and per-trial override mappings for the given trial indices."""
    columns = trial_columns(plan, trials, gens)
    return columns, trial_overrides(plan, columns, range(len(np.atleast_1d(trials))))


__all__ = [
    "AxisPlan",
    "SweepPlan",
    "engine_key",
    "load_plan",
    "make_plan",
    "trial_columns",
    "trial_overrides",
    "trial_parameters",
    "trial_seed",
    "trial_seeding",
]
