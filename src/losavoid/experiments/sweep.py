"""Seeded Monte Carlo sweeps over scenario parameters: serial, local processes, or Dask.

``run_sweep(spec, out)`` turns a :class:`~losavoid.experiments.sweep_spec.SweepSpec`
into one Parquet file with one row per trial: ``trial, point, replicate, seed``,
the axis parameters (one column per axis, named by its path), and the engine's
metrics. Trials are computed in chunks of ``spec.chunk_size`` consecutive trial
indices; each chunk is a single batched engine call.

Chunks are written atomically (temporary file, fsync, ``os.replace``) into
``OUT.chunks/`` beside ``OUT`` as they finish, so an interrupted sweep (Ctrl-C,
a crash, a lost machine) leaves only complete chunks behind, and
``resume=True`` computes only the missing ones. When every chunk is present
they are concatenated in trial order into ``OUT`` (also atomically) and the
chunk folder is removed. A trial's row depends only on ``(spec, trial)``, so
serial, multi-process and Dask runs, with or without interruptions, give
identical files.

Backends (all run :func:`compute_chunk`; the process that called
:func:`run_sweep` is the only writer):

* ``processes=1``: in this process (the engine uses all cores itself);
* ``processes=N`` (default: one per core): a local process pool, each process
  running whole chunks with one engine thread;
* ``workers=N``: a Dask distributed ``LocalCluster`` of N single-threaded
  worker processes;
* ``scheduler="tcp://host:port"``: an existing Dask cluster (workers need
  losavoid installed; results come back to this process, so the workers need
  no shared file system).
"""

from __future__ import annotations

import contextlib
import json
import math
import multiprocessing as mp
import os
import shutil
import signal
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from dataclasses import fields as dataclass_fields
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
from pydantic import BaseModel, ValidationError

from losavoid.experiments import seeding
from losavoid.experiments.sweep_spec import (
    DERIVED_OBSTACLE_PARAMS,
    SPEED_KINDS,
    Scalar,
    SweepSpec,
    SweepSpecError,
    _obstacle_derived,
    check_parameter_path,
    column_dtype,
    format_validation_error,
    read_spec_file,
    spec_digest,
    split_path,
)
from losavoid.scenario import Scenario, load_scenario
from losavoid.sim.engine import Batch, simulate_batch

METADATA_KEY = b"losavoid.sweep"
INDEX_COLUMNS = ("trial", "point", "replicate", "seed")
_ENGINE_LOCK = threading.Lock()  # one engine call per process at a time (it is parallel itself)


# ----------------------------------------------------------------------------- seeds


def trial_seed(root_seed: int, trial: int) -> np.random.SeedSequence:
    """Trial ``trial``'s SeedSequence: ``SeedSequence(root_seed, spawn_key=(trial,))``."""
    return np.random.SeedSequence(root_seed, spawn_key=(int(trial),))


def engine_key(seq: np.random.SeedSequence) -> np.uint64:
    """The engine's noise key for a SeedSequence (the engine's own rule)."""
    return seq.generate_state(1, np.uint64)[0]


# ----------------------------------------------------------------------------- overrides


def _get(node, key):
    """``node[key]`` of a mapping or list, or the field ``key`` of a pydantic model."""
    return getattr(node, key) if isinstance(node, BaseModel) else node[key]


_FIELD_NAMES: dict[type, tuple[str, ...]] = {}


def _fields(model: BaseModel) -> dict:
    """A model's fields as a new mapping (values not copied)."""
    cls = type(model)
    names = _FIELD_NAMES.get(cls)
    if names is None:
        names = _FIELD_NAMES[cls] = tuple(cls.model_fields)
    return {f: getattr(model, f) for f in names}


