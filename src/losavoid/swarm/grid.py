"""Uniform-grid neighbour search, compiled: near-linear cost in the number of bodies.

Every step the bodies (robots, then disc obstacles) are sorted into square cells
of side ``cell`` (m) by a counting sort (:func:`grid_build`, O(bodies + cells));
the bodies whose centres are within ``cell`` of a point are all in the 3 x 3
block of cells around it (:func:`grid_candidates`). The caller filters the
candidates by distance. With ``cell`` at least the largest centre distance at
which two bodies interact (sensing reach plus both radii), nothing within reach
is missed (``tests/test_swarm_grid.py`` checks it against brute force).

The grid spans the bodies' bounding box; when that would need more than
``max_cells`` cells (bodies spread far apart) the cell side doubles until it fits,
which keeps memory bounded and changes no result (cells only get larger).
"""

from __future__ import annotations

import numpy as np
from numba.extending import register_jitable


@register_jitable
def grid_build(bx, by, nb, cell, cell_start, order, cursor):
    """Sort bodies ``0..nb-1`` at ``(bx, by)`` (m) into cells of side >= ``cell`` (m).

    ``cell_start`` (C + 1,), ``order`` (>= nb,) and ``cursor`` (C + 1,) are
    preallocated int64 work arrays (C = ``len(cell_start) - 1`` the cell budget).
    Returns ``(x0, y0, cell, nx, ny)``: the grid's corner (m), its cell side (m)
    and its shape; cell ``(gx, gy)`` holds ``order[cell_start[c]:cell_start[c + 1]]``,
    ``c = gy * nx + gx``.
    """
    max_cells = len(cell_start) - 1
    x0, y0, x1, y1 = np.inf, np.inf, -np.inf, -np.inf
    for b in range(nb):
        x0 = min(x0, bx[b])
        x1 = max(x1, bx[b])
        y0 = min(y0, by[b])
        y1 = max(y1, by[b])
    if nb == 0:
        x0, y0, x1, y1 = 0.0, 0.0, 0.0, 0.0
    nx = int((x1 - x0) / cell) + 1
    ny = int((y1 - y0) / cell) + 1
    while nx * ny > max_cells:
        cell *= 2.0
        nx = int((x1 - x0) / cell) + 1
        ny = int((y1 - y0) / cell) + 1
    nc = nx * ny
    for c in range(nc + 1):
        cursor[c] = 0
    for b in range(nb):
        gx = min(int((bx[b] - x0) / cell), nx - 1)
        gy = min(int((by[b] - y0) / cell), ny - 1)
        cursor[gy * nx + gx + 1] += 1
    cell_start[0] = 0
    for c in range(nc):
        cell_start[c + 1] = cell_start[c] + cursor[c + 1]
        cursor[c] = cell_start[c]
    for b in range(nb):
        gx = min(int((bx[b] - x0) / cell), nx - 1)
        gy = min(int((by[b] - y0) / cell), ny - 1)
        c = gy * nx + gx
        order[cursor[c]] = b
        cursor[c] += 1
    return x0, y0, cell, nx, ny


@register_jitable(inline="always")
def grid_block(x, y, x0, y0, cell, nx, ny):
    """The 3 x 3 cells around ``(x, y)`` (m), clipped to the grid: ``(gx0, gx1, gy0, gy1)``,
    columns ``gx0..gx1 - 1`` of rows ``gy0..gy1 - 1`` (empty when ``gx0 >= gx1``). The
    bodies of one row's columns are one run, ``order[cell_start[gy nx + gx0]:cell_start[gy
    nx + gx1]]`` (the counting sort lays the cells out row by row)."""
    cx = int(np.floor((x - x0) / cell))
    cy = int(np.floor((y - y0) / cell))
    return max(cx - 1, 0), min(cx + 2, nx), max(cy - 1, 0), min(cy + 2, ny)


@register_jitable
def grid_candidates(x, y, x0, y0, cell, nx, ny, cell_start, order, out):
    """Bodies in the 3 x 3 cells around ``(x, y)`` (m) into ``out``; returns their count.

    Every body whose centre is within ``cell`` of ``(x, y)`` is among them
    (``(x, y)`` may lie outside the grid; then the block is clipped to it).
    """
    gx0, gx1, gy0, gy1 = grid_block(x, y, x0, y0, cell, nx, ny)
    n = 0
    if gx0 >= gx1:
        return n
    for gy in range(gy0, gy1):
        for q in range(cell_start[gy * nx + gx0], cell_start[gy * nx + gx1]):
            out[n] = order[q]
            n += 1
    return n


def grid_work(nb: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The work arrays of :func:`grid_build` for ``nb`` bodies (a budget of 4 nb + 64 cells)."""
    cells = 4 * nb + 64
    return (np.zeros(cells + 1, np.int64), np.zeros(max(nb, 1), np.int64),
            np.zeros(cells + 1, np.int64))  # fmt: skip


__all__ = ["grid_block", "grid_build", "grid_candidates", "grid_work"]
