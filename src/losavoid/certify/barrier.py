"""A barrier-curve certificate for every entry angle: an invariant set verified on its boundary.

Same model as :mod:`losavoid.certify.reach` (SI units, radians, CCW positive)::

    d'   = -Vr sin(eta) + w1,   eta' = omega + (-Vr cos(eta) + w2) / d,
    omega in [sat(-k eta - b) - dpsi, sat(-k eta + b) + dpsi],  |w| <= Vo,  Vr in [Vr_min, Vr_max].

The set ``S = {(d, eta): eta in [-pi, pi), g(eta) <= d}`` for a piecewise-linear curve ``g`` on
``n_eta`` segments is invariant until the encounter ends (``d > R``) when

1. on every segment (slope ``s``), over a box enclosing it (inflated by ``eps``) and every control,
   ``h' = d' - s eta' > 0``, bounded below by interval arithmetic: the robot-speed term is
   exact in ``Vr`` (linear), the obstacle's disc exactly (``-Vo sqrt(1 + s^2 / d^2)``), the
   turn rate at its extremes; a closed segment's bound holds at both of its vertices, so at a
   kink the trajectory is inside both half-planes and cannot leave (strict, on a neighbourhood);
2. ``eta`` never reaches the law's jump at ``+-pi`` while ``d >= g``: ``eta' < 0`` just below
   ``pi`` for every ``d >= g(pi)`` (``sat(-k pi + b) + dpsi + (Vr_max + Vo) / g(pi) < 0``) and
   ``eta' > 0`` just above ``-pi`` (``sat(k pi - b) - dpsi + (Vr_min - Vo) / R > 0``), so the
   state stays in the strip and the law is continuous there.

Then every trajectory that starts in ``S`` keeps ``d(t) >= g(eta(t)) >= min g`` until it leaves
``d <= R``. With ``max g <= R`` every entry ``(R, eta0)`` is in ``S``, so ``min g >= dsf``
certifies every entry angle. No cell look-ups are chained, so nothing accumulates in the slow
spiral where the cell abstraction loses most. Every bound grows with ``Vo``: a curve verified
at one obstacle speed is verified at every slower one (the certificate is monotone in Vo_max).

Finding the curve is a heuristic (its result is checked): a search over columns of a
``(d, eta)`` lattice, from ``eta = -pi`` to ``pi``, where a step is allowed when its slope lies
in the point's feasible slope interval with a margin. ``h'`` is the minimum of four lines in
``s`` minus ``Vo sqrt(1 + s^2 / d^2)``, so that set is an interval, computed in closed form
(:func:`slope_intervals`), and only on rows a step away from a reached row.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numba
import numpy as np

import losavoid.sim.jitcache  # noqa: F401  (numba cache stamped with all of losavoid's sources)
from losavoid.certify.enclosure import ReachModel

S_BOUND = 4.0  # largest slope |s| searched (m/rad): steps stay within a few lattice rows


def _sat(x, lim):
    return np.clip(x, -lim, lim)


def rate_min(m: ReachModel, d, e, s):
    """Pointwise min over the controls of ``d' - s eta'`` at (d m, eta rad), slope s (m/rad)."""
    g = np.sin(e) - s * np.cos(e) / d
    r_v = -np.where(g >= 0.0, m.speed_max * g, m.speed_min * g)
    om_lo = _sat(-m.gain * e - m.tracking, m.turn_limit) - m.turn_error
    om_hi = _sat(-m.gain * e + m.tracking, m.turn_limit) + m.turn_error
    r_om = np.where(s > 0.0, -s * om_hi, -s * om_lo)
    return r_v + r_om - m.obstacle_speed * np.sqrt(1.0 + s * s / (d * d))


@numba.njit(cache=True, error_model="numpy")
def _piece(c: float, b: float, v: float, q: float) -> tuple[float, float]:
    """The open interval of slopes s with ``c + b s > v sqrt(1 + q^2 s^2)`` (v >= 0, q > 0).

    Returns (lo, hi), possibly infinite; ``lo >= hi`` when empty. The left side is a line, the
    right the upper branch of a hyperbola (asymptotic slopes ``+-v q``), so the set is an
    interval bounded by roots of ``(b^2 - v^2 q^2) s^2 + 2 b c s + c^2 - v^2 = 0`` (taken in
    the cancellation-free form).
    """
    inf = math.inf
    if v == 0.0:
        if b > 0.0:
            return -c / b, inf
        if b < 0.0:
            return -inf, -c / b
        return (-inf, inf) if c > 0.0 else (0.0, 0.0)
    vq = v * q
    a2 = b * b - vq * vq
    if a2 == 0.0:  # the line is parallel to an asymptote: one crossing, when c > 0
        if c <= 0.0:
            return 0.0, 0.0
        r = (v * v - c * c) / (2.0 * c * b)
        return (r, inf) if b > 0.0 else (-inf, r)
    disc = a2 + q * q * c * c  # b^2 + q^2 (c^2 - v^2)
    if a2 < 0.0 and (c <= 0.0 or disc <= 0.0):
        return 0.0, 0.0  # the line stays below the hyperbola
    bc = b * c
    t = -(bc + math.copysign(v * math.sqrt(disc), bc))
    r1 = t / a2
    r2 = (c * c - v * v) / t
    if a2 < 0.0:  # both crossings on the upper branch: between them
        return min(r1, r2), max(r1, r2)
    if b > 0.0:  # one crossing on each branch, the upper one is the larger root
        return max(r1, r2), inf
    return -inf, min(r1, r2)


@numba.njit(cache=True, error_model="numpy")
def _column_intervals(m, ds, e, margin, rows, lo, hi):
    """Fill ``lo[i], hi[i]`` (m/rad) for ``i`` where ``rows[i]``: the slopes in
    ``[-S_BOUND, S_BOUND]`` with ``rate_min(d_i, e, s) > margin``; nan where none (or not asked).

    ``rate_min`` is the minimum of four lines in ``s`` (the robot speed at an end, the turn rate
    at an end) minus the obstacle's ``Vo sqrt(1 + s^2 / d^2)``, so the set is the intersection
    of four :func:`_piece` intervals.
    """
    se, ce = math.sin(e), math.cos(e)
    om_lo = min(max(-m.gain * e - m.tracking, -m.turn_limit), m.turn_limit) - m.turn_error
    om_hi = min(max(-m.gain * e + m.tracking, -m.turn_limit), m.turn_limit) + m.turn_error
    for i in range(ds.shape[0]):
        lo[i] = math.nan
        hi[i] = math.nan
        if not rows[i]:
            continue
        d = ds[i]
        a, b = -S_BOUND, S_BOUND
        for vr in (m.speed_max, m.speed_min):
            for om in (om_hi, om_lo):
                pa, pb = _piece(-vr * se - margin, vr * ce / d - om, m.obstacle_speed, 1.0 / d)
                a = max(a, pa)
                b = min(b, pb)
        if a < b:
            lo[i] = a
            hi[i] = b


def slope_intervals(m: ReachModel, d: np.ndarray, e: float, margin: float):
    """(lo, hi) slopes (m/rad) in ``[-S_BOUND, S_BOUND]`` with ``rate_min > margin`` at each
    d (m) and eta = e (rad), in closed form; nan where there is none."""
    d = np.ascontiguousarray(d, float)
    lo, hi = np.empty_like(d), np.empty_like(d)
    _column_intervals(m, d, float(e), float(margin), np.ones(d.size, np.bool_), lo, hi)
    return lo, hi


@numba.njit(cache=True, error_model="numpy")
def _lattice_search(m, ds, es, margin):
    """Row index per column of the lowest-ending lattice path (empty when there is none).

    Column by column from ``eta = -pi``: a row is reached when a step from a reached row of
    the previous column has a slope inside both ends' allowed intervals. Per target row two
    candidates are tried: (A) the source whose allowed slopes reach highest among those that
    reach down to it, (B) the highest source inside the target's allowed slopes. Intervals
    are computed only for rows within a step of a reached row (a step changes ``d`` by at most
    ``S_BOUND`` times the angle step), the others cannot be reached.
    """
    n_d = ds.shape[0]
    n_col = es.shape[0]
    d_low = ds[0]
    hd = ds[1] - ds[0]
    de = es[1] - es[0]
    band = int(math.ceil(S_BOUND * de / hd)) + 2
    parents = np.full((n_col, n_d), -1, np.int64)
    reach = np.ones(n_d, np.bool_)
    usable = np.zeros(n_d, np.bool_)
    near = np.zeros(n_d, np.bool_)
    last = np.empty(n_d, np.int64)
    best_c = np.empty(n_d, np.int64)
    best_i = np.empty(n_d, np.int64)
    lo, hi = np.empty(n_d), np.empty(n_d)
    lo_n, hi_n = np.empty(n_d), np.empty(n_d)
    _column_intervals(m, ds, es[0], margin, reach, lo, hi)
    for j in range(n_col - 1):
        n_src = 0
        prev = -1
        for i in range(n_d):
            usable[i] = reach[i] and math.isfinite(lo[i])
            if usable[i]:
                n_src += 1
                prev = i
            last[i] = prev
        if n_src == 0:
            return np.empty(0, np.int64)
        nxt = n_d + band + 1
        for i in range(n_d - 1, -1, -1):
            if usable[i]:
                nxt = i
            near[i] = (last[i] >= 0 and i - last[i] <= band) or nxt - i <= band
        _column_intervals(m, ds, es[j + 1], margin, near, lo_n, hi_n)
        # candidate A: per lowest target a, the source reaching highest (ties: later a, row)
        for p in range(n_d):
            best_c[p] = -(1 << 62)
            best_i[p] = -1
        for i in range(n_d):
            if not usable[i]:
                continue
            a = max(math.ceil((ds[i] + lo[i] * de - d_low) / hd - 1e-9), 0.0)
            c = min(math.floor((ds[i] + hi[i] * de - d_low) / hd + 1e-9), n_d - 1.0)
            ia, ic = int(a), int(c)
            if ia < n_d and ic >= best_c[ia]:
                best_c[ia] = ic
                best_i[ia] = i
        cur_c, cur_i = -(1 << 62), -1
        for p in range(n_d):
            if best_i[p] >= 0 and best_c[p] >= cur_c:
                cur_c, cur_i = best_c[p], best_i[p]
            parents[j + 1, p] = -1
            reach[p] = False
            if not near[p] or not math.isfinite(lo_n[p]):
                continue
            if cur_i >= 0 and cur_c >= p:
                s_a = (ds[p] - ds[cur_i]) / de
                if lo_n[p] <= s_a <= hi_n[p]:
                    parents[j + 1, p] = cur_i
                    reach[p] = True
                    continue
            # candidate B: the highest usable source inside the target's allowed slopes
            q = min(math.floor((ds[p] - lo_n[p] * de - d_low) / hd + 1e-9), n_d - 1.0)
            pp = math.ceil((ds[p] - hi_n[p] * de - d_low) / hd - 1e-9)
            if q < 0.0:
                continue
            par_b = last[int(q)]
            if par_b >= 0 and par_b >= pp:
                s_b = (ds[p] - ds[par_b]) / de
                if lo[par_b] <= s_b <= hi[par_b]:
                    parents[j + 1, p] = par_b
                    reach[p] = True
        lo, lo_n = lo_n, lo
        hi, hi_n = hi_n, hi
    end = -1
    for i in range(n_d):
        if reach[i]:
            end = i  # the lowest reachable end
            break
    if end < 0:
        return np.empty(0, np.int64)
    idx = np.empty(n_col, np.int64)
    idx[n_col - 1] = end
    for j in range(n_col - 1, 0, -1):
        end = parents[j, end]
        idx[j - 1] = end
    return idx


def find_curve(
    m: ReachModel, d_low: float, d_high: float, n_d: int, n_eta: int, margin: float
) -> np.ndarray | None:
    """A curve ``g`` (m) at ``n_eta + 1`` angles ``linspace(-pi, pi)`` inside [d_low, d_high],
    or None when the lattice search finds none (a heuristic: :func:`verify_curve` decides)."""
    ds = np.linspace(d_low, d_high, n_d)
    es = np.linspace(-math.pi, math.pi, n_eta + 1)
    idx = _lattice_search(m, ds, es, float(margin))
    return ds[idx] if idx.size else None


def _sin_range(a: np.ndarray, b: np.ndarray):
    """Exact (min, max) of sin over each [a, b] (rad, b - a < 2 pi)."""
    sa, sb = np.sin(a), np.sin(b)
    lo, hi = np.minimum(sa, sb), np.maximum(sa, sb)
    n = np.ceil((a - 0.5 * math.pi) / (2 * math.pi))
    hi = np.where(0.5 * math.pi + 2 * math.pi * n <= b, 1.0, hi)
    n = np.ceil((a + 0.5 * math.pi) / (2 * math.pi))
    lo = np.where(-0.5 * math.pi + 2 * math.pi * n <= b, -1.0, lo)
    return lo, hi


@dataclass
class CurveCheck:
    """Lower bounds from :func:`verify_curve` (units of m/s, rad/s); ``ok`` when all hold."""

    min_rate: float  # smallest lower bound of h' over the segments (m/s), must be > 0
    worst_angle: float  # eta (rad) of that segment's start
    rate_below_pi: float  # upper bound of eta' just below pi (rad/s), must be < 0
    rate_above_minus_pi: float  # lower bound of eta' just above -pi (rad/s), must be > 0
    ok: bool


def verify_curve(
    m: ReachModel, eta: np.ndarray, g: np.ndarray, radius: float, eps: float = 1e-6
) -> CurveCheck:
    """Check the invariance conditions of the module doc for ``d = g(eta)`` (sound bounds)."""
    ea, eb = eta[:-1] - eps, eta[1:] + eps
    s = np.diff(g) / np.diff(eta)
    dl = np.minimum(g[:-1], g[1:]) - eps
    dh = np.maximum(g[:-1], g[1:]) + eps
    _, s_hi = _sin_range(ea, eb)
    c_lo, c_hi = _sin_range(ea + 0.5 * math.pi, eb + 0.5 * math.pi)
    prods = np.stack([s * c * r for c in (c_lo, c_hi) for r in (1.0 / dl, 1.0 / dh)])
    g_hi = s_hi - prods.min(axis=0)  # upper bound of sin(eta) - s cos(eta) / d
    r_v = -np.where(g_hi >= 0.0, m.speed_max * g_hi, m.speed_min * g_hi)
    om_lo = _sat(-m.gain * eb - m.tracking, m.turn_limit) - m.turn_error
    om_hi = _sat(-m.gain * ea + m.tracking, m.turn_limit) + m.turn_error
    r_om = np.where(s > 0.0, -s * om_hi, -s * om_lo)
    r_w = -m.obstacle_speed * np.sqrt(1.0 + s * s / (dl * dl))
    lower = r_v + r_om + r_w
    j = int(np.argmin(lower))
    k, b, dpsi, wmax = m.gain, m.tracking, m.turn_error, m.turn_limit
    below_pi = (
        min(max(-k * math.pi + b, -wmax), wmax)
        + dpsi
        + (m.speed_max + m.obstacle_speed) / (g[-1] - eps)
    )
    q = m.speed_min - m.obstacle_speed
    above = min(max(k * math.pi - b, -wmax), wmax) - dpsi + (q / radius if q >= 0 else -math.inf)
    ok = bool(lower[j] > 0.0 and below_pi < 0.0 and above > 0.0 and g.max() <= radius)
    return CurveCheck(float(lower[j]), float(eta[j]), float(below_pi), float(above), ok)


@dataclass
class BarrierResult:
    """A verified (or rejected) barrier curve for one obstacle speed (m/s)."""

    obstacle_speed: float
    ok: bool
    eta: np.ndarray | None = None
    curve: np.ndarray | None = None
    check: CurveCheck | None = None
    seconds: float = 0.0
    params: dict = field(default_factory=dict)

    @property
    def guaranteed_separation(self) -> float:
        """min g (m): the separation every entry keeps when ``ok`` (0 otherwise)."""
        return float(self.curve.min()) if self.ok and self.curve is not None else 0.0


def certify(
    m: ReachModel,
    safety_distance: float,
    radius: float,
    n_d: int = 1200,
    n_eta: int = 2400,
    margins: tuple[float, ...] = (1e-3, 5e-4, 2.5e-4),
) -> BarrierResult:
    """Search and verify a curve with ``g >= safety_distance`` (m) for the model's speed."""
    t0 = time.perf_counter()
    eta = np.linspace(-math.pi, math.pi, n_eta + 1)
    last = None
    for margin in margins:
        g = find_curve(m, safety_distance, radius, n_d, n_eta, margin)
        if g is None:
            continue
        chk = verify_curve(m, eta, g, radius)
        chk.ok = chk.ok and float(g.min()) >= safety_distance
        last = (g, chk)
        if chk.ok:
            break
    params = {"grid": [n_d, n_eta], "margins": list(margins)}
    if last is None:
        return BarrierResult(
            m.obstacle_speed, False, seconds=time.perf_counter() - t0, params=params
        )
    g, chk = last
    return BarrierResult(m.obstacle_speed, chk.ok, eta, g, chk, time.perf_counter() - t0, params)


