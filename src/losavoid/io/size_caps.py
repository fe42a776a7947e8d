"""Size caps checked up front: a run, a sweep or a reach grid that cannot fit is refused.

Each check returns ``None`` or a one-line reason naming the field and the estimated
size, so the models can raise it as a validation error before anything is allocated.
The memory budget is half the machine's physical memory (:func:`memory_budget`).
"""

from __future__ import annotations

import math
import os
from functools import lru_cache

MAX_STEPS = 100_000_000  # integration steps of one run (1e6 s at dt = 0.01 s)
MAX_TRIALS = 1_000_000_000  # rows of one sweep's result file
MAX_GRID_POINTS = 10_000_000  # values of one linspace axis
TRAJ_COLUMNS = 16  # recorded trajectory columns besides 2 per obstacle (float64)
RESULT_ROW_BYTES = 200  # about one sweep result row (float64 metrics and parameters)


@lru_cache(maxsize=1)
def memory_budget() -> int:
    """Bytes a single allocation may take: half the physical memory (8 GiB if unknown)."""
    try:
        return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE") // 2
    except (ValueError, OSError, AttributeError):
        return 8 * 1024**3


def human_bytes(n: float) -> str:
    """``1.2 GB`` style (powers of 1000)."""
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if n < 1000 or unit == "PB":
            return f"{n:.3g} {unit}" if unit != "B" else f"{int(n)} B"
        n /= 1000
    return f"{n:.3g} PB"  # pragma: no cover


def run_size_problem(duration: float, dt: float, delay: float, n_obstacles: int) -> str | None:
    """Why a run of ``duration`` s at ``dt`` s with a ``delay`` s sensor cannot be held, or None.

    Checked: the step count (at most :data:`MAX_STEPS`), the delay line
    (``delay / dt`` readings per trial) and the recorded trajectory (one float64 row
    per step) against :func:`memory_budget`.
    """
    steps = duration / dt
    row = 8 * (TRAJ_COLUMNS + 2 * n_obstacles)
    if not steps <= MAX_STEPS:
        return (
            f"duration {duration:g} s / dt {dt:g} s = {steps:.3g} steps: more than "
            f"{MAX_STEPS:.0e} (a recorded trajectory of {human_bytes(steps * row)})"
        )
    if steps * row > memory_budget():
        return (
            f"duration {duration:g} s / dt {dt:g} s: the recorded trajectory would take "
            f"{human_bytes(steps * row)}, more than the {human_bytes(memory_budget())} budget"
        )
    ring = delay / dt
    if not ring <= MAX_STEPS:
        line = ring * 8 * (2 + 2 * n_obstacles)
        return (
            f"sensor.delay {delay:g} s / dt {dt:g} s = a delay line of {ring:.3g} readings "
            f"({human_bytes(line)} per trial): more than {MAX_STEPS:.0e}"
        )
    return None


def sweep_size_problem(grid_sizes: list[int], trials: int) -> str | None:
    """Why a sweep of these grid axis lengths and ``trials`` per point is too large, or None."""
    points = math.prod(grid_sizes)
    total = points * trials
    if total > MAX_TRIALS:
        return (
            f"trials: {trials:,} per point x {points:.3g} grid point(s) = {total:.3g} trials: "
            f"more than {MAX_TRIALS:.0e} (a result file of about "
            f"{human_bytes(total * RESULT_ROW_BYTES)})"
        )
    return None


def linspace_problem(num: int) -> str | None:
    """Why a ``linspace`` of ``num`` points is too long, or None."""
    if num > MAX_GRID_POINTS:
        return (
            f"{num:.3g} points ({human_bytes(8 * num)} of values): "
            f"more than {MAX_GRID_POINTS:.0e} per axis"
        )
    return None


def reach_grid_bytes(n_d: int, n_eta: int) -> float:
    """Estimated bytes of the reachability solve's arrays on an n_d x n_eta grid."""
    levels = math.floor(math.log2(max(n_eta, 2))) + 1  # the sparse min-table's levels
    return float(n_d) * n_eta * (8 * 6 + 1 + 16 * levels)


def reach_grid_problem(n_d: int, n_eta: int) -> str | None:
    """Why an n_d x n_eta reach grid does not fit :func:`memory_budget`, or None."""
    need = reach_grid_bytes(n_d, n_eta)
    if need > memory_budget():
        return (
            f"n_d x n_eta = {n_d:,} x {n_eta:,} cells would take about {human_bytes(need)}, "
            f"more than the {human_bytes(memory_budget())} budget"
        )
    return None
