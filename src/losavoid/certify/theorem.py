"""The thesis's theorem (Chapter 2): its quantities and conditions, as printed and corrected.

Notation and equations are docs/theory.md's (SI units; angles in radians):

* ``p = k dd / Vr_min``, ``P = [[p, 1], [1, p]]`` with eigenvalues ``p - 1`` and ``p + 1``.
* ``W(Vr) = [[2 k^2 dd / Vr_min - 2 Vr / dd, k], [k, 2 Vr / dd]]``; ``lambda_min(W)`` is the
  minimum of its smallest eigenvalue over ``Vr in [Vr_min, Vr_max]``. ``W`` is affine in ``Vr``
  and the smallest eigenvalue of a symmetric matrix is concave, so the minimum is at an end.
* ``gain_bound = 2 (Vr_max / dd) / sqrt(4 Vr_max / Vr_min - 1)``: ``k > gain_bound`` is exactly
  ``W(Vr) > 0`` on the whole speed range.

Two versions of every condition:

* ``as_printed``: the thesis as docs/theory.md reconstructs it (typos fixed, logic unchanged).
* ``corrected``: the sublevel-set argument. ``V = x^T P x`` decreases outside the ball of
  radius ``r* = (Vo_max cd sqrt(1+cd^2)/dd^2 + (b + dpsi)/dd) / lambda_v``; the invariant set
  is ``{V <= (p-1) cd^2/dd^2}`` (inside the ball ``||x|| <= cd/dd``), so (2.21)'s right side
  gets the factor ``sqrt((p-1)/(p+1))``, (2.18) asks ``x(t0)`` to lie in that sublevel set,
  and (2.20) asks ``P > 0`` (``k > Vr_min/dd``) instead of the unit-less ``k > 1``.
  The corrected version still relies on the remainder bound (2.33), which is false (gap 1):
  :func:`evaluate` reports that, with the state and both sides.

Results are plain dicts/dataclasses, JSON-ready (:meth:`TheoremReport.to_dict`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from losavoid.certify.spec import CertifySpec, LawGains

CONDITIONS = ("2.14", "2.15", "2.16", "2.18", "2.20", "2.21")
SQRT2 = math.sqrt(2.0)


@dataclass
class Gap:
    """One of docs/theory.md's proof gaps, evaluated at a spec."""

    id: int
    name: str
    applies: bool
    detail: str
    data: dict = field(default_factory=dict)


@dataclass
class TheoremReport:
    """The theorem's quantities at one spec (SI units, rad)."""

    p: float
    P: list[list[float]]
    lambda_max_P: float
    lambda_min_P: float
    lambda_min_W: float
    lambda_min_W_speed: float
    W_eigenvalues: dict[str, list[float]]
    gain_bound: float
    conditions: dict[str, dict[str, dict]]
    holds: dict[str, bool]
    vo_max_certified: dict[str, float]
    gaps: list[Gap]

    def to_dict(self) -> dict:
        """A JSON-ready dict (NaN/inf replaced by None)."""
        return _clean(asdict(self))


def _clean(obj):
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    if isinstance(obj, float | np.floating):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


# ---------------------------------------------------------------- matrices


def p_value(k: float, dd: float, v_min: float) -> float:
    """``p = k dd / Vr_min`` (dimensionless)."""
    return k * dd / v_min


def p_matrix(k: float, dd: float, v_min: float) -> np.ndarray:
    """``P = [[p, 1], [1, p]]``."""
    p = p_value(k, dd, v_min)
    return np.array([[p, 1.0], [1.0, p]])


def w_matrix(k: float, dd: float, v_min: float, v: float) -> np.ndarray:
    """``W(Vr)`` of (2.43) with the corrected ``W22 = 2 Vr / dd``."""
    return np.array([[2.0 * k * k * dd / v_min - 2.0 * v / dd, k], [k, 2.0 * v / dd]])


def a_matrix(k: float, dd: float, v: float) -> np.ndarray:
    """``A(Vr) = [[-k, -Vr/dd], [Vr/dd, 0]]`` of (2.31)."""
    return np.array([[-k, -v / dd], [v / dd, 0.0]])


