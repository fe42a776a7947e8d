"""Worst-case reachability of the closed loop in the (d, eta) plane: a sound certificate.

Model (docs/theory.md, SI units, radians, CCW positive), avoidance active while ``d <= R``::

    d'   = -Vr sin(eta) + w1
    eta' = omega + (-Vr cos(eta) + w2) / d
    omega in [sat(-k wrap(eta) - b) - dpsi, sat(-k wrap(eta) + b) + dpsi]

with ``|w| <= Vo_max`` (any obstacle heading), ``Vr in [Vr_min, Vr_max]``, the tracking term
``|psi_tr'| <= b`` inside the saturation and the actuator error ``|dpsi|`` outside it, all
chosen by an adversary as arbitrary measurable functions of time; ``wrap`` to ``[-pi, pi)``.
The encounter ends when ``d > R``.

Value function: ``V(s) = inf_adversary min_{0 <= t <= t_exit} d(t)``, the worst-case minimum
future separation (m). A state is *certified safe* when ``V >= dsf``.

Scheme: a cell abstraction solved by minimax dynamic programming (monotone, sound).

* Cells ``C = [d_i, d_{i+1}] x [eta_j, eta_{j+1}]`` on ``[d_min, R] x [-pi, pi)``.
* For every cell, a polygon enclosing all trajectories after one abstraction step ``T`` and
  the lowest ``d`` on the way (``tube_min``) are computed once
  (:func:`losavoid.certify.enclosure.cell_enclosure`: face lifting of the box plus six support
  lines, the law's jump at ``+-pi`` modelled).
* Bellman operator: ``(TV)(C) = min(tube_min(C), min{V(C') : C' may meet the polygon})``, with
  cells beyond ``R`` worth ``+inf`` (those trajectories ended, with a cost already
  ``>= tube_min``) and cells below ``d_min`` worth 0. With several steps per cell the best
  bound counts.

Soundness. If ``U <= T U`` then ``U(C) <= inf_{s in C} V(s)``: following any trajectory from
``s`` step by step, ``U(C) <= min(tube mins so far, U(C_n))`` for every ``n``, hence ``U(C)``
is below ``d(t)`` at every ``t`` before the exit. The solver iterates ``V <- min(V, T V)`` in
place (rows in increasing ``d``) from ``V_0(C) = d_i`` (or a warm start above the fixpoint)
down to the fixpoint, reached exactly in finitely many sweeps because every value is one of
finitely many numbers; the last sweep changing nothing *is* the check ``V = T V``. Values are
lower bounds over whole cells, so no interpolation can over-estimate. Entry values bound the
segments ``{R} x [eta_j, eta_{j+1}]`` the same way. The price is conservatism: each step may
look up one cell beyond the true image (an extra adversarial speed of about ``h / T``), which
refinement shrinks (:func:`convergence_study` reports it; :func:`refined_solve` splits the rows
and columns where the value jumps near ``dsf``: the solver is sound on any edges).
:func:`estimate` (a non-sound semi-Lagrangian value) measures the slack.

Analysis returns data (:class:`ReachResult`); plots are in ``losavoid.viz.certify_plots``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numba
import numpy as np

import losavoid.sim.jitcache  # noqa: F401  (numba cache stamped with all of losavoid's sources)
from losavoid.certify.enclosure import (
    N_SUPPORT,
    TWO_PI,
    _sat,
    _support_normals,
    cell_enclosure,
    crossing_radius,
    locate_column,
    locate_row,
    row_columns,
)
from losavoid.certify.problem import (  # noqa: F401  (re-exported: reach.model_record, ...)
    DEFAULT_STEP,
    DEFAULT_SUBSTEP,
    FINE_ETA,
    FINE_STEP,
    FINE_SUBSTEP,
    ReachProblem,
    default_d_min,
    default_step,
    model_record,
)
from losavoid.certify.spec import CertifySpec
from losavoid.io.size_caps import reach_grid_problem

# ------------------------------------------------------------------ transitions and sweeps


@numba.njit(cache=True, parallel=True)
def _enclosures(d_edges, eta_edges, m, horizons):
    """Per cell and horizon: tube_min, status, box (dl, dh, el, eh) and support values."""
    nd = d_edges.shape[0] - 1
    ne = eta_edges.shape[0] - 1
    nq = horizons.shape[0]
    tube = np.empty((nd, ne, nq))
    status = np.empty((nd, ne, nq), np.int8)
    box = np.empty((nd, ne, nq, 4))
    hs = np.empty((nd, ne, nq, N_SUPPORT))
    for i in numba.prange(nd):
        normals = np.empty((N_SUPPORT, 2))
        dc = 0.5 * (d_edges[i] + d_edges[i + 1])
        for j in range(ne):
            ec = 0.5 * (eta_edges[j] + eta_edges[j + 1])
            _support_normals(dc, ec, normals)
            cell_enclosure(
                d_edges[i],
                d_edges[i + 1],
                eta_edges[j],
                eta_edges[j + 1],
                m,
                horizons,
                normals,
                tube[i, j],
                box[i, j],
                hs[i, j],
                status[i, j],
            )
            for q in range(nq):
                if status[i, j, q] == 0 and box[i, j, q, 0] < d_edges[0]:
                    status[i, j, q] = 2  # part of the image is below the grid
                    tube[i, j, q] = 0.0
    return tube, status, box, hs


def _spacing(edges: np.ndarray) -> float:
    """The cell width when ``edges`` are uniform (exactly ``np.linspace``), else 0: the kernels
    then locate bounds among the edges instead of by index arithmetic."""
    n = len(edges) - 1
    uniform = np.array_equal(edges, np.linspace(edges[0], edges[-1], n + 1))
    return float(edges[1] - edges[0]) if uniform else 0.0


@numba.njit(cache=True)
def _row_ranges(d_edges, hd, box, status):
    """Per cell and horizon, the first target row and the number of rows (0 unless status 0)."""
    nd, ne, nq = status.shape
    first = np.zeros((nd, ne, nq), np.int32)
    count = np.zeros((nd, ne, nq), np.int64)
    for i in range(nd):
        for j in range(ne):
            for q in range(nq):
                if status[i, j, q] == 0:
                    i0 = max(locate_row(d_edges, hd, box[i, j, q, 0]), 0)
                    i1 = min(locate_row(d_edges, hd, box[i, j, q, 1]), nd - 1)
                    first[i, j, q] = i0
                    count[i, j, q] = max(i1 - i0 + 1, 0)
    return first, count


@numba.njit(cache=True, parallel=True)
def _lookups(d_edges, eta_edges, he, box, hs, first, offsets):
    """The look-up list: per target row of each (cell, horizon), column start mod n_eta, count."""
    nd = d_edges.shape[0] - 1
    ne = eta_edges.shape[0] - 1
    nq = box.shape[2]
    n_total = offsets[-1]
    rows = np.empty(n_total, np.int16)
    cols = np.empty(n_total, np.int16)
    counts = np.empty(n_total, np.int16)
    for i in numba.prange(nd):
        normals = np.empty((N_SUPPORT, 2))
        dc = 0.5 * (d_edges[i] + d_edges[i + 1])
        for j in range(ne):
            ec = 0.5 * (eta_edges[j] + eta_edges[j + 1])
            _support_normals(dc, ec, normals)
            for q in range(nq):
                c = (i * ne + j) * nq + q
                o0, o1 = offsets[c], offsets[c + 1]
                if o1 == o0:
                    continue
                j_lo = locate_column(eta_edges, he, box[i, j, q, 2])
                j_hi = locate_column(eta_edges, he, box[i, j, q, 3])
                for o in range(o0, o1):
                    r = first[i, j, q] + (o - o0)
                    a0, a1 = row_columns(
                        d_edges[r], d_edges[r + 1], j_lo, j_hi, eta_edges, he, normals, hs[i, j, q]
                    )
                    rows[o] = r
                    cols[o] = a0 % ne
                    counts[o] = min(a1 - a0 + 1, ne) if a1 >= a0 else 0
    return rows, cols, counts


@numba.njit(cache=True)
def _sparse_row(V, tab, i):
    """Refill row i of ``tab``: a sparse table of minima over the doubled (wrapped) row."""
    ne = V.shape[1]
    for j in range(2 * ne):
        tab[0, i, j] = V[i, j % ne]
    for lv in range(1, tab.shape[0]):
        half = 1 << (lv - 1)
        for j in range(2 * ne - (1 << lv) + 1):
            tab[lv, i, j] = min(tab[lv - 1, i, j], tab[lv - 1, i, j + half])


@numba.njit(cache=True)
def _sparse_rows(V, tab):
    """Fill every row of ``tab`` (see :func:`_sparse_row`)."""
    for i in range(V.shape[0]):
        _sparse_row(V, tab, i)


@numba.njit(cache=True)
def _sweep(V, tube, status, offsets, rows, cols, counts, tab, log2, row):
    """One in-place sweep of the Bellman operator, rows in increasing d; returns #changed.

    Each row is computed from the current values (rows below already updated in this sweep:
    values flow from where the minimum is reached up to earlier states), then written and its
    sparse table refreshed. Per cell, each horizon ``q`` gives a valid bound ``min(tube_q, min
    V over image_q)``; the cell takes the largest (any choice of step per cell keeps ``U <=
    TU`` sound). A sweep that changes nothing is the check ``V = TV``. Serial on purpose: on a
    loaded machine a parallel region per sweep waits for the slowest thread (measured 3-4x
    slower with 2 threads).
    """
    nd, ne, nq = tube.shape
    changed = 0
    for i in range(nd):
        n_row = 0
        for j in range(ne):
            best = 0.0
            for q in range(nq):
                val = tube[i, j, q]
                if val <= best:
                    continue
                if status[i, j, q] == 0:
                    c = (i * ne + j) * nq + q
                    for o in range(offsets[c], offsets[c + 1]):
                        n = counts[o]
                        if n == 0:
                            continue
                        lv = log2[n]
                        j0 = cols[o]
                        r = rows[o]
                        mv = min(tab[lv, r, j0], tab[lv, r, j0 + n - (1 << lv)])
                        if mv < val:
                            val = mv
                            if val <= best:
                                break
                if val > best:
                    best = val
            if best < V[i, j]:  # monotone: never above the previous iterate
                row[j] = best
                n_row += 1
            else:
                row[j] = V[i, j]
        if n_row > 0:
            for j in range(ne):
                V[i, j] = row[j]
            _sparse_row(V, tab, i)
            changed += n_row
    return changed


@numba.njit(cache=True)
def _entry_values(V, d_edges, eta_edges, hd, he, m, horizons, tab, log2):
    """Lower bounds (m) over the entry segments {R} x [eta_j, eta_{j+1}] from the fixpoint V.

    Each segment is enclosed like a cell (a degenerate box at d = R) and looked up in V; as in
    :func:`_sweep`, the best horizon counts. Sound for the same reason as the cell values.
    """
    nd, ne = V.shape
    nq = horizons.shape[0]
    R = d_edges[-1]
    out = np.empty(ne)
    normals = np.empty((N_SUPPORT, 2))
    tube = np.empty(nq)
    box = np.empty((nq, 4))
    hs = np.empty((nq, N_SUPPORT))
    status = np.empty(nq, np.int8)
    for j in range(ne):
        ec = 0.5 * (eta_edges[j] + eta_edges[j + 1])
        _support_normals(R, ec, normals)
        cell_enclosure(
            R, R, eta_edges[j], eta_edges[j + 1], m, horizons, normals, tube, box, hs, status
        )
        best = 0.0
        for q in range(nq):
            val = tube[q]
            if status[q] == 2 or (status[q] == 0 and box[q, 0] < d_edges[0]):
                val = 0.0
            elif status[q] == 0:
                i0 = max(locate_row(d_edges, hd, box[q, 0]), 0)
                i1 = min(locate_row(d_edges, hd, box[q, 1]), nd - 1)
                j_lo = locate_column(eta_edges, he, box[q, 2])
                j_hi = locate_column(eta_edges, he, box[q, 3])
                for r in range(i0, i1 + 1):
                    a0, a1 = row_columns(
                        d_edges[r], d_edges[r + 1], j_lo, j_hi, eta_edges, he, normals, hs[q]
                    )
                    if a1 < a0:
                        continue
                    n = min(a1 - a0 + 1, ne)
                    lv = log2[n]
                    c0 = a0 % ne
                    val = min(val, tab[lv, r, c0], tab[lv, r, c0 + n - (1 << lv)])
            best = max(best, val)
        out[j] = best
    return out


# ------------------------------------------------------------------ public API


@dataclass
class ReachResult:
    """Certified worst-case minimum separation on the (d, eta) grid.

    ``value[i, j]`` (m) is a lower bound of the worst-case minimum future separation over the
    whole cell ``[d_edges[i], d_edges[i+1]] x [eta_edges[j], eta_edges[j+1]]`` (0 means
    "may reach below d_min"). ``entry_value[j]``: the guarantee for an obstacle detected at
    ``d = R`` with entry angle in cell j (``entry``, the segment bound, where computed).
    """

    d_edges: np.ndarray
    eta_edges: np.ndarray
    value: np.ndarray
    safety_distance: float
    obstacle_speed: float
    gain: float
    step: float
    iterations: int
    seconds: float
    params: dict = field(default_factory=dict)
    entry: np.ndarray | None = None

    @property
    def entry_value(self) -> np.ndarray:
        """Guaranteed minimum separation (m) per entry-angle cell at d = R (the top row's value
        where no separate entry bound was computed)."""
        return self.value[-1] if self.entry is None else self.entry

    @property
    def eta_centers(self) -> np.ndarray:
        return 0.5 * (self.eta_edges[1:] + self.eta_edges[:-1])

    @property
    def d_centers(self) -> np.ndarray:
        return 0.5 * (self.d_edges[1:] + self.d_edges[:-1])

    @property
    def safe(self) -> np.ndarray:
        """Boolean (n_d, n_eta): cells certified safe (value >= dsf)."""
        return self.value >= self.safety_distance

    @property
    def all_entries_safe(self) -> bool:
        return bool(np.all(self.entry_value >= self.safety_distance))

    def value_at(self, d, eta) -> np.ndarray:
        """Certified value (m) of the cell containing each (d m, eta rad); nan outside."""
        d = np.asarray(d, float)
        eta = np.asarray(eta, float)
        i = np.searchsorted(self.d_edges, d, side="right") - 1
        i = np.where(np.isclose(d, self.d_edges[-1]), len(self.d_edges) - 2, i)
        e = (eta + math.pi) % TWO_PI - math.pi
        j = np.searchsorted(self.eta_edges, e, side="right") - 1
        j = np.clip(j, 0, len(self.eta_edges) - 2)
        ok = (i >= 0) & (i < len(self.d_edges) - 1)
        return np.where(ok, self.value[np.clip(i, 0, len(self.d_edges) - 2), j], np.nan)

    def safe_entry_intervals(self) -> list[tuple[float, float]]:
        """Maximal entry-angle intervals (rad, cell edges) whose guarantee is >= dsf."""
        ok = self.entry_value >= self.safety_distance
        if ok.all():
            return [(float(self.eta_edges[0]), float(self.eta_edges[-1]))]
        out = []
        n = len(ok)
        start = None
        for j in range(n):
            if ok[j] and start is None:
                start = j
            if not ok[j] and start is not None:
                out.append((float(self.eta_edges[start]), float(self.eta_edges[j])))
                start = None
        if start is not None:
            out.append((float(self.eta_edges[start]), float(self.eta_edges[n])))
        return out

    def headline(self) -> str:
        """One sentence: what the certificate guarantees."""
        vo = self.obstacle_speed
        if self.all_entries_safe:
            return f"every entry angle is safe for Vo_max = {vo:.4g} m/s"
        iv = self.safe_entry_intervals()
        head_on = self.value_at(self.d_edges[-1], 0.5 * math.pi) >= self.safety_distance
        if not iv:
            return f"no entry angle is certified safe for Vo_max = {vo:.4g} m/s"
        parts = ", ".join(f"[{a:.3f}, {b:.3f}]" for a, b in iv)
        tail = "head-on is safe" if head_on else "head-on is not"
        return f"entry angles in {parts} rad are safe for Vo_max = {vo:.4g} m/s; {tail}"

    def summary(self) -> dict:
        """JSON-ready summary."""
        ev = self.entry_value
        return {
            "headline": self.headline(),
            "obstacle_speed": self.obstacle_speed,
            "gain": self.gain,
            "all_entries_safe": self.all_entries_safe,
            "min_entry_value": float(ev.min()),
            "worst_entry_angle": float(self.eta_centers[int(np.argmin(ev))]),
            "safe_entry_intervals": self.safe_entry_intervals(),
            "safe_fraction_of_cells": float(self.safe.mean()),
            "grid": [len(self.d_edges) - 1, len(self.eta_edges) - 1],
            "step": self.step,
            "iterations": self.iterations,
            "seconds": self.seconds,
            **({"refine": self.params["refine"]} if "refine" in self.params else {}),
        }


def solve(
    spec: CertifySpec,
    gain: float | None = None,
    obstacle_speed: float | None = None,
    n_d: int | None = None,
    n_eta: int | None = None,
    step: float | None = None,
    substep: float | None = None,
    max_iterations: int = 100_000,
    wrap_guard: bool = True,
    steps=None,
    start: np.ndarray | None = None,
    edges: tuple[np.ndarray, np.ndarray] | None = None,
    refine: int | None = None,
    refine_threshold: float | None = None,
) -> ReachResult:
    """Solve the certified value function for one gain k (1/s) and obstacle speed (m/s).

    ``step``/``substep`` (s): abstraction step and face-lifting sub-step (default: the spec's
    ``reach.step``, else :func:`default_step` of the grid). ``steps`` (s): several abstraction
    steps, each cell takes the best (default: ``step`` alone).
    ``start``: values to iterate down from instead of ``d_i``; any start gives a sound
    result (the fixpoint check ``V = TV`` is what certifies), and a start above this speed's
    greatest fixpoint, such as the fixpoint of a slower obstacle on the same grid (values are
    monotone in Vo_max), gives the same values in fewer sweeps.
    ``edges``: (d_edges m, eta_edges rad), any increasing edges from ``d_min`` to ``R`` and
    from ``-pi`` to ``pi`` (default: ``n_d`` x ``n_eta`` uniform cells); the step defaults
    follow the number of eta cells. Non-uniform edges come from :func:`refine_edges`.
    ``refine`` (default: the spec's ``reach.refine``): levels of refinement where the value
    jumps (:func:`refined_solve`); ``params["refine"]`` then says what was split.
    """
    levels = spec.reach.refine if refine is None else refine
    problem = ReachProblem.resolve(
        spec, gain, obstacle_speed, n_d, n_eta, step, substep, steps, edges, wrap_guard
    )
    if levels > 0:
        thr = spec.reach.refine_threshold if refine_threshold is None else refine_threshold
        return refine_problem(problem, levels, thr)  # a start is for one grid: not passed on
    return solve_problem(problem, start, max_iterations)


def solve_problem(
    problem: ReachProblem, start: np.ndarray | None = None, max_iterations: int = 100_000
) -> ReachResult:
    """The certified value function of one :class:`ReachProblem` on its cells (no refinement).

    ``start``: values to iterate down from instead of ``d_i`` (see :func:`solve`).
    """
    t_start = time.perf_counter()
    p = problem
    d_edges, eta_edges = p.d_edges, p.eta_edges
    n_d, n_eta = p.shape
    m = p.model()
    horizons = np.asarray(sorted(set(p.steps)), float)
    tube, status, box, hs = _enclosures(d_edges, eta_edges, m, horizons)
    hd, he = _spacing(d_edges), _spacing(eta_edges)
    first, count = _row_ranges(d_edges, hd, box, status)
    offsets = np.zeros(count.size + 1, np.int64)
    np.cumsum(count.ravel(), out=offsets[1:])
    rows, cols, counts = _lookups(d_edges, eta_edges, he, box, hs, first, offsets)
    del box, hs
    n_max = int(counts.max()) if counts.size else 1
    log2 = np.zeros(max(n_max, n_eta) + 1, np.int64)
    for n in range(2, len(log2)):
        log2[n] = log2[n // 2] + 1
    tab = np.empty((int(log2[max(n_max, 1)]) + 1, n_d, 2 * n_eta))
    V = np.minimum(np.repeat(d_edges[:-1, None], n_eta, axis=1), tube.max(axis=2))
    if start is not None:  # a warm start from above (e.g. a slower obstacle's fixpoint)
        V = np.minimum(V, start)
    row = np.empty(n_eta)
    _sparse_rows(V, tab)
    it = 0
    while it < max_iterations:
        changed = _sweep(V, tube, status, offsets, rows, cols, counts, tab, log2, row)
        it += 1
        if changed == 0:
            break
    else:  # pragma: no cover - the lattice is finite; this only guards pathological inputs
        raise RuntimeError(f"reachability did not reach its fixpoint in {max_iterations} sweeps")
    entry = _entry_values(V, d_edges, eta_edges, hd, he, m, horizons, tab, log2)
    return ReachResult(
        d_edges=d_edges,
        eta_edges=eta_edges,
        value=V,
        entry=entry,
        safety_distance=p.spec.safety_distance,
        obstacle_speed=p.obstacle_speed,
        gain=p.gain,
        step=p.step,
        iterations=it,
        seconds=time.perf_counter() - t_start,
        params={
            "d_min": p.d_min,
            "substep": p.substep,
            "R": p.spec.detection_radius,
            "wrap_guard": p.wrap_guard,
            "crossing_radius": crossing_radius(m),
            "lookups": int(offsets[-1]),
        },
    )


# ------------------------------------------------------------------ refinement where V jumps


def default_refine_threshold(d_edges: np.ndarray) -> float:
    """Jump (m) between neighbouring cells above which both are split: half the smallest row
    height, so that every place where the value follows ``d`` row by row (the slow spiral near
    ``dsf``, where the look-up loss is paid) is split, and flat regions are not."""
    return 0.5 * float(np.min(np.diff(d_edges)))


def jump_flags(
    value: np.ndarray, threshold: float, rows_in: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Rows and columns (boolean masks) of ``value`` with a neighbour more than ``threshold``
    (m) away: both cells of every such pair, along ``d`` and along ``eta`` (wrapped). Only
    pairs within the rows ``rows_in`` (a boolean mask, default all) count."""
    keep = np.ones(value.shape[0], bool) if rows_in is None else np.asarray(rows_in, bool)
    rows = np.zeros(value.shape[0], bool)
    jump_d = (np.abs(np.diff(value, axis=0)) > threshold).any(axis=1) & keep[:-1] & keep[1:]
    rows[:-1] |= jump_d
    rows[1:] |= jump_d
    jump_e = ((np.abs(np.roll(value, -1, axis=1) - value) > threshold) & keep[:, None]).any(axis=0)
    cols = jump_e | np.roll(jump_e, 1)
    return rows, cols


def split_cells(edges: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """``edges`` with every cell where ``mask`` is True halved."""
    mid = 0.5 * (edges[:-1] + edges[1:])
    return np.sort(np.concatenate([edges, mid[mask]]))


REFINE_BELOW = 1.5  # refine rows below this multiple of dsf (the slow spiral lives there)


def refine_edges(
    res: ReachResult, threshold: float | None = None, below: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """New (d_edges, eta_edges): the rows and columns of ``res`` where its value jumps by more
    than ``threshold`` (m, default :func:`default_refine_threshold`) between cells below
    ``below`` (m, default ``REFINE_BELOW * dsf``) split in halves.

    Any edges give a sound solve (every cell value is a lower bound over its cell whatever its
    size), so the choice only moves where the resolution is spent: near ``dsf``, where the
    worst trajectories spiral slowly and pay the look-up loss at every step (higher up they
    cross a cell in a few steps; splitting every jump costs twice the cells for the same
    entry minimum, docs/certify.md)."""
    thr = default_refine_threshold(res.d_edges) if threshold is None else threshold
    top = REFINE_BELOW * res.safety_distance if below is None else below
    rows, cols = jump_flags(res.value, thr, res.d_edges[:-1] < top)
    return split_cells(res.d_edges, rows), split_cells(res.eta_edges, cols)


def refined_solve(
    spec: CertifySpec,
    gain: float | None = None,
    obstacle_speed: float | None = None,
    n_d: int | None = None,
    n_eta: int | None = None,
    step: float | None = None,
    substep: float | None = None,
    levels: int = 1,
    threshold: float | None = None,
    edges: tuple[np.ndarray, np.ndarray] | None = None,
    start: np.ndarray | None = None,
    wrap_guard: bool = True,
    steps=None,
) -> ReachResult:
    """:func:`refine_problem` of the spec's problem with these overrides (see :func:`solve`)."""
    problem = ReachProblem.resolve(
        spec, gain, obstacle_speed, n_d, n_eta, step, substep, steps, edges, wrap_guard
    )
    return refine_problem(problem, levels, threshold, start)


def refine_problem(
    problem: ReachProblem,
    levels: int = 1,
    threshold: float | None = None,
    start: np.ndarray | None = None,
) -> ReachResult:
    """Solve, split the rows and columns where the value jumps (:func:`refine_edges`) and solve
    again from scratch on the new edges, ``levels`` times; the step stays the first grid's.
    ``start`` warm-starts the first solve only (see :func:`solve`).

    Each solve is an ordinary sound solve (its own fixpoint check ``V = T V``); the last one is
    returned, with ``params["refine"]`` = levels, threshold, the grid after each level and the
    wall time of each solve. The edges depend on the speed solved for, so bisect on fixed edges
    (:func:`max_safe_obstacle_speed` does)."""
    t0 = time.perf_counter()
    res = solve_problem(problem, start)
    thresholds = []
    grids = [list(res.value.shape)]
    seconds = [res.seconds]
    entry_min = [float(res.entry_value.min())]
    stopped = None
    for _ in range(levels):
        thr = default_refine_threshold(res.d_edges) if threshold is None else float(threshold)
        thresholds.append(thr)
        new = refine_edges(res, thr)
        stopped = reach_grid_problem(len(new[0]) - 1, len(new[1]) - 1)
        if stopped:
            break
        res = solve_problem(problem.with_edges(*new))
        grids.append(list(res.value.shape))
        seconds.append(res.seconds)
        entry_min.append(float(res.entry_value.min()))
    res.params["refine"] = {
        "levels": levels,
        "thresholds": thresholds,
        "grids": grids,
        "cells_before": grids[0][0] * grids[0][1],
        "cells_after": grids[-1][0] * grids[-1][1],
        "min_entry_value_per_level": entry_min,
        "solve_seconds": seconds,
        "stopped": stopped,
    }
    res.seconds = time.perf_counter() - t0
    return res


def max_safe_obstacle_speed(
    spec: CertifySpec,
    gain: float | None = None,
    n_d: int = 100,
    n_eta: int = 180,
    hi: float | None = None,
    tol: float = 1e-3,
    step: float | None = None,
    progress=None,
    edges: tuple[np.ndarray, np.ndarray] | None = None,
    lo: float = 0.0,
    substep: float | None = None,
) -> tuple[float, ReachResult | None]:
    """Largest Vo_max (m/s, within ``tol``) for which every entry angle is certified safe.

    Bisection is valid because enlarging Vo_max enlarges every enclosure, so the certified
    value cannot increase: on fixed cells (``n_d`` x ``n_eta`` uniform, or ``edges``). Every
    solve here is unrefined on those cells (:func:`max_safe_speed_refined` refines). ``lo``:
    a speed to try first instead of 0 (when it is not certified, the search starts at 0).
    Returns the speed and its (safe) solve, or (0, None) if even a static obstacle is not
    certified. ``progress(description, done, total)`` after each solve.
    """
    hi = hi if hi is not None else spec.robot.speed_max
    total = 2 + max(0, math.ceil(math.log2(max(hi - lo, tol) / tol)))
    done = [0]
    problem = ReachProblem.resolve(spec, gain, lo, n_d, n_eta, step, substep, edges=edges)

    warm: list[np.ndarray | None] = [None]

    def run(vo: float) -> ReachResult:
        res = solve_problem(problem.with_speed(vo), start=warm[0])
        done[0] += 1
        if progress is not None:
            verdict = "safe" if res.all_entries_safe else "not safe"
            progress(f"Vo = {vo:.4f} m/s {verdict}", done[0], total)
        return res

    lo_res = run(lo)
    if not lo_res.all_entries_safe and lo > 0.0:
        lo, lo_res = 0.0, run(0.0)
    if not lo_res.all_entries_safe:
        if progress is not None:
            progress("not even a static obstacle is certified", total, total)
        return 0.0, None
    best, best_res = lo, lo_res
    warm[0] = lo_res.value
    hi_res = run(hi)
    if hi_res.all_entries_safe:
        if progress is not None:
            progress(f"Vo_max >= {hi:.4f} m/s", total, total)
        return hi, hi_res
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        res = run(mid)
        if res.all_entries_safe:
            lo, best, best_res = mid, mid, res
            warm[0] = res.value  # above every faster obstacle's fixpoint
        else:
            hi = mid
    if progress is not None:
        progress(f"Vo_max = {best:.4f} m/s", total, total)
    return best, best_res


def max_safe_speed_refined(
    spec: CertifySpec,
    gain: float | None = None,
    n_d: int = 100,
    n_eta: int = 180,
    levels: int = 1,
    hi: float | None = None,
    tol: float = 1e-3,
    threshold: float | None = None,
    progress=None,
) -> tuple[float, ReachResult | None, dict]:
    """:func:`max_safe_obstacle_speed` on uniform cells, then a search up from that speed in
    which every speed is judged by :func:`refined_solve` (cells refined where that speed's
    own value jumps).

    Sound: each speed reported is certified by its own solve (fixpoint check included), and a
    guarantee at ``Vo`` holds for every slower obstacle (the true value cannot increase with
    ``Vo``: a slower obstacle's moves are among a faster one's). The refined cells differ per
    speed, so the search assumes monotonicity only to be efficient: it may miss a higher
    certifiable speed, never report an uncertified one. The search brackets ``[v_uniform, 2
    v_uniform]`` first. Returns the larger speed, its solve and a summary: both speeds, the
    grids and entry minima of the reported solve, the number of solves, wall times (s).
    """
    t0 = time.perf_counter()
    v_uni, res_uni = max_safe_obstacle_speed(spec, gain, n_d, n_eta, hi, tol, progress=progress)
    t1 = time.perf_counter()
    info: dict = {"levels": levels, "max_speed_uniform": v_uni, "seconds_uniform": t1 - t0}
    if res_uni is None or levels <= 0:
        return v_uni, res_uni, info
    hi = hi if hi is not None else spec.robot.speed_max
    done = [0]
    total = 2 + max(0, math.ceil(math.log2(max(v_uni, tol) / tol)))
    problem = ReachProblem.resolve(
        spec, res_uni.gain, v_uni, n_d, n_eta, res_uni.step, res_uni.params["substep"]
    )

    def run(vo: float) -> ReachResult:
        res = refine_problem(problem.with_speed(vo), levels, threshold, start=res_uni.value)
        done[0] += 1
        if progress is not None:
            verdict = "safe" if res.all_entries_safe else "not safe"
            progress(f"refined: Vo = {vo:.4f} m/s {verdict}", done[0], total)
        return res

    lo, best_res = v_uni, None
    upper = min(hi, 2.0 * v_uni)
    res = run(upper)
    if res.all_entries_safe:
        lo, best_res = upper, res
        if hi > upper:
            res = run(hi)
            if res.all_entries_safe:
                lo, best_res, upper = hi, res, hi
            else:
                upper = hi
    while upper - lo > tol:
        mid = 0.5 * (lo + upper)
        res = run(mid)
        if res.all_entries_safe:
            lo, best_res = mid, res
        else:
            upper = mid
    info["max_speed_refined"] = lo if best_res is not None else None
    info["solves_refined"] = done[0]
    info["seconds_refined"] = time.perf_counter() - t1
    if progress is not None:
        progress(f"refined: Vo_max = {lo:.4f} m/s", total, total)
    if best_res is None:
        return v_uni, res_uni, info
    info.update(best_res.params["refine"])
    return lo, best_res, info


def convergence_study(
    spec: CertifySpec,
    gain: float | None = None,
    obstacle_speed: float | None = None,
    fine: tuple[int, int] = (400, 720),
    step: float | None = None,
) -> dict:
    """Solve at ``fine`` and half of it; report entry-value differences (m) and timings."""
    f = solve(spec, gain, obstacle_speed, fine[0], fine[1], step, refine=0)
    c = solve(spec, gain, obstacle_speed, fine[0] // 2, fine[1] // 2, step, refine=0)
    # compare on the coarse entry cells: each coarse cell covers two fine ones
    fe = f.entry_value.reshape(-1, 2).min(axis=1)
    diff = fe - c.entry_value
    return {
        "fine": list(fine),
        "coarse": [fine[0] // 2, fine[1] // 2],
        "max_abs_entry_difference": float(np.max(np.abs(diff))),
        "mean_entry_difference": float(np.mean(diff)),
        "min_entry_value_fine": float(f.entry_value.min()),
        "min_entry_value_coarse": float(c.entry_value.min()),
        "safe_fraction_fine": float(f.safe.mean()),
        "safe_fraction_coarse": float(c.safe.mean()),
        "seconds_fine": f.seconds,
        "seconds_coarse": c.seconds,
        "fine_result": f,
        "coarse_result": c,
    }


# ------------------------------------------------------------------ non-sound estimate


@numba.njit(cache=True)
def _interp(V, d0, hd, he, d, e):
    """Bilinear interpolation of node values V[i, j] at d0 + i hd, -pi + (j + 1/2) he."""
    nd, ne = V.shape
    x = (d - d0) / hd
    if x < 0.0:
        return 0.0
    if x >= nd - 1:
        x = nd - 1 - 1e-9
    i = int(x)
    fx = x - i
    y = (e + math.pi) / he - 0.5
    y = y - ne * math.floor(y / ne)
    j = int(y)
    fy = y - j
    j1 = (j + 1) % ne
    j = j % ne
    return (1 - fx) * ((1 - fy) * V[i, j] + fy * V[i, j1]) + fx * (
        (1 - fy) * V[i + 1, j] + fy * V[i + 1, j1]
    )


@numba.njit(cache=True)
def _sl_sweep(V, d_nodes, e_nodes, m, dt):
    k, b, dpsi, wmax = m.gain, m.tracking, m.turn_error, m.turn_limit
    vmin, vmax, vo, R = m.speed_min, m.speed_max, m.obstacle_speed, m.radius
    nd, ne = V.shape
    hd = d_nodes[1] - d_nodes[0]
    he = e_nodes[1] - e_nodes[0]
    out = np.empty_like(V)
    for i in range(nd):
        d = d_nodes[i]
        for j in range(ne):
            e = e_nodes[j]
            # closed-form worst obstacle heading from the local gradient of V
            ip, im = min(i + 1, nd - 1), max(i - 1, 0)
            gd = (V[ip, j] - V[im, j]) / ((ip - im) * hd) if ip > im else 0.0
            ge = (V[i, (j + 1) % ne] - V[i, (j - 1) % ne]) / (2.0 * he)
            n = math.hypot(gd, ge / d)
            w1, w2 = (-vo * gd / n, -vo * ge / (d * n)) if n > 0.0 else (-vo, 0.0)
            best = d
            for vr in (vmin, vmax):
                for beta in (-b - dpsi, b + dpsi):
                    om = _sat(-k * e + math.copysign(b, beta), wmax) + math.copysign(dpsi, beta)
                    dn = d + dt * (-vr * math.sin(e) + w1)
                    en = e + dt * (om + (-vr * math.cos(e) + w2) / d)
                    val = min(d, dn) if dn > R else _interp(V, d_nodes[0], hd, he, dn, en)
                    best = min(best, val)
            out[i, j] = min(best, V[i, j])  # iterate downwards from V_0 = d
    return out


def estimate(
    spec: CertifySpec,
    gain: float | None = None,
    obstacle_speed: float | None = None,
    n_d: int = 200,
    n_eta: int = 360,
    dt: float = 0.05,
    tol: float = 1e-5,
    max_iterations: int = 5_000,
) -> ReachResult:
    """A NON-SOUND estimate of the same value function, to measure the certificate's slack.

    Semi-Lagrangian minimax DP on nodes with bilinear interpolation, the adversary's robot
    inputs at their extremes and the obstacle's heading from the closed-form minimiser of the
    Hamiltonian, ``w = -Vo (V_d, V_eta/d) / |(V_d, V_eta/d)|`` (central differences). Consistent
    and usually close to the true value, but interpolation can over-estimate: never use it as
    a certificate. ``value`` holds node values (nodes at the cell centres of the same grid).
    """
    t_start = time.perf_counter()
    gain, vo = spec.gain_or(gain), spec.obstacle_speed_or(obstacle_speed)
    d_min = default_d_min(spec)
    d_edges = np.linspace(d_min, spec.detection_radius, n_d + 1)
    eta_edges = np.linspace(-math.pi, math.pi, n_eta + 1)
    d_nodes = np.linspace(d_min, spec.detection_radius, n_d)
    e_nodes = 0.5 * (eta_edges[1:] + eta_edges[:-1])
    m = model_record(spec, gain, vo, d_min)
    V = np.repeat(d_nodes[:, None], n_eta, axis=1)
    it = 0
    for it in range(1, max_iterations + 1):  # noqa: B007
        V_new = _sl_sweep(V, d_nodes, e_nodes, m, dt)
        change = float(np.max(np.abs(V_new - V)))
        V = V_new
        if change < tol:
            break
    return ReachResult(
        d_edges=d_edges,
        eta_edges=eta_edges,
        value=V,
        safety_distance=spec.safety_distance,
        obstacle_speed=vo,
        gain=gain,
        step=dt,
        iterations=it,
        seconds=time.perf_counter() - t_start,
        params={"kind": "estimate (not sound)", "d_min": d_min},
    )
