"""Gain design: the law parameters that maximise what each certificate guarantees.

Two objectives for given robot bounds (SI units, rad):

* ``vo_max``: the largest obstacle speed Vo_max (m/s) the certificate admits;
* ``eta0``: the widest certified entry-angle range ``|eta(t0)| <= eta0_max`` (rad) for the
  spec's Vo_max.

Two certificates:

* the theorem (``as_printed`` or ``corrected``, :mod:`losavoid.certify.theorem`): a search over
  ``(k, dd, cd)`` in log space; ``lambda_v`` is not searched but set to its optimum, the
  largest value (2.15) and (2.16) allow: both objectives increase with ``lambda_v``
  ((2.21)'s left side decreases in it) and the other conditions do not involve it.
  Global stage: :func:`scipy.optimize.differential_evolution` on a penalised objective
  (infeasible points score minus their total constraint violation); local stage: Nelder-Mead
  from the best point; baseline: a dense log grid over the same box, reported alongside.
* the reachability certificate (``reach``, :mod:`losavoid.certify.reach`): only ``k`` matters
  (``dd``, ``cd``, ``lambda_v`` are proof constants). A log grid over ``k`` at a coarse
  resolution, a bounded golden-section refinement around the best, then a check of the winner
  at the requested resolution.

Everything returns a :class:`DesignResult` (plain data).
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from losavoid.certify import reach
from losavoid.certify.spec import CertifySpec, LawGains

SQRT2 = math.sqrt(2.0)
NOTHING = -1.0  # a gain's score when not even a static obstacle is certified
BOUNDS_LOG10 = {"k": (-2.0, 2.0), "dd": (-4.0, 1.0), "cd": (-4.0, math.log10(0.5 * math.pi))}


@dataclass
class DesignResult:
    """Optimum of one design problem."""

    certificate: str  # "as_printed", "corrected" or "reach"
    objective: str  # "vo_max" or "eta0"
    value: float  # m/s or rad
    law: dict | None
    method: str
    evaluations: int
    grid_value: float | None = None
    grid_law: dict | None = None
    grid_points: int = 0
    seconds: float = 0.0
    details: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return asdict(self)


# ---------------------------------------------------------------- theorem objective


def theorem_design_values(
    spec: CertifySpec, logk, logdd, logcd, version: str, objective: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vectorised: (objective, total violation, lambda_v*) at log10 (k, dd, cd).

    The objective is meaningful where the violation is 0. Conditions as in
    :func:`losavoid.certify.theorem.conditions` with ``lambda_v`` at its (2.15)/(2.16) optimum.
    """
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        return _values(spec, logk, logdd, logcd, version, objective)


def _values(spec, logk, logdd, logcd, version, objective):
    r = spec.robot
    k, dd, cd = 10.0 ** np.asarray(logk), 10.0 ** np.asarray(logdd), 10.0 ** np.asarray(logcd)
    vmin, vmax = r.speed_min, r.speed_max
    dist = r.tracking_turn_rate_bound + r.turn_rate_error
    dsf, R, eta0 = spec.safety_distance, spec.detection_radius, spec.entry_angle
    p = k * dd / vmin
    lmax = p + 1.0

    def lam_min(v):
        a = 2.0 * k * k * dd / vmin - 2.0 * v / dd
        c = 2.0 * v / dd
        return 0.5 * (a + c) - np.hypot(0.5 * (a - c), k)

    lmin_w = np.minimum(lam_min(vmin), lam_min(vmax))
    lam15 = (lmin_w - 2.0 * SQRT2 * lmax * vmax * cd * cd / dd) / (2.0 * lmax)
    lam_v = np.minimum(lam15, lmin_w / (2.0 * lmax))
    gb = 2.0 * (vmax / dd) / math.sqrt(4.0 * vmax / vmin - 1.0)
    if version == "as_printed":
        k_need = np.maximum(gb, 1.0)
        factor = np.ones_like(p)
        x2 = (eta0 / dd) ** 2 + (1.0 / R) ** 2
        c18 = x2 - (cd / dd) ** 2  # <= 0
        c18 = c18 * dd * dd
        e2 = cd * cd - (dd / R) ** 2
        eta_max = np.sqrt(np.maximum(e2, 0.0)) * (e2 >= 0)
    else:
        k_need = np.maximum(gb, vmin / dd)
        pp = np.maximum(p, 1.0)
        factor = np.sqrt((pp - 1.0) / (pp + 1.0))
        v0 = p * ((eta0 / dd) ** 2 + (1.0 / R) ** 2) + 2.0 * eta0 / (dd * R)
        c18 = (v0 - (pp - 1.0) * cd * cd / (dd * dd)) * dd * dd / np.maximum(p, 1e-300)
        disc = (pp - 1.0) * (p * cd * cd - (p + 1.0) * (dd / R) ** 2)
        root = np.sqrt(np.maximum(disc, 0.0))
        lo, hi = (-dd / R - root) / pp, (-dd / R + root) / pp
        eta_max = np.where((disc >= 0) & (lo <= 0) & (hi >= 0), np.minimum(-lo, hi), 0.0)
    viol = (
        np.maximum(cd / dd - 1.0 / dsf, 0.0) * dsf
        + np.maximum(k_need - k, 0.0) / np.maximum(k_need, 1e-12)
        + np.maximum(-lam_v, 0.0) / np.maximum(np.abs(lmin_w), 1e-12)
        + np.maximum(c18, 0.0)
        + (p <= 1.0) * (version != "as_printed")
    )
    lam_pos = np.maximum(lam_v, 1e-300)
    if objective == "vo_max":
        val = (factor * cd * lam_pos - dist) * dd / (cd * np.sqrt(1.0 + cd * cd))
        val = np.where(lam_v > 0, val, -np.inf)
        viol = viol + np.maximum(-val, 0.0)
    elif objective == "eta0":
        vo = spec.obstacle_speed
        lhs = vo * cd * np.sqrt(1.0 + cd * cd) / (lam_pos * dd) + dist / lam_pos
        # (2.21) is strict: keep a relative margin of 1e-9
        slack = lhs - factor * cd * (1.0 - 1e-9)
        viol = viol + np.maximum(slack, 0.0) / np.maximum(cd, 1e-12)
        val = eta_max
    else:
        raise ValueError(f"unknown objective {objective!r} (vo_max or eta0)")
    return np.asarray(val, float), np.asarray(viol, float), np.asarray(lam_v, float)