def _lam_min_2x2(a: float, b: float, c: float) -> float:
    """Smallest eigenvalue of the symmetric matrix [[a, b], [b, c]]."""
    return 0.5 * (a + c) - math.hypot(0.5 * (a - c), b)


def lambda_min_w(k: float, dd: float, v_min: float, v_max: float) -> tuple[float, float]:
    """``min_{Vr in [Vr_min, Vr_max]} lambda_min(W(Vr))`` and the speed where it is attained."""
    best = (math.inf, v_min)
    for v in (v_min, v_max):
        w = w_matrix(k, dd, v_min, v)
        lam = _lam_min_2x2(w[0, 0], w[0, 1], w[1, 1])
        if lam < best[0]:
            best = (lam, v)
    return best


def gain_bound(dd: float, v_min: float, v_max: float) -> float:
    """(2.20) without the ``1``: ``2 (Vr_max/dd) / sqrt(4 Vr_max/Vr_min - 1)`` (1/s)."""
    return 2.0 * (v_max / dd) / math.sqrt(4.0 * v_max / v_min - 1.0)


# ---------------------------------------------------------------- conditions


def _side(holds: bool, lhs: float, rhs: float, **extra) -> dict:
    return {"holds": bool(holds), "lhs": float(lhs), "rhs": float(rhs), **extra}


def _eta0_interval_corrected(p: float, dd: float, cd: float, R: float) -> tuple[float, float]:
    """Entry angles with ``x(t0)^T P x(t0) <= (p-1) cd^2/dd^2`` at ``d = R`` (rad), or NaNs.

    Multiplying by dd^2: ``p e^2 + 2 e dd/R + p dd^2/R^2 - (p-1) cd^2 <= 0``.
    """
    if p <= 1.0:
        return (math.nan, math.nan)
    disc = (p - 1.0) * (p * cd * cd - (p + 1.0) * (dd / R) ** 2)
    if disc < 0.0:
        return (math.nan, math.nan)
    root = math.sqrt(disc)
    return ((-dd / R - root) / p, (-dd / R + root) / p)


def conditions(spec: CertifySpec, law: LawGains | None = None) -> dict[str, dict[str, dict]]:
    """Each condition's two sides, as printed and corrected (see the module docstring)."""
    law = law or spec.law
    if law is None:
        raise ValueError("the spec has no law gains (give law: or use the design search)")
    r = spec.robot
    k, dd, cd, lam_v = law.gain, law.dd, law.cd, law.lambda_v
    v_min, v_max = r.speed_min, r.speed_max
    dist = r.tracking_turn_rate_bound + r.turn_rate_error
    vo, dsf, R, eta0 = (
        spec.obstacle_speed,
        spec.safety_distance,
        spec.detection_radius,
        (spec.entry_angle),
    )
    p = p_value(k, dd, v_min)
    lmax_p = p + 1.0
    lmin_w, _ = lambda_min_w(k, dd, v_min, v_max)
    gb = gain_bound(dd, v_min, v_max)
    out: dict[str, dict[str, dict]] = {}

    c14 = _side(cd / dd <= 1.0 / dsf, cd / dd, 1.0 / dsf)
    out["2.14"] = {"as_printed": c14, "corrected": dict(c14)}

    rhs15 = (lmin_w - 2.0 * lam_v * lmax_p) / (2.0 * SQRT2 * lmax_p * v_max)
    c15 = _side(cd * cd / dd <= rhs15, cd * cd / dd, rhs15)
    out["2.15"] = {"as_printed": c15, "corrected": dict(c15)}

    rhs16 = lmin_w / (2.0 * lmax_p)
    c16 = _side(0.0 < lam_v <= rhs16, lam_v, rhs16)
    out["2.16"] = {"as_printed": c16, "corrected": dict(c16)}

    lhs18 = (eta0 / dd) ** 2 + (1.0 / R) ** 2
    rhs18 = (cd / dd) ** 2
    e2 = cd * cd - (dd / R) ** 2
    e_max = math.sqrt(e2) if e2 >= 0.0 else math.nan
    x0 = np.array([eta0 / dd, 1.0 / R])
    v0 = float(x0 @ p_matrix(k, dd, v_min) @ x0)
    rhs18c = (p - 1.0) * cd * cd / (dd * dd)
    lo, hi = _eta0_interval_corrected(p, dd, cd, R)
    e_max_c = min(-lo, hi) if lo <= 0.0 <= hi else math.nan
    out["2.18"] = {
        "as_printed": _side(
            lhs18 <= rhs18, lhs18, rhs18, eta0_max=e_max, eta0_range=[-e_max, e_max]
        ),
        "corrected": _side(
            p > 1.0 and v0 <= rhs18c, v0, rhs18c, eta0_max=e_max_c, eta0_range=[lo, hi]
        ),
    }

    rhs20 = max(gb, 1.0)
    rhs20c = max(gb, v_min / dd)
    out["2.20"] = {
        "as_printed": _side(k > rhs20, k, rhs20),
        "corrected": _side(k > rhs20c, k, rhs20c),
    }

    if lam_v > 0.0:
        lhs21 = vo * cd * math.sqrt(1.0 + cd * cd) / (lam_v * dd) + dist / lam_v
    else:
        lhs21 = math.inf
    factor = math.sqrt((p - 1.0) / (p + 1.0)) if p > 1.0 else 0.0
    out["2.21"] = {
        "as_printed": _side(lhs21 < cd, lhs21, cd),
        "corrected": _side(lhs21 < factor * cd, lhs21, factor * cd, factor=factor),
    }
    return out


