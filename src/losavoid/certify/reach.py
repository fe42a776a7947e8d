"""Worst-case reachability of the closed loop in the (d, eta) plane: a sound certificate.

Model (docs/theory.md, SI units, radians, CCW positive), avoidance active while ``d <= R``::

    d'   = -Vr sin(eta) + w1
    eta' = omega + (-Vr cos(eta) + w2) / d
    omega in [sat(-k eta - b) - dpsi, sat(-k eta + b) + dpsi],  sat = clip to +-turn_rate_limit

with ``(w1, w2) = Vo (sin phi, cos phi)``, ``|w| <= Vo_max`` (any obstacle heading ``phi``
relative to the robot), ``Vr in [Vr_min, Vr_max]`` and the tracking term ``|psi_tr'| <= b``
inside the saturation and the actuator error ``|dpsi|`` outside it, all chosen by an adversary
as arbitrary measurable functions of time. The encounter ends when ``d > R``.

Value function: ``V(s) = inf_adversary min_{0 <= t <= t_exit} d(t)``, the worst-case minimum
future separation (m). A state is *certified safe* when ``V >= dsf``.

Scheme: a cell abstraction solved by minimax dynamic programming (monotone, sound).

* Cells ``C = [d_i, d_{i+1}] x [eta_j, eta_{j+1}]`` on ``[d_min, R] x [-pi, pi)``.
* For every cell, an enclosure of all trajectories over one abstraction step ``T`` is
  computed once by *face lifting* with sub-steps ``dt`` (25 ms): each face of the box moves
  with a worst-case bound (min or max over all controls) of its coordinate's derivative over an
  a-priori enclosure built from explicit speed bounds (``|d'| <= Vr_max + Vo_max``,
  ``|eta'| <= turn_rate_limit + dpsi + (Vr_max + Vo_max)/d``). The ``eta`` faces keep the law's
  contraction: while ``-k eta - b <= turn_rate_limit`` on the enclosure, ``sat(x) >= x`` gives
  ``eta' >= -k eta + g_lo`` (``g_lo`` the min of the remaining terms), whose comparison system
  is solved exactly, ``eta(t+dt) >= e^{-k dt} el + (1 - e^{-k dt}) g_lo / k``; otherwise, or if
  tighter, the saturated bound ``el + dt (sat(-k e_hi - b) - dpsi + g_lo)`` (the upper face
  mirrors this). Each face bound is monotone in time, so the ``eta`` range swept during the
  sub-step is ``[min(el, el'), max(eh, eh')]``; the ``d`` faces use it (``d'`` does not depend
  on ``d``), and a second pass recomputes the faces with the tighter swept ranges. Interval
  bounds of ``sin``/``cos``, of the monotone saturation and of ``Vr s`` are exact; the bound of
  ``q / d`` uses the sign of ``q``.
* ``tube_min(C)`` is the lowest lower ``d`` face over the sub-steps (``d`` moves at least
  linearly between sub-steps, so it bounds ``d(t)`` on the whole step), and the final box
  ``B(C)`` contains ``x(T)``. Sub-stepping stops early when the whole box is beyond ``R``
  (every trajectory has ended) or dips below ``d_min`` (the cell gets value 0).
* Bellman operator: ``(TV)(C) = min(tube_min(C), min{V(C') : C' meets B(C)})``, with cells
  beyond ``R`` worth ``+inf`` (those trajectories ended, with a cost already ``>= tube_min``)
  and cells below ``d_min`` worth 0.

Soundness. If ``U <= T U`` then ``U(C) <= inf_{s in C} V(s)``: following any trajectory from
``s`` step by step, ``U(C) <= min(tube mins so far, U(C_n))`` for every ``n``, hence ``U(C)``
is below ``d(t)`` at every ``t`` before the exit. The solver iterates ``V <- T V`` from
``V_0(C) = d_i`` (an over-estimate) down to the fixpoint, reached exactly in finitely many
sweeps because every value is one of finitely many numbers; the last sweep changing nothing
*is* the check ``V = T V``. Values are lower bounds over whole cells, so no interpolation can
over-estimate. The price is conservatism: each abstraction step may look up one cell further
than the true image (an extra adversarial speed of about ``h / T``), which refinement shrinks
(:func:`convergence_study` reports it), and boxes decouple the obstacle's two velocity
components (its disk becomes a square) and the robot speed's two effects, which refinement
does not remove. :func:`estimate` (a non-sound semi-Lagrangian value) measures that slack.

Analysis returns data (:class:`ReachResult`); plots are in ``losavoid.viz.certify_plots``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numba
import numpy as np

import losavoid.jitcache  # noqa: F401  (numba cache stamped with all of losavoid's sources)
from losavoid.certify.spec import CertifySpec

TWO_PI = 2.0 * math.pi
DEFAULT_STEP = 0.2  # s, abstraction step (bench: 0.1-0.35 s give similar certificates)


# ------------------------------------------------------------------ interval helpers


@numba.njit(cache=True, inline="always")
def _sin_range(a, b):
    """Exact (min, max) of sin over [a, b] (rad)."""
    if b - a >= TWO_PI:
        return -1.0, 1.0
    sa, sb = math.sin(a), math.sin(b)
    lo, hi = min(sa, sb), max(sa, sb)
    # maxima at pi/2 + 2 pi n, minima at -pi/2 + 2 pi n
    n = math.ceil((a - 0.5 * math.pi) / TWO_PI)
    if 0.5 * math.pi + TWO_PI * n <= b:
        hi = 1.0
    n = math.ceil((a + 0.5 * math.pi) / TWO_PI)
    if -0.5 * math.pi + TWO_PI * n <= b:
        lo = -1.0
    return lo, hi


@numba.njit(cache=True, inline="always")
def _cos_range(a, b):
    """Exact (min, max) of cos over [a, b] (rad)."""
    return _sin_range(a + 0.5 * math.pi, b + 0.5 * math.pi)


@numba.njit(cache=True, inline="always")
def _sat(x, lim):
    return min(max(x, -lim), lim)


@numba.njit(cache=True, inline="always")
def _max_prod(v_min, v_max, s_lo, s_hi):
    """max of v * s over v in [v_min, v_max] (v_min >= 0), s in [s_lo, s_hi]."""
    return v_max * s_hi if s_hi >= 0.0 else v_min * s_hi


@numba.njit(cache=True, inline="always")
def _min_prod(v_min, v_max, s_lo, s_hi):
    """min of v * s over v in [v_min, v_max] (v_min >= 0), s in [s_lo, s_hi]."""
    return v_min * s_lo if s_lo >= 0.0 else v_max * s_lo


# ------------------------------------------------------------------ one cell's enclosure


@numba.njit(cache=True, inline="always")
def _q_over_d(q, d_lo, d_hi, lower):
    """Bound of q / d over d in [d_lo, d_hi] (d > 0): min if ``lower`` else max."""
    if lower:
        return q / d_lo if q < 0.0 else q / d_hi
    return q / d_lo if q > 0.0 else q / d_hi


@numba.njit(cache=True)
def _eta_faces(el, eh, e_lo, e_hi, d_lo, d_hi, dt, k, b, dpsi, wmax, vmin, vmax, vo):
    """New (el, eh) after ``dt`` given enclosures [e_lo, e_hi] x [d_lo, d_hi] of the sub-step.

    Lower face: ``eta' >= omega_min(eta) + g_lo`` with ``g_lo = min (-Vr cos eta + w2)/d``.
    Two valid bounds, the larger kept: (i) if ``-k eta - b <= wmax`` on the enclosure then
    ``sat(-k eta - b) >= -k eta - b`` and the linear comparison system integrates exactly,
    ``eta(t+dt) >= e^{-k dt} el + (1 - e^{-k dt}) (g_lo - b - dpsi) / k``; (ii) always,
    ``eta(t+dt) >= el + dt (sat(-k e_hi - b) - dpsi + g_lo)`` (sat is decreasing in eta).
    The upper face mirrors it.
    """
    c_lo, c_hi = _cos_range(e_lo, e_hi)
    g_lo = _q_over_d(-_max_prod(vmin, vmax, c_lo, c_hi) - vo, d_lo, d_hi, True)
    g_hi = _q_over_d(-_min_prod(vmin, vmax, c_lo, c_hi) + vo, d_lo, d_hi, False)
    el_new = el + dt * (_sat(-k * e_hi - b, wmax) - dpsi + g_lo)
    eh_new = eh + dt * (_sat(-k * e_lo + b, wmax) + dpsi + g_hi)
    decay = math.exp(-k * dt)
    gain = (1.0 - decay) / k
    if -k * e_lo - b <= wmax:
        el_new = max(el_new, decay * el + gain * (g_lo - b - dpsi))
    if -k * e_hi + b >= -wmax:
        eh_new = min(eh_new, decay * eh + gain * (g_hi + b + dpsi))
    return el_new, eh_new


@numba.njit(cache=True)
def _cell_enclosure(dl, dh, el, eh, p, horizon):
    """Face-lift the box [dl, dh] x [el, eh] (m, rad) for ``horizon`` s.

    ``p`` = (k, b, dpsi, wmax, vmin, vmax, vo, R, d_floor, dt). Returns
    (tube_min, dl, dh, el, eh, status) with status 0: box at the end of the step,
    1: every trajectory left (d > R), 2: the box dipped below d_floor.

    Each sub-step: (1) an a-priori enclosure from explicit speed bounds, (2) new eta faces
    from it, (3) the eta range swept during the sub-step, ``[min(el, el'), max(eh, eh')]``
    (each face bound is monotone in time), (4) new d faces from that range, (5) the eta faces
    again with the tighter swept ranges, and the d faces again.
    """
    k, b, dpsi, wmax, vmin, vmax, vo, R, d_floor, dt0 = (
        p[0],
        p[1],
        p[2],
        p[3],
        p[4],
        p[5],
        p[6],
        p[7],
        p[8],
        p[9],
    )
    tube = dl
    t = 0.0
    md = vmax + vo
    while t < horizon - 1e-12:
        dt = min(dt0, horizon - t)
        dlo_h = dl - dt * md
        if dlo_h <= d_floor:
            return 0.0, dl, dh, el, eh, 2
        dhi_h = dh + dt * md
        me = wmax + dpsi + (vmax + vo) / dlo_h
        # pass 1 with the a-priori enclosure
        el1, eh1 = _eta_faces(
            el, eh, el - dt * me, eh + dt * me, dlo_h, dhi_h, dt, k, b, dpsi, wmax, vmin, vmax, vo
        )
        e_lo, e_hi = min(el, el1), max(eh, eh1)
        s_lo, s_hi = _sin_range(e_lo, e_hi)
        dl1 = dl + dt * (-_max_prod(vmin, vmax, s_lo, s_hi) - vo)
        dh1 = dh + dt * (-_min_prod(vmin, vmax, s_lo, s_hi) + vo)
        # pass 2 with the swept ranges of pass 1
        d_lo, d_hi = min(dl, dl1), max(dh, dh1)
        el2, eh2 = _eta_faces(el, eh, e_lo, e_hi, d_lo, d_hi, dt, k, b, dpsi, wmax, vmin, vmax, vo)
        el2, eh2 = max(el1, el2), min(eh1, eh2)
        s_lo, s_hi = _sin_range(min(el, el2), max(eh, eh2))
        dl = max(dl1, dl + dt * (-_max_prod(vmin, vmax, s_lo, s_hi) - vo))
        dh = min(dh1, dh + dt * (-_min_prod(vmin, vmax, s_lo, s_hi) + vo))
        el, eh = el2, eh2
        t += dt
        if dl < tube:
            tube = dl
        if dl <= d_floor:
            return 0.0, dl, dh, el, eh, 2
        if dl > R:
            return tube, dl, dh, el, eh, 1
    return tube, dl, dh, el, eh, 0


@numba.njit(cache=True, parallel=True)
def _transitions(d_edges, eta_edges, p, horizon):
    """Per cell: tube_min, target row range [i0, i1], column start j0 and count nj, status."""
    nd = d_edges.shape[0] - 1
    ne = eta_edges.shape[0] - 1
    hd = d_edges[1] - d_edges[0]
    he = eta_edges[1] - eta_edges[0]
    d0 = d_edges[0]
    e0 = eta_edges[0]
    tube = np.empty((nd, ne))
    rows = np.empty((nd, ne, 2), np.int32)
    cols = np.empty((nd, ne, 2), np.int32)
    status = np.empty((nd, ne), np.int8)
    for i in numba.prange(nd):
        for j in range(ne):
            tm, dl, dh, el, eh, st = _cell_enclosure(
                d_edges[i], d_edges[i + 1], eta_edges[j], eta_edges[j + 1], p, horizon
            )
            tube[i, j] = tm
            status[i, j] = st
            i0 = int(math.floor((dl - d0) / hd))
            i1 = int(math.floor((dh - d0) / hd))
            if st == 0 and i0 < 0:
                st = 2
                status[i, j] = 2
                tube[i, j] = 0.0
            rows[i, j, 0] = max(i0, 0)
            rows[i, j, 1] = min(i1, nd - 1)
            j0 = int(math.floor((el - e0) / he))
            j1 = int(math.floor((eh - e0) / he))
            n = j1 - j0 + 1
            cols[i, j, 0] = j0 % ne
            cols[i, j, 1] = min(n, ne)
    return tube, rows, cols, status


@numba.njit(cache=True)
def _sparse_rows(V, levels):
    """Per row, a sparse table of minima over the doubled (wrapped) row."""
    nd, ne = V.shape
    tab = np.empty((levels, nd, 2 * ne))
    for i in range(nd):
        for j in range(2 * ne):
            tab[0, i, j] = V[i, j % ne]
        for lv in range(1, levels):
            half = 1 << (lv - 1)
            for j in range(2 * ne - (1 << lv) + 1):
                tab[lv, i, j] = min(tab[lv - 1, i, j], tab[lv - 1, i, j + half])
    return tab


@numba.njit(cache=True)
def _sweep(V, tube, rows, cols, status, tab, log2):
    """One Jacobi sweep of the Bellman operator; returns the new values and #changed."""
    nd, ne = V.shape
    out = np.empty_like(V)
    changed = np.zeros(nd, np.int64)
    for i in range(nd):
        for j in range(ne):
            best = tube[i, j]
            if status[i, j] == 0:
                j0 = cols[i, j, 0]
                n = cols[i, j, 1]
                lv = log2[n]
                j1 = j0 + n - (1 << lv)
                for r in range(rows[i, j, 0], rows[i, j, 1] + 1):
                    m = min(tab[lv, r, j0], tab[lv, r, j1])
                    if m < best:
                        best = m
            if best > V[i, j]:  # monotone: never above the previous iterate
                best = V[i, j]
            out[i, j] = best
            if best < V[i, j]:
                changed[i] += 1
    return out, changed.sum()