class _CopyOnWrite:
    """A scenario tree whose containers are copied only where an override writes.

    The tree may mix mappings, lists and (frozen, already validated) pydantic
    models; a model on an override's path becomes a mapping of its fields.
    Unchanged sub-trees stay shared with the base: pydantic takes a model
    instance as it is, so re-validating the tree checks exactly what changed,
    plus every validator above it up to the whole scenario.
    """

    def __init__(self, tree):
        self.root = _fields(tree) if isinstance(tree, BaseModel) else dict(tree)
        self._own = {id(self.root)}

    def node(self, parts) -> dict | list:
        """The container at ``parts``, made this tree's own (copied) on the way down."""
        node = self.root
        for p in parts:
            child = node[p]
            if id(child) not in self._own:
                if isinstance(child, BaseModel):
                    child = _fields(child)
                else:
                    child = dict(child) if isinstance(child, dict) else list(child)
                node[p] = child
                self._own.add(id(child))
            node = child
        return node


def apply_overrides(tree, overrides: dict[str, Scalar]) -> dict:
    """A copy of a scenario mapping (or Scenario) with dotted-path overrides applied.

    Plain paths first, then the derived obstacle parameters ``heading``,
    ``speed``, ``speed_ratio`` (see :mod:`losavoid.experiments.sweep_spec`;
    the ratio uses the overridden ``robot.speed``).
    """
    cow = _CopyOnWrite(tree)
    out = cow.root
    derived: dict[int, dict[str, float]] = {}
    for path, value in overrides.items():
        value = value.item() if isinstance(value, np.generic) else value
        parts = split_path(path)
        d = _obstacle_derived(parts)
        if d is not None:
            derived.setdefault(d[0], {})[d[1]] = value
        else:
            cow.node(parts[:-1])[parts[-1]] = value
    for i, params in derived.items():
        ob = cow.node(["obstacles", i])
        kind = ob.get("kind", "constant")
        if kind != "constant" and ({"collision_time", "miss_distance"} & set(params)):
            raise SweepSpecError(
                f"obstacles.{i}: collision_time needs a constant-velocity obstacle"
            )
        ratio = params.get("speed_ratio")
        cruise = float(_get(out["robot"], "speed"))
        speed = float(ratio) * cruise if ratio is not None else None
        speed = float(params["speed"]) if "speed" in params else speed
        if kind in SPEED_KINDS:
            if "heading" in params:
                raise SweepSpecError(f"obstacles.{i}.heading: obstacle {i} of kind {kind!r}")
            if speed is not None:
                ob["speed"] = speed
            continue
        vel = cow.node(["obstacles", i, "velocity"])
        vx, vy = float(vel["x"]), float(vel["y"])
        if speed is None:
            speed = math.hypot(vx, vy)
        if "heading" in params:
            heading = float(params["heading"])
        elif vx == 0.0 and vy == 0.0 and speed != 0.0:
            raise SweepSpecError(
                f"obstacles.{i}.speed_ratio: obstacle {i} does not move in the base scenario, "
                f"so it has no heading to keep; set obstacles.{i}.heading as well"
            )
        else:
            heading = math.atan2(vy, vx)
        vel["x"], vel["y"] = speed * math.cos(heading), speed * math.sin(heading)
        if "collision_time" in params:
            _place_on_collision_course(out, i, params["collision_time"], params)
        elif "miss_distance" in params:
            raise SweepSpecError(
                f"obstacles.{i}.miss_distance: needs obstacles.{i}.collision_time as well"
            )
    return out


def _place_on_collision_course(tree: dict, i: int, t_meet: float, params: dict) -> None:
    r = tree["robot"]
    start = _get(r, "start")
    x0, y0 = float(_get(start, "x")), float(_get(start, "y"))
    psi = float(_get(start, "heading"))
    v, t_meet = float(_get(r, "speed")), float(t_meet)
    miss = float(params.get("miss_distance", 0.0))
    px = x0 + v * t_meet * math.cos(psi) - miss * math.sin(psi)
    py = y0 + v * t_meet * math.sin(psi) + miss * math.cos(psi)
    ob = tree["obstacles"][i]
    vel = ob["velocity"]
    ob["start"] = {"x": px - float(vel["x"]) * t_meet, "y": py - float(vel["y"]) * t_meet}


