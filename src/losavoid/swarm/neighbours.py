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

from losavoid.sim.sensors import range_to_surface
from losavoid.swarm.grid import grid_build, grid_candidates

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
def _put(ids, pos, first, j):
    """Insert ``j`` into the sorted run ``ids[first:pos]`` (growing ``ids`` if full)."""
    if pos >= len(ids):
        grown = np.empty(2 * len(ids) + 64, np.int64)
        grown[:pos] = ids[:pos]
        ids = grown
    p = pos
    while p > first and ids[p - 1] > j:
        ids[p] = ids[p - 1]
        p -= 1
    ids[p] = j
    return ids


@register_jitable
def neighbours_build(n, nb, bx, by, br, walls, horizon, cell, skin, start, ids, cell_start,
                     order, cursor, cand, ref_x, ref_y):  # fmt: skip
    """Build every robot's list (module docstring); returns ``ids`` (a larger copy if it was
    too short). Robot ``i``'s list is ``ids[start[i]:start[i + 1]]``.

    ``bx, by, br`` (nb,) body centres and radii (m), robots first; ``walls`` (W, 4)
    segments; ``cell`` (m) at least the largest ``lim``; the grid's work arrays as
    ``swarm.grid.grid_build`` takes them, ``cand`` (nb,); ``ref_x, ref_y`` receive the
    positions the lists were built at.
    """
    x0, y0, c, nx, ny = grid_build(bx, by, nb, cell + skin, cell_start, order, cursor)
    pos = 0
    for i in range(n):
        start[i] = pos
        first = pos
        x, y, ri = bx[i], by[i], br[i]
        n_c = grid_candidates(x, y, x0, y0, c, nx, ny, cell_start, order, cand)
        for q in range(n_c):
            j = cand[q]
            if j == i:
                continue
            lim = horizon + ri + br[j] + skin + SLACK
            dx, dy = bx[j] - x, by[j] - y
            if dx * dx + dy * dy <= lim * lim:
                ids = _put(ids, pos, first, j)
                pos += 1
        for w in range(walls.shape[0]):
            px, py = segment_nearest(x, y, walls[w, 0], walls[w, 1], walls[w, 2], walls[w, 3])
            if range_to_surface(px - x, py - y, 0.0) - ri <= horizon + 0.5 * skin + SLACK:
                ids = _put(ids, pos, pos, nb + w)
                pos += 1
    start[n] = pos
    for b in range(nb):
        ref_x[b], ref_y[b] = bx[b], by[b]
    return ids


@register_jitable
def neighbours_refresh(n, nb, bx, by, br, walls, horizon, cell, skin, start, ids, cell_start,
                       order, cursor, cand, ref_x, ref_y):  # fmt: skip
    """The lists for the bodies at ``bx, by``: rebuilt if stale, else as they are; returns
    ``ids`` (see :func:`neighbours_build`)."""
    if neighbours_stale(bx, by, nb, ref_x, ref_y, 0.5 * skin):
        ids = neighbours_build(n, nb, bx, by, br, walls, horizon, cell, skin, start, ids,
                               cell_start, order, cursor, cand, ref_x, ref_y)  # fmt: skip
    return ids


__all__ = [
    "SKIN",
    "neighbours_build",
    "neighbours_refresh",
    "neighbours_stale",
    "segment_nearest",
]