# ------------------------------------------------------------------ public API


@dataclass
class ReachResult:
    """Certified worst-case minimum separation on the (d, eta) grid.

    ``value[i, j]`` (m) is a lower bound of the worst-case minimum future separation over the
    whole cell ``[d_edges[i], d_edges[i+1]] x [eta_edges[j], eta_edges[j+1]]`` (0 means
    "may reach below d_min"). ``entry_value[j]`` = ``value[-1, j]``: the guarantee for an
    obstacle detected at ``d = R`` with entry angle in cell j.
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

    @property
    def entry_value(self) -> np.ndarray:
        """Guaranteed minimum separation (m) per entry-angle cell at d = R."""
        return self.value[-1]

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
        hd = self.d_edges[1] - self.d_edges[0]
        he = self.eta_edges[1] - self.eta_edges[0]
        i = np.floor((d - self.d_edges[0]) / hd).astype(int)
        i = np.where(np.isclose(d, self.d_edges[-1]), len(self.d_edges) - 2, i)
        e = (eta + math.pi) % TWO_PI - math.pi
        j = np.clip(np.floor((e - self.eta_edges[0]) / he).astype(int), 0, len(self.eta_edges) - 2)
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
        }


def default_d_min(spec: CertifySpec) -> float:
    """Lowest d of the grid (m): a quarter of dsf unless the spec says otherwise."""
    return spec.reach.d_min if spec.reach.d_min is not None else 0.25 * spec.safety_distance


def _model_parameters(spec: CertifySpec, gain: float, vo: float) -> list[float]:
    """The kernels' model vector: k, b, dpsi, w_max, Vr_min, Vr_max, Vo, R (SI units)."""
    r = spec.robot
    return [
        gain,
        r.tracking_turn_rate_bound,
        r.turn_rate_error,
        r.turn_rate_limit,
        r.speed_min,
        r.speed_max,
        vo,
        spec.detection_radius,
    ]