def _law(logx: np.ndarray, lam_v: float) -> dict:
    return {
        "gain": float(10 ** logx[0]),
        "dd": float(10 ** logx[1]),
        "cd": float(10 ** logx[2]),
        "lambda_v": float(lam_v) * (1.0 - 1e-9),  # inside the closed bounds despite rounding
    }


def design_theorem(
    spec: CertifySpec,
    version: str = "as_printed",
    objective: str = "vo_max",
    grid_n: int = 60,
    seed: int = 0,
    maxiter: int = 300,
) -> DesignResult:
    """Maximise the theorem's certified Vo_max or eta0_max over (k, dd, cd, lambda_v)."""
    from scipy import optimize  # here, not at import: the CLI starts without scipy

    t0 = time.perf_counter()
    bounds = [BOUNDS_LOG10[n] for n in ("k", "dd", "cd")]
    n_eval = 0

    def score(x) -> float:
        nonlocal n_eval
        n_eval += 1
        val, viol, _ = theorem_design_values(spec, x[0], x[1], x[2], version, objective)
        val, viol = float(val), float(viol)
        if viol > 0.0 or not math.isfinite(val):
            return 1.0 + min(viol, 1e6) if math.isfinite(viol) else 1e6
        return -val

    de = optimize.differential_evolution(
        score, bounds, seed=seed, maxiter=maxiter, tol=1e-10, polish=False, popsize=30
    )
    best_x, best_f = de.x, de.fun
    nm = optimize.minimize(
        score,
        best_x,
        method="Nelder-Mead",
        options={"xatol": 1e-10, "fatol": 1e-14, "maxiter": 4000},
    )
    if nm.fun < best_f:
        best_x, best_f = nm.x, nm.fun
    # dense grid baseline over the same box
    axes = [np.linspace(lo, hi, grid_n) for lo, hi in bounds]
    gk, gd, gc = np.meshgrid(*axes, indexing="ij")
    gval, gviol, glam = theorem_design_values(spec, gk, gd, gc, version, objective)
    feasible = (gviol <= 0.0) & np.isfinite(gval)
    if feasible.any():
        idx = np.unravel_index(np.argmax(np.where(feasible, gval, -np.inf)), gval.shape)
        grid_value = float(gval[idx])
        grid_law = _law(np.array([gk[idx], gd[idx], gc[idx]]), float(glam[idx]))
    else:
        grid_value, grid_law = 0.0, None
    val, viol, lam = theorem_design_values(
        spec, best_x[0], best_x[1], best_x[2], version, objective
    )
    ok = float(viol) <= 0.0 and best_f < 0.0
    return DesignResult(
        certificate=version,
        objective=objective,
        value=float(val) if ok else 0.0,
        law=_law(best_x, float(lam)) if ok else None,
        method=(
            f"differential_evolution (popsize 30, {de.nit} generations) + Nelder-Mead polish "
            "on log10(k, dd, cd), lambda_v at its (2.15)/(2.16) bound"
        ),
        evaluations=n_eval,
        grid_value=grid_value,
        grid_law=grid_law,
        grid_points=int(gk.size),
        seconds=time.perf_counter() - t0,
        details={
            "bounds_log10": dict(zip(("k", "dd", "cd"), bounds, strict=True)),
            "best_point_law": _law(best_x, float(lam)),
            "best_point_violation": float(viol),
        },
    )