def vo_max_from_221(spec: CertifySpec, law: LawGains, version: str) -> float:
    """The largest Vo_max (m/s) that (2.21) admits for these gains (0 if none), one version."""
    r = spec.robot
    k, dd, cd, lam_v = law.gain, law.dd, law.cd, law.lambda_v
    p = p_value(k, dd, r.speed_min)
    factor = (
        1.0 if version == "as_printed" else (math.sqrt((p - 1.0) / (p + 1.0)) if p > 1.0 else 0.0)
    )
    dist = r.tracking_turn_rate_bound + r.turn_rate_error
    vo = (factor * cd * lam_v - dist) * dd / (cd * math.sqrt(1.0 + cd * cd))
    return max(vo, 0.0)


# ---------------------------------------------------------------- proof gaps


def remainder_fr(x1, x2, v: float, dd: float):
    """The robot part of the remainder, f_r(x) of (2.34), rows (1/s): arrays broadcast."""
    eta = dd * x1
    r1 = v * x2 * (1.0 - np.cos(eta)) / dd
    r2 = v * x2 * x2 * np.sin(eta) - v * x1 / dd
    return r1, r2


def remainder_gap(law: LawGains, v_max: float, R: float | None = None, n: int = 241) -> dict:
    """Search the ball ``||x|| <= cd/dd`` (x2 > 0) for the worst violation of (2.39).

    (2.39) claims ``||f_r(x)|| <= sqrt(2) Vr cd^2 |x1| / dd``; the bound used in (2.46) is the
    weaker ``sqrt(2) Vr cd^2 ||x|| / dd``. Returns the state maximising
    ``||f_r|| - sqrt(2) Vr cd^2 ||x|| / dd`` (as ``d``, ``eta``), both sides, and
    ``gamma = sup ||f_r|| / (Vr ||x||)`` over the ball (1/rad). With ``R`` given, the search
    is restricted to ``d <= R`` (``x2 >= 1/R``) when that part of the ball is not empty.
    """
    dd, cd = law.dd, law.cd
    radius = cd / dd
    rr = radius * np.linspace(1e-3, 1.0, n)[:, None]
    th = np.linspace(-0.5 * np.pi, 0.5 * np.pi, n)[None, 1:-1]  # x2 = r cos(th) > 0
    x1, x2 = rr * np.sin(th), rr * np.cos(th)
    r1, r2 = remainder_fr(x1, x2, v_max, dd)
    norm_f = np.hypot(r1, r2)
    norm_x = np.hypot(x1, x2)
    bound = SQRT2 * v_max * cd * cd * norm_x / dd
    excess = norm_f - bound
    if R is not None and np.any(x2 >= 1.0 / R):
        excess = np.where(x2 >= 1.0 / R, excess, -np.inf)
    i = np.unravel_index(np.argmax(excess), excess.shape)
    gamma = float(np.max(norm_f / (v_max * norm_x)))
    return {
        "violated": bool(excess[i] > 0.0),
        "d": float(1.0 / x2[i]),
        "eta": float(dd * x1[i]),
        "lhs_norm_fr": float(norm_f[i]),
        "rhs_bound": float(bound[i]),
        "gamma": gamma,
    }