def max_speed(
    model_at,
    safety_distance: float,
    radius: float,
    lo: float,
    hi: float,
    tol: float = 1e-3,
    progress=None,
    **kw,
) -> tuple[float, BarrierResult | None]:
    """Largest Vo (m/s, within ``tol``) in [lo, hi] with a verified curve; ``model_at(vo)`` gives
    the :class:`ReachModel`. Bisection is valid: a curve verified at Vo is one at any slower
    speed. Returns (lo, None) when none is found above ``lo``."""
    total = 1 + max(0, math.ceil(math.log2(max(hi - lo, tol) / tol)))
    done = 0
    best, best_res = lo, None
    res = certify(model_at(hi), safety_distance, radius, **kw)
    done += 1
    if res.ok:
        return hi, res
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        res = certify(model_at(mid), safety_distance, radius, **kw)
        done += 1
        if progress is not None:
            progress(f"barrier Vo = {mid:.4f} m/s {'safe' if res.ok else 'not shown'}", done, total)
        if res.ok:
            lo, best, best_res = mid, mid, res
        else:
            hi = mid
    if progress is not None:
        progress(f"barrier Vo_max = {best:.4f} m/s", total, total)
    return best, best_res


def lattice_for(n_d: int, n_eta: int) -> tuple[int, int]:
    """The search lattice for a reach grid: 400 x 720 gives 1720 x 3000 (about 1 mm over
    [dsf, R] = [0.3, 2] m and 2 mrad), finer than the cells because nothing is chained."""
    return max(n_d * 43 // 10, 20), max(n_eta * 25 // 6, 40)


def run(spec, gain: float, lo: float, progress=None, tol: float = 1e-3) -> dict:
    """The barrier certificate's bisection for a spec (JSON-ready): from ``lo`` (m/s, a speed
    already certified, e.g. by the cell abstraction) up to ``min(2 lo, Vr_min)``, on the
    lattice :func:`lattice_for` the spec's reach grid."""
    from losavoid.certify.reach import model_record

    t0 = time.perf_counter()
    lattice = lattice_for(spec.reach.n_d, spec.reach.n_eta)
    hi = min(max(2.0 * lo, 4.0 * tol), spec.robot.speed_min)
    best, res = max_speed(
        lambda vo: model_record(spec, gain, vo),
        spec.safety_distance,
        spec.detection_radius,
        lo,
        hi,
        tol,
        progress,
        n_d=lattice[0],
        n_eta=lattice[1],
    )
    out = {
        "max_speed": best if res is not None else 0.0,
        "verified": res is not None,
        "lattice": list(lattice),
        "seconds": time.perf_counter() - t0,
    }
    if res is not None:
        out.update(
            guaranteed_separation=res.guaranteed_separation,
            min_rate=res.check.min_rate,
            curve_max=float(res.curve.max()),
        )
    return out
