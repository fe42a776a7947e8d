"""Neighbour lists kept over many steps (Verlet lists with a skin), compiled.

Each robot's list holds every body (robots, then disc obstacles, by index) whose
centre was within ``lim + skin`` of it when the lists were built, ``lim = horizon
+ r_i + r_j`` the centre distance beyond which a body is neither sensed nor folded
into the metrics, and every wall (index ``nb + w``) whose nearest point was within
``horizon + skin / 2`` of its surface. As long as no body has moved more than
``skin / 2`` since the build, every body and wall within reach now is on the
list (each of two bodies moved at most ``skin / 2``, so their distance changed by
at most ``skin``), and the lists serve unchanged; the first step on which one has
moved further rebuilds them (:func:`neighbours_refresh`). The build sorts the
bodies into the uniform grid (``swarm.grid``, cells of ``cell + skin``), so it
costs about what one step of a grid rebuilt every step costs; the steps between
builds scan only the short lists.

Each list is in ascending index order whatever the grid's layout or the build's
step, so the order in which a robot meets its neighbours (which breaks a tie of
the selection rule, and fills the ``ttc`` rule's memory) does not depend on when
the lists were built: a run's results do not depend on the skin
(``tests/test_swarm_world.py`` checks it bit for bit). ``skin = 0`` rebuilds every
step a body moves.
"""

from __future__ import annotations

import numpy as np
from numba.extending import register_jitable

from losavoid.sim.kernel import _unowned  # the engine's view that counts no references
from losavoid.sim.sensors import range_to_surface
from losavoid.swarm.grid import grid_block, grid_build

SKIN = 0.5  # m: the default skin (rebuilds every ~7 steps at 0.7 m/s and dt = 0.05 s)
SLACK = 1e-9  # m: rounding allowance of the build's distance tests (a superset is harmless)


@register_jitable
def segment_nearest(x, y, ax, ay, bx, by):
    """The point of segment ``a -> b`` nearest ``(x, y)`` (m)."""
    sx, sy = bx - ax, by - ay
    ss = sx * sx + sy * sy
    u = 0.0
    if ss > 0.0:
        u = min(max(((x - ax) * sx + (y - ay) * sy) / ss, 0.0), 1.0)
    return ax + u * sx, ay + u * sy


@register_jitable
def neighbours_stale(bx, by, nb, ref_x, ref_y, half_skin):
    """Whether some body moved more than ``half_skin`` (m) since the build (or none was made:
    ``ref_x`` nan)."""
    h2 = half_skin * half_skin
    for b in range(nb):
        dx, dy = bx[b] - ref_x[b], by[b] - ref_y[b]
        if not dx * dx + dy * dy <= h2:
            return True
    return False


@register_jitable
def _room(ids, pos, more):
    """``ids`` with room for ``more`` entries after ``pos`` (a larger copy if it is too short)."""
    if pos + more <= len(ids):
        return ids
    grown = np.empty(2 * (pos + more) + 64, np.int64)
    grown[:pos] = ids[:pos]
    return grown


@register_jitable
def neighbours_build(n, nb, bx, by, br, walls, horizon, cell, skin, start, ids, cell_start,
                     order, cursor, xyr, ref_x, ref_y):  # fmt: skip
    """Build every robot's list (module docstring); returns ``ids`` (a larger copy if it was
    too short). Robot ``i``'s list is ``ids[start[i]:start[i + 1]]``.

    ``bx, by, br`` (nb,) body centres and radii (m), robots first; ``walls`` (W, 4)
    segments; ``cell`` (m) at least the largest ``lim``; the grid's work arrays as
    ``swarm.grid.grid_build`` takes them, ``xyr`` (nb, 3) for the bodies in cell order;
    ``ref_x, ref_y`` receive the
    positions the lists were built at.
    """
    x0, y0, c, nx, ny = grid_build(bx, by, nb, cell + skin, cell_start, order, cursor)
    n_w = walls.shape[0]
    # views that count no references (the arrays outlive the loop; see swarm.kernel)
    bx, by, br, start = _unowned(bx), _unowned(by), _unowned(br), _unowned(start)
    order, cell_start, xyr = _unowned(order), _unowned(cell_start), _unowned(xyr)
    for q in range(nb):  # the bodies in cell order: a row of the 3 x 3 block is one run
        b = order[q]
        xyr[q, 0], xyr[q, 1], xyr[q, 2] = bx[b], by[b], br[b]
    pos = 0
    for i in range(n):
        start[i] = pos
        first = pos
        x, y, ri = bx[i], by[i], br[i]
        gx0, gx1, gy0, gy1 = grid_block(x, y, x0, y0, c, nx, ny)
        if gx0 >= gx1:
            gy1 = gy0  # outside the grid's columns: no cell
        more = n_w
        for gy in range(gy0, gy1):
            more += cell_start[gy * nx + gx1] - cell_start[gy * nx + gx0]
        ids = _room(ids, pos, more)
        out = _unowned(ids)
        for gy in range(gy0, gy1):
            for q in range(cell_start[gy * nx + gx0], cell_start[gy * nx + gx1]):
                j = order[q]
                if j == i:
                    continue
                lim = horizon + ri + xyr[q, 2] + skin + SLACK
                dx, dy = xyr[q, 0] - x, xyr[q, 1] - y
                if dx * dx + dy * dy <= lim * lim:  # insert j into the sorted run out[first:pos]
                    p = pos
                    while p > first and out[p - 1] > j:
                        out[p] = out[p - 1]
                        p -= 1
                    out[p] = j
                    pos += 1
        for w in range(n_w):
            px, py = segment_nearest(x, y, walls[w, 0], walls[w, 1], walls[w, 2], walls[w, 3])
            if range_to_surface(px - x, py - y, 0.0) - ri <= horizon + 0.5 * skin + SLACK:
                out[pos] = nb + w  # walls after the bodies, in ascending order
                pos += 1
    start[n] = pos
    for b in range(nb):
        ref_x[b], ref_y[b] = bx[b], by[b]
    return ids


@register_jitable
def neighbours_refresh(n, nb, bx, by, br, walls, horizon, cell, skin, start, ids, cell_start,
                       order, cursor, xyr, ref_x, ref_y):  # fmt: skip
    """The lists for the bodies at ``bx, by``: rebuilt if stale, else as they are; returns
    ``ids`` (see :func:`neighbours_build`)."""
    if neighbours_stale(bx, by, nb, ref_x, ref_y, 0.5 * skin):
        ids = neighbours_build(n, nb, bx, by, br, walls, horizon, cell, skin, start, ids,
                               cell_start, order, cursor, xyr, ref_x, ref_y)  # fmt: skip
    return ids


__all__ = [
    "SKIN",
    "neighbours_build",
    "neighbours_refresh",
    "neighbours_stale",
    "segment_nearest",
]
