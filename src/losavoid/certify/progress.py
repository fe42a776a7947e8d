"""Progress bars and thread sizing for the long certify stages (design, reach, falsify).

Each long function takes an optional ``progress(description, done, total)`` callback; the CLI
passes :meth:`StageProgress.callback`, which drives one rich bar per stage. Threads: numba's
pool is sized to the CPUs this process may run on (:func:`configure_threads`).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager

ProgressFn = Callable[[str, int, int], None]


def available_cpus() -> int:
    """CPUs this process may run on (its affinity mask where the OS has one, else cpu_count)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - platforms without sched_getaffinity
        return max(1, os.cpu_count() or 1)


def configure_threads(limit: int | None = None) -> int:
    """Size numba's thread pool to the machine (at most ``limit``); returns the count set."""
    import numba

    n = min(available_cpus(), numba.config.NUMBA_NUM_THREADS)
    if limit is not None:
        n = max(1, min(n, limit))
    numba.set_num_threads(n)
    return n


class StageProgress:
    """One rich progress bar per named stage; ``callback`` has the ``ProgressFn`` signature."""

    def __init__(self, progress) -> None:
        self._progress = progress
        self._tasks: dict[str, int] = {}

    def callback(self, stage: str) -> ProgressFn:
        """A ``progress(description, done, total)`` that updates the bar of ``stage``."""

        def update(description: str, done: int, total: int) -> None:
            if stage not in self._tasks:
                self._tasks[stage] = self._progress.add_task(stage, total=total)
            task = self._tasks[stage]
            self._progress.update(
                task, completed=done, total=total, description=f"{stage}: {description}"
            )

        return update


@contextmanager
def stage_progress(enabled: bool = True) -> Iterator[StageProgress | None]:
    """A :class:`StageProgress` on stderr, or None when disabled or stderr is not a terminal
    (so logs and captured output stay clean)."""
    from rich.console import Console

    console = Console(stderr=True)
    if not enabled or not console.is_terminal:
        yield None
        return
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
    )

    prog = Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=console,
    )
    with prog:
        yield StageProgress(prog)


def stage(sp: StageProgress | None, name: str) -> ProgressFn | None:
    """``sp.callback(name)``, or None without progress."""
    return None if sp is None else sp.callback(name)