def build_scenario(tree, overrides: dict[str, Scalar]):
    """Apply overrides to a scenario mapping (or Scenario) and re-validate it.

    A bad value raises SweepSpecError naming its path.
    """
    data = apply_overrides(tree, overrides)
    try:
        return Scenario.model_validate(data)
    except ValidationError as err:
        shown = ", ".join(f"{k}={v!r}" for k, v in overrides.items())
        raise SweepSpecError(
            f"{format_validation_error(err)} (with {shown or 'no overrides'})"
        ) from None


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
            fail(f"fixed.{path}: {err}")
    for path in spec.axes:
        try:
            check_parameter_path(tree, path)
        except ValueError as err:
            fail(f"axes.{path}: {err}")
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


# ----------------------------------------------------------------------------- one chunk


def _draw(axis: AxisPlan, rng: np.random.Generator):
    if axis.kind == "uniform":
        return rng.uniform(*axis.params)
    if axis.kind == "normal":
        return rng.normal(*axis.params)
    p = axis.params[0]
    return axis.values[int(rng.choice(len(axis.values), p=p))]


def _arrow_column(values, dtype: str) -> pa.Array:
    if dtype == "str":
        return pa.array(list(values), type=pa.string())
    return pa.array(np.asarray(values, dtype=dtype))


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


