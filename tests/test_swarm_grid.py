"""The swarm's uniform-grid neighbour search equals brute force (hypothesis)."""

from __future__ import annotations

import numba
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from losavoid.swarm.grid import grid_build, grid_candidates, grid_work


@numba.njit(cache=False)
def _neighbours(bx, by, cell, cell_start, order, cursor):
    """For every body, a (nb, nb) bool matrix of the grid's candidates (compiled)."""
    nb = len(bx)
    x0, y0, c, nx, ny = grid_build(bx, by, nb, cell, cell_start, order, cursor)
    out = np.zeros((nb, nb), np.bool_)
    dup = np.zeros(nb, np.int64)
    cand = np.zeros(max(nb, 1), np.int64)
    for i in range(nb):
        n = grid_candidates(bx[i], by[i], x0, y0, c, nx, ny, cell_start, order, cand)
        for q in range(n):
            if out[i, cand[q]]:
                dup[i] += 1
            out[i, cand[q]] = True
    return out, dup, c


points = st.lists(
    st.tuples(st.floats(-50, 50, allow_nan=False), st.floats(-50, 50, allow_nan=False)),
    min_size=1,
    max_size=60,
)


@settings(max_examples=150, deadline=None)
@given(points, st.floats(0.2, 8.0), st.booleans())
def test_grid_candidates_hold_every_neighbour_once(pts, cell, tiny_budget):
    """Every body within ``cell`` (centre to centre) is a candidate, each candidate once, and
    every body is in exactly one cell; with a budget of 4 cells the cell side grows and
    nothing is lost."""
    xy = np.array(pts, float)
    bx, by = xy[:, 0].copy(), xy[:, 1].copy()
    if tiny_budget:
        cs, order, cur = np.zeros(5, np.int64), np.zeros(len(bx), np.int64), np.zeros(5, np.int64)
    else:
        cs, order, cur = grid_work(len(bx))
    cand, dup, used = _neighbours(bx, by, cell, cs, order, cur)
    d = np.hypot(bx[:, None] - bx[None, :], by[:, None] - by[None, :])
    near = d <= cell
    assert (cand | ~near).all(), "a neighbour within the cell side was missed"
    assert not dup.any(), "a body was listed twice"
    assert used >= cell
    assert sorted(order[: len(bx)]) == list(range(len(bx)))
    # the filtered candidates are exactly brute force's neighbours
    assert ((cand & near) == near).all()


def test_grid_python_and_compiled_agree():
    """The functions run as plain Python too (register_jitable) and give the same cells."""
    rng = np.random.default_rng(3)
    bx, by = rng.uniform(-10, 10, 40), rng.uniform(-10, 10, 40)
    a = grid_work(40)
    b = grid_work(40)
    ra = grid_build(bx, by, 40, 1.5, *a)
    compiled, _, _ = _neighbours(bx, by, 1.5, *b)
    assert (a[0] == b[0]).all() and (a[1] == b[1]).all()
    out = np.zeros(40, np.int64)
    for i in range(40):
        n = grid_candidates(bx[i], by[i], *ra, a[0], a[1], out)
        assert set(out[:n]) == set(np.flatnonzero(compiled[i]))