# ---------------------------------------------------------------- reachability objective


def design_reach(
    spec: CertifySpec,
    k_range: tuple[float, float] = (0.1, 20.0),
    n_scan: int = 9,
    coarse: tuple[int, int] = (100, 180),
    final: tuple[int, int] | None = None,
    tol: float = 1e-3,
    refine_evals: int = 6,
    progress=None,
) -> DesignResult:
    """Maximise the reachability-certified Vo_max (all entry angles safe) over k (1/s).

    When no gain certifies even a static obstacle, ``law`` is None and
    ``details["certified"]`` False (``value`` 0 then means nothing, not static obstacles).

    ``progress(description, done, total)`` after each gain's bisection (total: the scan, the
    refinement budget and the final re-certification).
    """
    from scipy import optimize

    t0 = time.perf_counter()
    n_eval = 0
    cache: dict[float, float] = {}
    total = n_scan + refine_evals + 1

    def vo_of(logk: float) -> float:
        """The certified Vo_max (m/s) at gain 10**logk, or -1 when not even a static obstacle is
        certified (so that a gain certifying static obstacles beats one certifying nothing)."""
        nonlocal n_eval
        key = round(logk, 9)
        if key not in cache:
            n_eval += 1
            vo, res = reach.max_safe_obstacle_speed(
                spec, 10**logk, coarse[0], coarse[1], hi=spec.robot.speed_min, tol=tol
            )
            cache[key] = vo if res is not None else NOTHING
            if progress is not None:
                progress(f"k = {10**logk:.3g} 1/s", min(n_eval, total - 1), total)
        return cache[key]

    grid = np.linspace(math.log10(k_range[0]), math.log10(k_range[1]), n_scan)
    scan = [vo_of(g) for g in grid]
    i = int(np.argmax(scan))
    lo = grid[max(i - 1, 0)]
    hi = grid[min(i + 1, n_scan - 1)]
    res = optimize.minimize_scalar(
        lambda g: -vo_of(g),
        bounds=(lo, hi),
        method="bounded",
        options={"maxiter": refine_evals, "xatol": 1e-3},
    )
    best_logk = min(cache, key=lambda g: (-cache[g], g))
    final = final or (spec.reach.n_d, spec.reach.n_eta)
    vo_final, res_final = reach.max_safe_obstacle_speed(
        spec, 10**best_logk, final[0], final[1], hi=spec.robot.speed_min, tol=tol
    )
    certified = res_final is not None
    if progress is not None:
        progress(f"k = {10**best_logk:.3g} 1/s re-certified", total, total)
    return DesignResult(
        certificate="reach",
        objective="vo_max",
        value=float(vo_final),
        law={"gain": float(10**best_logk)} if certified else None,
        method=(
            f"log grid of {n_scan} gains in [{k_range[0]}, {k_range[1]}] 1/s at "
            f"{coarse[0]}x{coarse[1]}, bounded Brent refinement ({res.nfev} evals), "
            f"winner re-certified at {final[0]}x{final[1]} (bisection tol {tol} m/s)"
        ),
        evaluations=n_eval,
        grid_value=float(max(max(scan), 0.0)),
        grid_law={"gain": float(10 ** grid[i])},
        grid_points=n_scan,
        seconds=time.perf_counter() - t0,
        details={
            "scan_gains": (10**grid).tolist(),
            "scan_vo_max_coarse": scan,
            "coarse_grid": list(coarse),
            "vo_max_coarse_at_best": max(cache[best_logk], 0.0),
            "certified": certified,
            "best_gain_tried": float(10**best_logk),
        },
    )


def apply_design(spec: CertifySpec, result: DesignResult) -> CertifySpec:
    """The spec with the designed theorem gains (for ``theorem.evaluate``)."""
    if result.law is None or "dd" not in result.law:
        return spec
    return spec.with_law(LawGains(**result.law))
