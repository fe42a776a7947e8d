"""Where a sweep's chunks are computed: this process, a local process pool, or Dask.

Each backend is an iterator of finished chunks (:data:`Done`) for the chunk
indices it is given; the process that iterates it is the only writer.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import signal
import threading
import time
from collections.abc import Iterator

import pyarrow as pa

from losavoid.experiments.compute import compute_chunk_full
from losavoid.experiments.trials import SweepPlan

# ----------------------------------------------------------------------------- backends

_POOL_PLAN: SweepPlan | None = None


def _exit_with_parent(parent: int, period: float = 0.5) -> None:
    """End this worker process when its parent is gone (killed with SIGKILL, say)."""
    while os.getppid() == parent:
        time.sleep(period)
    os._exit(1)


def _pool_init(plan: SweepPlan, parent: int) -> None:
    global _POOL_PLAN
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C
    threading.Thread(target=_exit_with_parent, args=(parent,), daemon=True).start()
    _POOL_PLAN = plan


Done = tuple[int, pa.Table, pa.Table | None]  # chunk index, rows, trajectories


def _pool_task(c: int) -> Done:
    return (c, *compute_chunk_full(_POOL_PLAN, c, engine_threads=1))


def _run_serial(plan, pending) -> Iterator[Done]:
    """Chunks in this process, one ahead: chunk c + 1 computes while the caller writes c.

    The engine releases the GIL, so the caller's Parquet writing and the next chunk's set-up
    use the core the parallel kernel leaves idle between chunks. At most one chunk is computed
    ahead of the one handed out; an error of a chunk surfaces when the caller reaches it,
    after every chunk before it was handed out.
    """
    from concurrent.futures import ThreadPoolExecutor

    todo = list(pending)
    if len(todo) <= 1:
        for c in todo:
            yield (c, *compute_chunk_full(plan, c))
        return
    ahead = ThreadPoolExecutor(1, thread_name_prefix="losavoid-chunk")
    try:
        fut = ahead.submit(compute_chunk_full, plan, todo[0])
        for i, c in enumerate(todo):
            done = fut.result()
            if i + 1 < len(todo):
                fut = ahead.submit(compute_chunk_full, plan, todo[i + 1])
            yield (c, *done)
    finally:
        ahead.shutdown(wait=True, cancel_futures=True)


def _run_pool(plan, pending, processes) -> Iterator[Done]:
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    ctx = mp.get_context("spawn")
    pool = ProcessPoolExecutor(
        processes, mp_context=ctx, initializer=_pool_init, initargs=(plan, os.getpid())
    )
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


__all__ = ["Done", "dask_client"]