def ball_counterexample(
    k: float = 0.6,
    dd: float = 1.0,
    speed: float = 0.3,
    d0: float = 3.29,
    eta0: float = -0.066,
    duration: float = 30.0,
    dt: float = 1e-3,
) -> dict:
    """docs/theory.md gap 2: integrate the closed loop with a static obstacle, no disturbance.

    ``d' = -Vr sin(eta)``, ``eta' = -k eta - Vr cos(eta)/d`` (RK4, step ``dt`` s), starting on
    the ball's boundary (``cd/dd = ||x(t0)||``), ``Vr_min = Vr = speed``. Returns the peak of
    ``||x(t)|| / ||x(t0)||``, when it happens, and whether ``V = x^T P x`` decreased at every
    step.
    """

    def rhs(s: np.ndarray) -> np.ndarray:
        d, e = s
        return np.array([-speed * math.sin(e), -k * e - speed * math.cos(e) / d])

    P = p_matrix(k, dd, speed)
    s = np.array([d0, eta0])
    n = int(round(duration / dt))
    norms = np.empty(n + 1)
    vals = np.empty(n + 1)
    for i in range(n + 1):
        x = np.array([s[1] / dd, 1.0 / s[0]])
        norms[i] = math.hypot(x[0], x[1])
        vals[i] = x @ P @ x
        k1 = rhs(s)
        k2 = rhs(s + 0.5 * dt * k1)
        k3 = rhs(s + 0.5 * dt * k2)
        k4 = rhs(s + dt * k3)
        s = s + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    j = int(np.argmax(norms))
    return {
        "ball_radius": float(norms[0]),
        "peak_ratio": float(norms[j] / norms[0]),
        "time_of_peak": float(j * dt),
        "V_decreasing": bool(np.all(np.diff(vals) < 0.0)),
    }