def solve(
    spec: CertifySpec,
    gain: float | None = None,
    obstacle_speed: float | None = None,
    n_d: int | None = None,
    n_eta: int | None = None,
    step: float | None = None,
    substep: float = 0.025,
    max_iterations: int = 100_000,
) -> ReachResult:
    """Solve the certified value function for one gain k (1/s) and obstacle speed (m/s)."""
    t_start = time.perf_counter()
    if gain is None:
        if spec.law is None:
            raise ValueError("no gain: give law.gain in the spec or pass gain=")
        gain = spec.law.gain
    vo = spec.obstacle.speed_max if obstacle_speed is None else obstacle_speed
    n_d = n_d or spec.reach.n_d
    n_eta = n_eta or spec.reach.n_eta
    R = spec.detection_radius
    d_min = default_d_min(spec)
    if step is None:
        step = spec.reach.step if spec.reach.step is not None else DEFAULT_STEP
    d_edges = np.linspace(d_min, R, n_d + 1)
    eta_edges = np.linspace(-math.pi, math.pi, n_eta + 1)
    p = np.array([*_model_parameters(spec, gain, vo), d_min, substep])
    tube, rows, cols, status = _transitions(d_edges, eta_edges, p, step)
    levels = int(math.floor(math.log2(n_eta))) + 1
    log2 = np.zeros(n_eta + 1, np.int64)
    for n in range(2, n_eta + 1):
        log2[n] = log2[n // 2] + 1
    V = np.repeat(d_edges[:-1, None], n_eta, axis=1).astype(float)
    V = np.minimum(V, tube)
    it = 0
    while it < max_iterations:
        tab = _sparse_rows(V, levels)
        V_new, changed = _sweep(V, tube, rows, cols, status, tab, log2)
        it += 1
        V = V_new
        if changed == 0:
            break
    else:  # pragma: no cover - the lattice is finite; this only guards pathological inputs
        raise RuntimeError(f"reachability did not reach its fixpoint in {max_iterations} sweeps")
    return ReachResult(
        d_edges=d_edges,
        eta_edges=eta_edges,
        value=V,
        safety_distance=spec.safety_distance,
        obstacle_speed=vo,
        gain=gain,
        step=step,
        iterations=it,
        seconds=time.perf_counter() - t_start,
        params={"d_min": d_min, "substep": substep, "R": R},
    )


def max_safe_obstacle_speed(
    spec: CertifySpec,
    gain: float | None = None,
    n_d: int = 100,
    n_eta: int = 180,
    hi: float | None = None,
    tol: float = 1e-3,
    step: float | None = None,
) -> tuple[float, ReachResult | None]:
    """Largest Vo_max (m/s, within ``tol``) for which every entry angle is certified safe.

    Bisection is valid because enlarging Vo_max enlarges every enclosure, so the certified
    value cannot increase. Returns the speed and its (safe) solve, or (0, None) if even a
    static obstacle is not certified.
    """
    lo_res = solve(spec, gain, 0.0, n_d, n_eta, step)
    if not lo_res.all_entries_safe:
        return 0.0, None
    hi = hi if hi is not None else spec.robot.speed_max
    best, best_res = 0.0, lo_res
    hi_res = solve(spec, gain, hi, n_d, n_eta, step)
    if hi_res.all_entries_safe:
        return hi, hi_res
    lo = 0.0
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        res = solve(spec, gain, mid, n_d, n_eta, step)
        if res.all_entries_safe:
            lo, best, best_res = mid, mid, res
        else:
            hi = mid
    return best, best_res


def convergence_study(
    spec: CertifySpec,
    gain: float | None = None,
    obstacle_speed: float | None = None,
    fine: tuple[int, int] = (400, 720),
    step: float | None = None,
) -> dict:
    """Solve at ``fine`` and half of it; report entry-value differences (m) and timings."""
    f = solve(spec, gain, obstacle_speed, fine[0], fine[1], step)
    c = solve(spec, gain, obstacle_speed, fine[0] // 2, fine[1] // 2, step)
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
def _sl_sweep(V, d_nodes, e_nodes, p, dt):
    k, b, dpsi, wmax, vmin, vmax, vo, R = p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7]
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
    gain = gain if gain is not None else spec.law.gain
    vo = spec.obstacle.speed_max if obstacle_speed is None else obstacle_speed
    d_min = default_d_min(spec)
    d_edges = np.linspace(d_min, spec.detection_radius, n_d + 1)
    eta_edges = np.linspace(-math.pi, math.pi, n_eta + 1)
    d_nodes = np.linspace(d_min, spec.detection_radius, n_d)
    e_nodes = 0.5 * (eta_edges[1:] + eta_edges[:-1])
    p = np.array(_model_parameters(spec, gain, vo))
    V = np.repeat(d_nodes[:, None], n_eta, axis=1)
    it = 0
    for it in range(1, max_iterations + 1):  # noqa: B007
        V_new = _sl_sweep(V, d_nodes, e_nodes, p, dt)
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
