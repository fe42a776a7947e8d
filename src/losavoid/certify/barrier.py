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
in the point's feasible slope interval with a margin (``h'`` is concave in ``s``, so that set
is an interval).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from losavoid.certify.enclosure import ReachModel

_S_GRID = np.concatenate([-np.logspace(-3, 0.6, 24)[::-1], [0.0], np.logspace(-3, 0.6, 24)])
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


def slope_intervals(m: ReachModel, d: np.ndarray, e: float, margin: float, iters: int = 18):
    """(lo, hi) slopes (m/rad) with ``rate_min > margin`` at each d and eta = e; nan if none."""
    f = rate_min(m, d[:, None], e, _S_GRID[None, :])
    jm = f.argmax(axis=1)
    ok = f[np.arange(d.size), jm] > margin
    sm = _S_GRID[jm]
    out = []
    for bound in (-S_BOUND, S_BOUND):
        a = sm.copy()
        c = np.full_like(sm, bound)
        inside = rate_min(m, d, e, c) > margin
        for _ in range(iters):
            mid = 0.5 * (a + c)
            good = rate_min(m, d, e, mid) > margin
            a = np.where(good, mid, a)
            c = np.where(good, c, mid)
        out.append(np.where(ok, np.where(inside, bound, a), np.nan))
    return out[0], out[1]


def find_curve(
    m: ReachModel, d_low: float, d_high: float, n_d: int, n_eta: int, margin: float
) -> np.ndarray | None:
    """A curve ``g`` (m) at ``n_eta + 1`` angles ``linspace(-pi, pi)`` inside [d_low, d_high],
    or None when the lattice search finds none (a heuristic: :func:`verify_curve` decides)."""
    ds = np.linspace(d_low, d_high, n_d)
    hd = ds[1] - ds[0]
    es = np.linspace(-math.pi, math.pi, n_eta + 1)
    de = es[1] - es[0]
    reach = np.ones(n_d, bool)
    parents = np.full((n_eta + 1, n_d), -1, np.int64)
    pos = np.arange(n_d)
    lo, hi = slope_intervals(m, ds, es[0], margin)
    for j in range(n_eta):
        src = np.flatnonzero(reach & np.isfinite(lo))
        if src.size == 0:
            return None
        lo_n, hi_n = slope_intervals(m, ds, es[j + 1], margin)
        # candidate A: the source whose allowed slopes reach the target furthest
        a = np.maximum(np.ceil((ds[src] + lo[src] * de - d_low) / hd - 1e-9), 0).astype(np.int64)
        c = np.minimum(np.floor((ds[src] + hi[src] * de - d_low) / hd + 1e-9), n_d - 1)
        c = c.astype(np.int64)
        order = np.argsort(a, kind="stable")
        a_s, c_s, src_s = a[order], c[order], src[order]
        key = np.maximum.accumulate(c_s * (src.size + 1) + np.arange(src.size))
        k = np.searchsorted(a_s, pos, side="right") - 1
        best = np.where(k >= 0, key[np.maximum(k, 0)], -1)
        ok_a = (k >= 0) & (best // (src.size + 1) >= pos)
        par_a = src_s[np.where(ok_a, best % (src.size + 1), 0)]
        # candidate B: the highest usable source inside the target's allowed slopes
        with np.errstate(invalid="ignore"):
            q = np.floor((ds - lo_n * de - d_low) / hd + 1e-9)
            p = np.ceil((ds - hi_n * de - d_low) / hd - 1e-9)
        q = np.where(np.isfinite(q), np.clip(q, -1, n_d - 1), -1).astype(np.int64)
        p = np.where(np.isfinite(p), p, n_d).astype(np.int64)
        usable = np.zeros(n_d, bool)
        usable[src] = True
        last = np.maximum.accumulate(np.where(usable, pos, -1))
        par_b = np.where(q >= 0, last[np.maximum(q, 0)], -1)
        ok_b = (par_b >= 0) & (par_b >= p)
        par_b = np.maximum(par_b, 0)
        with np.errstate(invalid="ignore"):
            s_a = (ds - ds[par_a]) / de
            s_b = (ds - ds[par_b]) / de
            ok_a &= (s_a >= lo_n) & (s_a <= hi_n)
            ok_b &= (s_b >= lo[par_b]) & (s_b <= hi[par_b])
        parents[j + 1] = np.where(ok_a, par_a, np.where(ok_b, par_b, -1))
        reach = (ok_a | ok_b) & np.isfinite(lo_n)
        lo, hi = lo_n, hi_n
    src = np.flatnonzero(reach)
    if src.size == 0:
        return None
    i = int(src[0])  # the lowest reachable end
    idx = np.empty(n_eta + 1, np.int64)
    idx[n_eta] = i
    for j in range(n_eta, 0, -1):
        i = int(parents[j, i])
        idx[j - 1] = i
    return ds[idx]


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