def trial_parameters(plan: SweepPlan, trials: np.ndarray, gens=None) -> tuple[dict, list[dict]]:
    """Parameter columns and per-trial override mappings for the given trial indices.

    ``gens``: the trials' generators, if already made (see :func:`trial_seeding`).
    """
    trials = np.asarray(trials, dtype=np.int64)
    points = trials // plan.spec.trials
    columns: dict[str, list] = {a.name: [] for a in plan.axes}
    if plan.grid_shape:
        sub = np.unravel_index(points, plan.grid_shape)
        for a, idx in zip(plan.grid_axes, sub, strict=True):
            columns[a.name] = [a.values[i] for i in idx]
    randoms = plan.random_axes
    if randoms and gens is None:
        _, gens = trial_seeding(plan.spec.seed, trials)
    for j in range(len(trials)) if randoms else ():
        rng = gens[j]
        for a in randoms:  # axis order, one draw each
            columns[a.name].append(_draw(a, rng))
    names = [a.name for a in plan.axes]
    fixed = dict(plan.spec.fixed)
    overrides = [{**fixed, **{n: columns[n][j] for n in names}} for j in range(len(trials))]
    return columns, overrides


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
                [x for v in vals for x in v] if isinstance(vals[0], list) else np.concatenate(vals)
            )
    except ValueError:  # e.g. different numbers of obstacles: pad the general way
        return Batch.from_scenarios([s for s, n in runs for _ in range(n)])
    return Batch(**kw)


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
    columns, overrides = trial_parameters(plan, trials, gens)
    base = _base_scenario(plan)
    if plan.random_axes:  # every trial its own scenario
        batch = Batch.from_scenarios(
            [_trial_scenario(base, o, a + j) for j, o in enumerate(overrides)]
        )
    else:  # one scenario per grid point, tiled over its trials
        points = (trials // plan.spec.trials).tolist()
        runs: list[tuple[object, int]] = []
        for j, p in enumerate(points):
            if j and p == points[j - 1]:
                runs[-1] = (runs[-1][0], runs[-1][1] + 1)
            else:
                runs.append((_trial_scenario(base, overrides[j], a + j), 1))
        batch = _tiled_batch(runs)
    wanted = [t - a for t in plan.spec.record if a <= t < b]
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
        traj = pa.Table.from_pandas(pd.concat(frames, ignore_index=True), preserve_index=False)
    data = {
        "trial": pa.array(trials),
        "point": pa.array(trials // plan.spec.trials),
        "replicate": pa.array(trials % plan.spec.trials),
        "seed": pa.array(keys),
    }
    for ax in plan.axes:
        data[ax.name] = _arrow_column(columns[ax.name], ax.dtype)
    for name in sorted(res.metrics):
        data[name] = pa.array(np.asarray(res.metrics[name]))
    return pa.table(data), traj


# ----------------------------------------------------------------------------- chunk store


def _atomic_write_table(table: pa.Table, path: Path, metadata: dict | None = None) -> None:
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    if metadata:
        table = table.replace_schema_metadata({**(table.schema.metadata or {}), **metadata})
    try:
        with open(tmp, "wb") as f:
            pq.write_table(table, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


class ChunkStore:
    """Complete chunks of one sweep, in ``OUT.chunks/chunk-NNNNNN.parquet``."""

    def __init__(self, out: str | Path, plan: SweepPlan):
        self.out = Path(out)
        self.plan = plan
        self.dir = self.out.with_name(self.out.name + ".chunks")

    def chunk_path(self, c: int) -> Path:
        return self.dir / f"chunk-{c:06d}.parquet"

    @property
    def manifest(self) -> dict:
        p = self.plan
        return {
            "digest": p.digest,
            "n_trials": p.n_trials,
            "chunk_size": p.chunk_size,
            "n_chunks": p.n_chunks,
        }

    def done(self) -> set[int]:
        if not self.dir.is_dir():
            return set()
        out = set()
        for f in self.dir.glob("chunk-*.parquet"):
            with contextlib.suppress(ValueError):
                out.add(int(f.stem.split("-")[1]))
        return {c for c in out if 0 <= c < self.plan.n_chunks}

    def prepare(self, resume: bool) -> set[int]:
        """Set up the folder; returns the chunks already complete (only when resuming)."""
        mpath = self.dir / "manifest.json"
        if resume and self.dir.is_dir() and mpath.is_file():
            found = json.loads(mpath.read_text())
            if found.get("digest") != self.plan.digest:
                raise SweepSpecError(
                    f"--resume: {self.dir} holds chunks of a different sweep "
                    "(the spec or its base scenario changed); drop --resume to start over"
                )
            for tmp in self.dir.glob(".*.tmp-*"):
                tmp.unlink()
            return self.done()
        if self.dir.exists():
            shutil.rmtree(self.dir)
        self.dir.mkdir(parents=True)
        tmp = mpath.with_name(".manifest.json.tmp")
        tmp.write_text(json.dumps(self.manifest, indent=1))
        os.replace(tmp, mpath)
        return set()

    def traj_path(self, c: int) -> Path:
        return self.dir / f"traj-{c:06d}.parquet"

    @property
    def trajectories_path(self) -> Path:
        """Where the recorded trials' trajectories go: ``results.trajectories.parquet``."""
        return self.out.with_name(self.out.stem + ".trajectories.parquet")

    def write(self, c: int, table: pa.Table, traj: pa.Table | None = None) -> None:
        """Write chunk c (its trajectories first: a chunk file means all of it is there)."""
        if traj is not None:
            _atomic_write_table(traj, self.traj_path(c))
        _atomic_write_table(table, self.chunk_path(c))

    def assemble(self) -> None:
        """Concatenate every chunk in order into OUT (atomically), then remove the folder."""
        meta = {METADATA_KEY: json.dumps(sweep_metadata(self.plan), sort_keys=True).encode()}
        tmp = self.out.with_name(f".{self.out.name}.tmp-{os.getpid()}")
        writer = None
        try:
            with open(tmp, "wb") as f:
                for c in range(self.plan.n_chunks):
                    table = pq.read_table(self.chunk_path(c))
                    table = table.replace_schema_metadata(meta)
                    if writer is None:
                        writer = pq.ParquetWriter(f, table.schema)
                    writer.write_table(table)
                writer.close()
                writer = None
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, self.out)
        finally:
            if writer is not None:
                writer.close()
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()
        trajs = sorted(self.dir.glob("traj-*.parquet"))
        if trajs:
            table = pa.concat_tables(pq.read_table(p) for p in trajs)
            _atomic_write_table(table, self.trajectories_path, meta)
        shutil.rmtree(self.dir)


def sweep_metadata(plan: SweepPlan) -> dict:
    """What is stored in the result file's schema metadata under ``losavoid.sweep``."""
    from losavoid import __version__

    return {
        "digest": plan.digest,
        "spec": plan.spec.model_dump(mode="json"),
        "base_scenario": plan.base,
        "n_trials": plan.n_trials,
        "n_points": plan.n_points,
        "parameters": [a.name for a in plan.axes],
        "losavoid_version": __version__,
        "seed_rule": "trial i: SeedSequence(seed, spawn_key=(i,)); draws from default_rng of it",
    }


def read_sweep_metadata(path: str | Path) -> dict | None:
    """The ``losavoid.sweep`` metadata of a result file (None if absent)."""
    meta = pq.read_schema(path).metadata or {}
    raw = meta.get(METADATA_KEY)
    return json.loads(raw) if raw else None


# ----------------------------------------------------------------------------- backends

_POOL_PLAN: SweepPlan | None = None


def _pool_init(plan: SweepPlan) -> None:
    global _POOL_PLAN
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C
    _POOL_PLAN = plan


Done = tuple[int, pa.Table, pa.Table | None]  # chunk index, rows, trajectories


def _pool_task(c: int) -> Done:
    return (c, *compute_chunk_full(_POOL_PLAN, c, engine_threads=1))


def _run_serial(plan, pending) -> Iterator[Done]:
    for c in pending:
        yield (c, *compute_chunk_full(plan, c))


def _run_pool(plan, pending, processes) -> Iterator[Done]:
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    ctx = mp.get_context("spawn")
    pool = ProcessPoolExecutor(processes, mp_context=ctx, initializer=_pool_init, initargs=(plan,))
    todo = list(pending)[::-1]
    running: set = set()
    try:
        while todo or running:
            while todo and len(running) < 2 * processes:  # a short queue: Ctrl-C stops fast
                running.add(pool.submit(_pool_task, todo.pop()))
            finished, running = wait(running, return_when=FIRST_COMPLETED)
            for fut in finished:
                yield fut.result()
    finally:
        procs = list(getattr(pool, "_processes", {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for p in procs:  # a worker may be deep in a long chunk: do not wait for it
            if p.is_alive():
                p.terminate()
        for p in procs:
            p.join(timeout=5)


def _dask_task(plan: SweepPlan, c: int, engine_threads: int | None) -> Done:
    return (c, *compute_chunk_full(plan, c, engine_threads=engine_threads))


def _run_dask(plan, pending, client, engine_threads, retries) -> Iterator[Done]:
    from distributed import as_completed

    futures = [
        client.submit(
            _dask_task,
            plan,
            c,
            engine_threads,
            key=f"losavoid-sweep-{plan.digest}-{c}",
            pure=False,
            retries=retries,
        )
        for c in pending
    ]
    try:
        for fut in as_completed(futures):
            done = fut.result()
            fut.release()
            yield done
    finally:
        client.cancel([f for f in futures if not f.done()])


@contextlib.contextmanager
def dask_client(workers: int | None = None, scheduler: str | None = None):
    """A Dask client: to ``scheduler`` if given, else to a new LocalCluster of ``workers``."""
    import logging

    from distributed import Client, LocalCluster

    if scheduler:
        with Client(scheduler) as client:
            yield client
        return
    with (
        LocalCluster(
            n_workers=workers or os.cpu_count() or 1,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            silence_logs=logging.CRITICAL,  # a failing chunk is reported once, by us
        ) as cluster,
        Client(cluster) as client,
    ):
        yield client


# ----------------------------------------------------------------------------- driver


@dataclass
class SweepResult:
    """What :func:`run_sweep` did. ``path`` holds one row per trial."""

    path: Path
    n_trials: int
    n_chunks: int
    computed_chunks: int  # chunks computed in this call (the others were already written)
    computed_trials: int
    seconds: float  # wall time of this call, including start-up and assembly

    @property
    def trials_per_second(self) -> float:
        return self.computed_trials / self.seconds if self.seconds > 0 else float("nan")


ProgressHook = Callable[[int, int, int], None]  # (chunk just written, trials done, trials total)


def run_sweep(
    spec: SweepSpec | SweepPlan | str | Path,
    out: str | Path,
    *,
    processes: int | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    client=None,
    resume: bool = False,
    progress: bool = False,
    on_chunk: ProgressHook | None = None,
    retries: int = 3,
    base_dir: str | Path | None = None,
) -> SweepResult:
    """Run a sweep into ``out`` (Parquet, one row per trial).

    ``spec``: a sweep file path, a SweepSpec (``base`` relative to ``base_dir``)
    or a plan. Backend: ``client`` (a ``distributed.Client``) or ``scheduler``
    (address) or ``workers`` (Dask LocalCluster); else ``processes`` local
    processes (default one per core; 1 = this process). ``on_chunk`` is called
    after each chunk is safely written. Raises KeyboardInterrupt after leaving
    only complete chunks behind.
    """
    if isinstance(spec, str | Path):
        plan = load_plan(spec)
    elif isinstance(spec, SweepSpec):
        plan = make_plan(spec, base_dir)
    else:
        plan = spec
    out = Path(out)
    t0 = time.perf_counter()
    store = ChunkStore(out, plan)
    if resume and not store.dir.exists() and out.is_file():
        meta = read_sweep_metadata(out)
        if meta and meta.get("digest") == plan.digest:
            return SweepResult(out, plan.n_trials, plan.n_chunks, 0, 0, 0.0)
        raise SweepSpecError(f"--resume: {out} was made by a different sweep; drop --resume")
    done = store.prepare(resume)
    pending = [c for c in range(plan.n_chunks) if c not in done]
    n_done = sum(b - a for a, b in map(plan.chunk_bounds, done))
    n_start = n_done

    with contextlib.ExitStack() as stack:
        if client is not None or scheduler or workers:
            if client is None:
                client = stack.enter_context(dask_client(workers, scheduler))
            threads = 1 if workers else None
            source = _run_dask(plan, pending, client, threads, retries)
        else:
            n_proc = processes or os.cpu_count() or 1
            n_proc = min(n_proc, len(pending)) if pending else 1
            source = _run_serial(plan, pending) if n_proc <= 1 else _run_pool(plan, pending, n_proc)
        stack.enter_context(contextlib.closing(source))
        bar = stack.enter_context(_progress(progress, plan.n_trials, n_done))
        for c, table, traj in source:
            store.write(c, table, traj)
            n_done += table.num_rows
            bar(table.num_rows)
            if on_chunk is not None:
                on_chunk(c, n_done, plan.n_trials)
    store.assemble()
    seconds = time.perf_counter() - t0
    return SweepResult(out, plan.n_trials, plan.n_chunks, len(pending), n_done - n_start, seconds)


@contextlib.contextmanager
def _progress(enabled: bool, total: int, done: int):
    if not enabled:
        yield lambda n: None
        return
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        ProgressColumn,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )
    from rich.text import Text

    class RateColumn(ProgressColumn):
        def render(self, task):
            speed = task.finished_speed or task.speed
            return Text(f"{speed:,.0f} trials/s" if speed else "- trials/s")

    prog = Progress(
        TextColumn("sweep"),
        BarColumn(),
        MofNCompleteColumn(),
        RateColumn(),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
    )
    with prog:
        task = prog.add_task("sweep", total=total, completed=done)
        yield lambda n: prog.advance(task, n)


__all__ = [
    "DERIVED_OBSTACLE_PARAMS",
    "ChunkStore",
    "SweepPlan",
    "SweepResult",
    "apply_overrides",
    "build_scenario",
    "compute_chunk",
    "compute_chunk_full",
    "dask_client",
    "load_plan",
    "make_plan",
    "read_sweep_metadata",
    "run_sweep",
    "trial_parameters",
    "trial_seed",
    "trial_seeding",
]