def _gaps(spec: CertifySpec, law: LawGains, conds: dict) -> list[Gap]:
    r = spec.robot
    gaps: list[Gap] = []
    rem = remainder_gap(law, r.speed_max, spec.detection_radius)
    p = p_value(law.gain, law.dd, r.speed_min)
    lmax_p = p + 1.0
    lmin_w, _ = lambda_min_w(law.gain, law.dd, r.speed_min, r.speed_max)
    need = 2.0 * lmax_p * r.speed_max * rem["gamma"] + 2.0 * law.lambda_v * lmax_p
    rem["valid_2.15_needs_lambda_min_W"] = need
    rem["lambda_min_W"] = lmin_w
    beyond = rem["d"] > spec.detection_radius
    where = (
        f" (beyond R = {spec.detection_radius:g} m: the proof's ball ||x|| <= cd/dd lies "
        "wholly at d > R here, so the worst state found is outside the encounter)"
        if beyond
        else ""
    )
    gaps.append(
        Gap(
            1,
            "remainder bound (2.33)/(2.39) is false",
            rem["violated"],
            (
                f"at d = {rem['d']:.4g} m{where}, eta = {rem['eta']:.4g} rad: ||f_r|| = "
                f"{rem['lhs_norm_fr']:.4g} > bound {rem['rhs_bound']:.4g} 1/s; with the true "
                f"sup ||f_r||/(Vr ||x||) = {rem['gamma']:.4g}, (2.15) would need "
                f"lambda_min(W) >= {need:.4g} but it is {lmin_w:.4g}"
            )
            if rem["violated"]
            else "no violation found on the ball",
            rem,
        )
    )
    pr, co = conds["2.21"]["as_printed"], conds["2.21"]["corrected"]
    gaps.append(
        Gap(
            2,
            "the ball ||x|| <= cd/dd is not invariant; the sublevel set of V is",
            bool(pr["holds"] and not co["holds"]),
            (
                f"(2.21) margin factor sqrt((p-1)/(p+1)) = {co['factor']:.4g}: printed "
                f"{'holds' if pr['holds'] else 'fails'}, corrected "
                f"{'holds' if co['holds'] else 'fails'}"
            ),
            {"factor": co["factor"], "p": p},
        )
    )
    e_pr = conds["2.18"]["as_printed"]["eta0_max"]
    e_co = conds["2.18"]["corrected"]["eta0_range"]
    cover = 0.0 if not math.isfinite(e_pr) else min(e_pr, 0.5 * math.pi) / (0.5 * math.pi)
    printed = (
        f"printed covers |eta0| <= {e_pr:.4g} rad ({100 * cover:.3g}% of [-pi/2, pi/2])"
        if math.isfinite(e_pr)
        else "printed covers no entry angle (cd < dd/R: the ball does not reach d = R)"
    )
    corrected = (
        f"corrected covers [{e_co[0]:.4g}, {e_co[1]:.4g}] rad"
        if all(math.isfinite(e) for e in e_co)
        else "corrected covers no entry angle"
    )
    gaps.append(
        Gap(
            3,
            "coverage: only |eta(t0)| < cd; head-on never covered; on/off switching not analysed",
            True,
            f"{printed}, {corrected}; eta0 = pi/2 (head-on) is not covered",
            {"printed_fraction": cover, "eta0_max_printed": e_pr, "eta0_range_corrected": e_co},
        )
    )
    failing = {
        v: [c for c in CONDITIONS if not conds[c][v]["holds"]] for v in ("as_printed", "corrected")
    }
    vo_cert = {v: vo_max_from_221(spec, law, v) for v in ("as_printed", "corrected")}
    gaps.append(
        Gap(
            4,
            "feasible parameters are extreme; certified obstacle speed is tiny",
            bool(failing["as_printed"] or failing["corrected"]),
            (
                f"failing conditions: printed {failing['as_printed'] or 'none'}, corrected "
                f"{failing['corrected'] or 'none'}; (2.21) alone admits Vo_max <= "
                f"{vo_cert['as_printed']:.3g} (printed), {vo_cert['corrected']:.3g} "
                "(corrected) m/s"
            ),
            {"failing": failing, "vo_max_221": vo_cert},
        )
    )
    return gaps


def evaluate(spec: CertifySpec, law: LawGains | None = None) -> TheoremReport:
    """All theorem quantities, both versions of each condition, and the applicable gaps."""
    law = law or spec.law
    if law is None:
        raise ValueError("the spec has no law gains (give law: or use the design search)")
    r = spec.robot
    k, dd = law.gain, law.dd
    P = p_matrix(k, dd, r.speed_min)
    lmin_w, v_at = lambda_min_w(k, dd, r.speed_min, r.speed_max)
    conds = conditions(spec, law)
    holds = {v: all(conds[c][v]["holds"] for c in CONDITIONS) for v in ("as_printed", "corrected")}
    vo_cert = {}
    for v in ("as_printed", "corrected"):
        others = all(conds[c][v]["holds"] for c in CONDITIONS if c != "2.21")
        vo_cert[v] = vo_max_from_221(spec, law, v) if others else 0.0
    w_eigs = {
        f"{s:.6g}": sorted(np.linalg.eigvalsh(w_matrix(k, dd, r.speed_min, s)).tolist())
        for s in (r.speed_min, r.speed_max)
    }
    return TheoremReport(
        p=p_value(k, dd, r.speed_min),
        P=P.tolist(),
        lambda_max_P=float(np.max(np.linalg.eigvalsh(P))),
        lambda_min_P=float(np.min(np.linalg.eigvalsh(P))),
        lambda_min_W=lmin_w,
        lambda_min_W_speed=v_at,
        W_eigenvalues=w_eigs,
        gain_bound=gain_bound(dd, r.speed_min, r.speed_max),
        conditions=conds,
        holds=holds,
        vo_max_certified=vo_cert,
        gaps=_gaps(spec, law, conds),
    )
