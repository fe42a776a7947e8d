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

* ``processes=1`` (default): in this process (the engine uses all cores
  itself; a chunk's set-up is a few microseconds per trial, so worker
  processes would only add their start-up);
* ``processes=N``: a local process pool, each process running whole chunks
  with one engine thread;
* ``workers=N``: a Dask distributed ``LocalCluster`` of N single-threaded
  worker processes;
* ``scheduler="tcp://host:port"``: an existing Dask cluster (workers need
  losavoid installed; results come back to this process, so the workers need
  no shared file system).

The pieces live in their own modules, re-exported here:
:mod:`~losavoid.experiments.trials` (the plan: trial layout, seeds,
parameters), :mod:`~losavoid.experiments.overrides` (scenario overrides and
derived obstacle parameters), :mod:`~losavoid.experiments.compute` (one chunk),
:mod:`~losavoid.experiments.chunks` (the chunk store) and
:mod:`~losavoid.experiments.backends` (where chunks run).
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from losavoid.experiments.backends import Done, _run_dask, _run_pool, _run_serial, dask_client
from losavoid.experiments.chunks import (
    METADATA_KEY,
    ChunkStore,
    read_sweep_metadata,
    sweep_metadata,
)
from losavoid.experiments.compute import INDEX_COLUMNS, compute_chunk, compute_chunk_full
from losavoid.experiments.overrides import apply_overrides, build_scenario
from losavoid.experiments.sweep_spec import DERIVED_OBSTACLE_PARAMS, SweepSpec, SweepSpecError
from losavoid.experiments.trials import (
    AxisPlan,
    SweepPlan,
    engine_key,
    load_plan,
    make_plan,
    trial_parameters,
    trial_seed,
    trial_seeding,
)
from losavoid.io.outputs import check_file_target, output_lock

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
    note: Callable[[str], None] | None = None,
) -> SweepResult:
    """Run a sweep into ``out`` (Parquet, one row per trial).

    ``spec``: a sweep file path, a SweepSpec (``base`` relative to ``base_dir``)
    or a plan. Backend: ``client`` (a ``distributed.Client``) or ``scheduler``
    (address) or ``workers`` (Dask LocalCluster); else ``processes`` local
    processes (default 1: this process, the engine on every core). ``on_chunk`` is called
    after each chunk is safely written. Raises KeyboardInterrupt after leaving
    only complete chunks behind. ``note`` receives one line per chunk dropped on
    resume (torn, planted, foreign) or discarded without resume.

    ``out`` is locked for the whole call (:func:`losavoid.io.outputs.output_lock`): a
    second sweep onto it raises :class:`~losavoid.io.outputs.OutputError` at once, so
    a result file is always one whole sweep's. Unwritable targets (a folder, a
    read-only or full disk) raise OutputError too, with one line.
    """
    if isinstance(spec, str | Path):
        plan = load_plan(spec)
    elif isinstance(spec, SweepSpec):
        plan = make_plan(spec, base_dir)
    else:
        plan = spec
    out = Path(out)
    t0 = time.perf_counter()
    check_file_target(out)
    with output_lock(out):
        return _run_locked(
            plan,
            out,
            t0,
            processes,
            workers,
            scheduler,
            client,
            resume,
            progress,
            on_chunk,
            retries,
            note,
        )


def _run_locked(
    plan, out, t0, processes, workers, scheduler, client, resume, progress, on_chunk, retries, note
) -> SweepResult:
    store = ChunkStore(out, plan, note)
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
            n_proc = processes or 1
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


def format_rate(rate: float) -> str:
    """A rate with three significant figures, thousands separated (``12,300``, ``0.372``)."""
    return f"{rate:,.0f}" if rate >= 100 else f"{rate:.3g}"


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
        """Trials per second computed in this run (completed since start over elapsed time);
        "first chunk..." until one chunk is done (rich's own speed needs several)."""

        def render(self, task):
            ran = task.completed - done
            if ran <= 0 or not task.elapsed:
                return Text("first chunk...")
            return Text(f"{format_rate(ran / task.elapsed)} trials/s")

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
    "INDEX_COLUMNS",
    "METADATA_KEY",
    "AxisPlan",
    "ChunkStore",
    "Done",
    "SweepPlan",
    "SweepResult",
    "apply_overrides",
    "build_scenario",
    "compute_chunk",
    "compute_chunk_full",
    "dask_client",
    "engine_key",
    "load_plan",
    "make_plan",
    "read_sweep_metadata",
    "run_sweep",
    "sweep_metadata",
    "trial_parameters",
    "trial_seed",
    "trial_seeding",
]
